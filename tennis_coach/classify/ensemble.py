"""The default stroke classifier (the PSO-tuned SVM, extremely randomised trees and a 1D-CNN,
calibrated) and `MirrorAveragedClassifier`, the mirror-image wrapper of each member.

`StrokeEnsemble` averages the class probabilities of mirror-averaged members fitted on the
same (n, 2, F) mirror-pair features: `PSOSVC` (the paper's PSO-tuned RBF SVM; its PSO search
uses the training groups), scikit-learn's `ExtraTreesClassifier` and, with `cnn_window`, the
1D-CNN of `sequence_model` over the sampled window at the start of each vector (training it
needs torch; predicting does not). The average is then calibrated by one temperature T,
p_k ∝ p_k^(1/T), fitted by minimising the log loss of out-of-group predictions inside the
training data (each training group predicted by members fitted on the other groups), so the
top probability means what it says and "uncertain" can be read from it. Without at least
`MIN_CALIBRATION_GROUPS` groups the temperature stays 1.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.ensemble import ExtraTreesClassifier

from tennis_coach.classify.psosvc import PSOSVC
from tennis_coach.classify.sequence_model import SequenceCNNClassifier
from tennis_coach.classify.validation import fit_with_groups

MIN_CALIBRATION_GROUPS = 3
TEMPERATURE_BOUNDS = (0.05, 5.0)


class MirrorAveragedClassifier(ClassifierMixin, BaseEstimator):
    """Wraps a classifier so it sees each stroke and its mirror image (`features.mirror_pair`).

    `fit` takes X of shape (n, 2, ...): both members of a pair get the stroke's label (and
    group, so a stroke and its mirror never straddle folds). `predict_proba` averages the
    probabilities over the pair, so a stroke and its mirror image get the same answer: a
    left-handed forehand is read like a right-handed one without any handedness flag.
    """

    def __init__(self, estimator: Any = None):
        self.estimator = estimator

    def fit(self, X: Any, y: Any, groups: Any = None) -> "MirrorAveragedClassifier":
        X = self._pairs(X)
        y = np.repeat(np.asarray(y), 2)
        self.estimator_ = clone(self.estimator if self.estimator is not None else PSOSVC())
        flat = X.reshape(-1, *X.shape[2:])
        if groups is not None:
            fit_with_groups(self.estimator_, flat, y, np.repeat(np.asarray(groups), 2))
        else:
            self.estimator_.fit(flat, y)
        self.classes_ = self.estimator_.classes_
        return self

    def predict_proba(self, X: Any) -> np.ndarray:
        X = self._pairs(X)
        proba = self.estimator_.predict_proba(X.reshape(-1, *X.shape[2:]))
        return proba.reshape(len(X), 2, -1).mean(axis=1)

    def predict(self, X: Any) -> np.ndarray:
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]

    @staticmethod
    def _pairs(X: Any) -> np.ndarray:
        X = np.asarray(X, dtype=float)
        if X.ndim < 3 or X.shape[1] != 2:
            raise ValueError(f"expected (n_strokes, 2, ...) mirror pairs, got shape {X.shape}")
        return X


def tempered(proba: np.ndarray, temperature: float) -> np.ndarray:
    """Probabilities raised to 1 / T and renormalised (T < 1 sharpens, T > 1 flattens)."""
    powered = np.power(np.clip(proba, 1e-12, 1.0), 1.0 / temperature)
    return powered / powered.sum(axis=1, keepdims=True)


class StrokeEnsemble(ClassifierMixin, BaseEstimator):
    """Calibrated soft vote of mirror-averaged PSOSVC, extra trees and (with `cnn_window`, the
    (n_samples, n_channels) window at the start of each feature vector) a 1D-CNN."""

    def __init__(self, n_particles: int = 10, n_iterations: int = 10, n_trees: int = 100,
                 cnn_window: tuple[int, int] | None = None, cnn_epochs: int = 150,
                 calibrate: bool = True, random_state: int = 0):
        self.n_particles = n_particles
        self.n_iterations = n_iterations
        self.n_trees = n_trees
        self.cnn_window = cnn_window
        self.cnn_epochs = cnn_epochs
        self.calibrate = calibrate
        self.random_state = random_state

    def fit(self, X: Any, y: Any, groups: Any = None, calibrate_on: Any = None
            ) -> "StrokeEnsemble":
        """`calibrate_on`: (n,) bool, the rows whose out-of-group predictions fit the
        temperature (default: all; `training.ShotRows` leaves its added shots out)."""
        X, y = np.asarray(X, dtype=float), np.asarray(y)
        self.members_ = self._fit_members(X, y, groups)
        self.classes_ = self.members_[0].classes_
        self.temperature_ = 1.0
        if self.calibrate and groups is not None and len(np.unique(groups)) >= \
                MIN_CALIBRATION_GROUPS:
            rows = (np.ones(len(y), bool) if calibrate_on is None
                    else np.asarray(calibrate_on, dtype=bool))
            self.temperature_ = self._fit_temperature(X, y, np.asarray(groups), rows)
        return self

    def predict_proba(self, X: Any) -> np.ndarray:
        return tempered(self._vote(self.members_, X), self.temperature_)

    def predict(self, X: Any) -> np.ndarray:
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]

    # ----- internals ---------------------------------------------------------------------------
    def _fit_members(self, X: np.ndarray, y: np.ndarray, groups: Any) -> list:
        svm = MirrorAveragedClassifier(PSOSVC(n_particles=self.n_particles,
                                              n_iterations=self.n_iterations,
                                              random_state=self.random_state))
        trees = MirrorAveragedClassifier(ExtraTreesClassifier(
            n_estimators=self.n_trees, random_state=self.random_state))
        members = [clone(svm).fit(X, y, groups=groups), clone(trees).fit(X, y)]
        if self.cnn_window is not None:
            cnn = MirrorAveragedClassifier(SequenceCNNClassifier(
                n_epochs=self.cnn_epochs, window=tuple(self.cnn_window),
                random_state=self.random_state))
            members.append(cnn.fit(X, y))
        return members

    @staticmethod
    def _vote(members: list, X: Any) -> np.ndarray:
        return np.mean([member.predict_proba(X) for member in members], axis=0)

    def _fit_temperature(self, X: np.ndarray, y: np.ndarray, groups: np.ndarray,
                         rows: np.ndarray) -> float:
        """T minimising the log loss of out-of-group predictions of `rows` within the training
        data."""
        proba = np.zeros((len(y), len(self.classes_)))
        for group in np.unique(groups[rows]):
            held = groups == group
            members = self._fit_members(X[~held], y[~held], groups[~held])
            columns = np.searchsorted(self.classes_, members[0].classes_)
            proba[np.ix_(held & rows, columns)] = self._vote(members, X[held & rows])
        truth = np.searchsorted(self.classes_, y[rows])
        proba = proba[rows]

        def log_loss(temperature: float) -> float:
            return float(-np.log(tempered(proba, temperature)[np.arange(len(truth)), truth]
                                 + 1e-12).mean())

        return float(minimize_scalar(log_loss, bounds=TEMPERATURE_BOUNDS, method="bounded").x)
