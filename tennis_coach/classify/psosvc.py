"""`PSOSVC`: an RBF support-vector classifier whose C and gamma are tuned by particle swarm.

Paper section 4 (Figure 12b): the SVM's hyperparameters are searched by particle swarm
optimisation. Each particle is a point (log10 C, log10 gamma) inside the search bounds; its cost is
1 - cross-validated accuracy of StandardScaler + SVC at that point, on folds fixed once per `fit`
(grouped folds when `groups` are given, so a player or session never straddles train and test).
pyswarms' `GlobalBestPSO` moves the swarm; the best point is refitted on all the data.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any
from unittest import mock

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.calibration import CalibratedClassifierCV
from sklearn.model_selection import GroupKFold, StratifiedKFold, check_cv, cross_val_score
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from sklearn.utils import check_random_state
from sklearn.utils.metaestimators import available_if
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted, validate_data

MAX_SEED = 2**31 - 1


def svc_pipeline(C: float, gamma: float) -> Pipeline:
    """StandardScaler + RBF SVC: the model every PSO particle (and grid point) evaluates.

    The SVC gets a fixed random_state: libsvm takes a seed even where it uses none (no
    probability estimates), and without one it would draw it from numpy's global RNG.
    """
    return make_pipeline(StandardScaler(), SVC(C=C, gamma=gamma, kernel="rbf", random_state=0))


class PSOSVC(ClassifierMixin, BaseEstimator):
    """StandardScaler + RBF SVC with log10 C and log10 gamma searched by GlobalBestPSO.

    Parameters
    ----------
    n_particles, n_iterations : swarm size and PSO iterations; the search costs
        n_particles * n_iterations cross-validations.
    c1, c2, w : PSO cognitive, social and inertia coefficients (pyswarms `options`).
    log10_C_bounds, log10_gamma_bounds : (low, high) search box in log10 units.
    cv : number of folds, or a scikit-learn splitter. With an int, folds are `GroupKFold` when
        `groups` are given to `fit` (at most one fold per group), else shuffled `StratifiedKFold`;
        the count is lowered to what the data allows (classes or groups with few members).
    probability : also fit probabilities: Platt (sigmoid) calibration of the SVC's decision
        values predicted on the same CV folds (`CalibratedClassifierCV`, ensemble=False). Then
        `predict` is the most probable class and `decision_function` the log-probability ratio,
        so label, probabilities and decision values always agree. Without it, `predict` and
        `decision_function` are the plain SVC's.
    random_state : seeds the folds and the swarm; the same seed gives the same model.
    verbose : show pyswarms' progress bar.

    Attributes after `fit`: `classes_`, `n_features_in_`, `best_params_` (C, gamma),
    `best_log10_params_`, `best_score_` (CV accuracy there), `cost_history_` (best cost,
    1 - accuracy, after each iteration), `n_cost_evaluations_`, `n_splits_`, `model_` (the
    fitted pipeline, calibrated when `probability`).
    """

    def __init__(self, n_particles: int = 10, n_iterations: int = 10, c1: float = 0.5,
                 c2: float = 0.3, w: float = 0.9,
                 log10_C_bounds: tuple[float, float] = (-1.0, 4.0),
                 log10_gamma_bounds: tuple[float, float] = (-5.0, 0.0),
                 cv: Any = 5, probability: bool = True,
                 random_state: int | np.random.RandomState | None = None,
                 verbose: bool = False):
        self.n_particles = n_particles
        self.n_iterations = n_iterations
        self.c1 = c1
        self.c2 = c2
        self.w = w
        self.log10_C_bounds = log10_C_bounds
        self.log10_gamma_bounds = log10_gamma_bounds
        self.cv = cv
        self.probability = probability
        self.random_state = random_state
        self.verbose = verbose

    def fit(self, X: Any, y: Any, groups: Any = None) -> "PSOSVC":
        """Search (log10 C, log10 gamma) by PSO on CV accuracy, then refit on all of X, y."""
        X, y = validate_data(self, X, y)
        check_classification_targets(y)
        self.classes_ = np.unique(y)
        if len(self.classes_) < 2:
            raise ValueError(f"need samples of at least 2 classes, got 1 class: {self.classes_}")
        seed = int(check_random_state(self.random_state).randint(MAX_SEED))
        folds = self._folds(X, y, groups, seed)
        self.n_splits_ = len(folds)
        best_log10, best_cost, history, self.n_cost_evaluations_ = self._search(X, y, folds, seed)
        self.best_log10_params_ = {"C": float(best_log10[0]), "gamma": float(best_log10[1])}
        self.best_params_ = {k: float(10.0 ** v) for k, v in self.best_log10_params_.items()}
        self.best_score_ = float(1.0 - best_cost)
        self.cost_history_ = np.asarray(history, dtype=float)
        model = svc_pipeline(**self.best_params_)
        if self.probability:
            model = CalibratedClassifierCV(model, method="sigmoid", cv=folds, ensemble=False)
        self.model_ = model.fit(X, y)
        return self

    # ----- search ------------------------------------------------------------------------------
    def _bounds(self) -> np.ndarray:
        """(2, 2) array: rows low, high; columns log10 C, log10 gamma."""
        bounds = np.array([self.log10_C_bounds, self.log10_gamma_bounds], dtype=float).T
        if bounds.shape != (2, 2) or not np.all(bounds[0] < bounds[1]):
            raise ValueError("log10_C_bounds and log10_gamma_bounds must each be (low, high)")
        return bounds

    def _folds(self, X: np.ndarray, y: np.ndarray, groups: Any, seed: int
               ) -> list[tuple[np.ndarray, np.ndarray]]:
        """The (train, test) index pairs every particle is scored on."""
        if not isinstance(self.cv, (int, np.integer)):
            return list(check_cv(self.cv, y, classifier=True).split(X, y, groups))
        if groups is not None:
            n_splits = min(int(self.cv), len(np.unique(np.asarray(groups))))
        else:
            n_splits = min(int(self.cv), int(np.unique(y, return_counts=True)[1].min()))
        if n_splits < 2:
            unit = "groups" if groups is not None else "samples in every class"
            raise ValueError(f"cross-validation needs at least 2 {unit}, got {n_splits}")
        splitter = (GroupKFold(n_splits=n_splits) if groups is not None
                    else StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=seed))
        return list(splitter.split(X, y, groups))

    def _search(self, X: np.ndarray, y: np.ndarray, folds: list, seed: int
                ) -> tuple[np.ndarray, float, list[float], int]:
        """Run GlobalBestPSO; returns best log10 point, its cost, cost history, evaluations."""
        bounds = self._bounds()
        init_pos = np.random.RandomState(seed).uniform(bounds[0], bounds[1],
                                                       size=(self.n_particles, 2))
        n_evals = 0

        def cost(positions: np.ndarray) -> np.ndarray:
            nonlocal n_evals
            n_evals += len(positions)
            return np.array([1.0 - self.cv_accuracy(X, y, folds, *p) for p in positions])

        with _quiet_pyswarms(), _numpy_global_seed(seed):
            from pyswarms.single.global_best import GlobalBestPSO

            optimizer = GlobalBestPSO(n_particles=self.n_particles, dimensions=2,
                                      options={"c1": self.c1, "c2": self.c2, "w": self.w},
                                      bounds=(bounds[0], bounds[1]), init_pos=init_pos)
            best_cost, best_pos = optimizer.optimize(cost, iters=self.n_iterations,
                                                     verbose=self.verbose)
        return best_pos, float(best_cost), list(optimizer.cost_history), n_evals

    def cv_accuracy(self, X: np.ndarray, y: np.ndarray, folds: list,
                    log10_C: float, log10_gamma: float) -> float:
        """Mean accuracy over `folds` of StandardScaler + SVC at one (log10 C, log10 gamma)."""
        model = svc_pipeline(10.0 ** log10_C, 10.0 ** log10_gamma)
        return float(np.mean(cross_val_score(model, X, y, cv=folds, n_jobs=1)))

    # ----- prediction --------------------------------------------------------------------------
    def predict(self, X: Any) -> np.ndarray:
        check_is_fitted(self)
        if self.probability:
            return self.classes_[np.argmax(self.predict_proba(X), axis=1)]
        return self.model_.predict(validate_data(self, X, reset=False))

    def decision_function(self, X: Any) -> np.ndarray:
        """(n_samples,) for 2 classes, else (n_samples, n_classes); positive/largest = predicted.

        With `probability`: log p(class 1) - log p(class 0) for 2 classes, else log p centred
        over the classes. Without: the SVC's one-vs-rest decision values.
        """
        check_is_fitted(self)
        if not self.probability:
            return self.model_.decision_function(validate_data(self, X, reset=False))
        log_proba = self.predict_log_proba(X)
        if len(self.classes_) == 2:
            return log_proba[:, 1] - log_proba[:, 0]
        return log_proba - log_proba.mean(axis=1, keepdims=True)

    def _has_probability(self) -> bool:
        return bool(self.probability)

    @available_if(_has_probability)
    def predict_proba(self, X: Any) -> np.ndarray:
        check_is_fitted(self)
        return self.model_.predict_proba(validate_data(self, X, reset=False))

    @available_if(_has_probability)
    def predict_log_proba(self, X: Any) -> np.ndarray:
        return np.log(np.clip(self.predict_proba(X), np.finfo(float).tiny, None))


@contextlib.contextmanager
def _numpy_global_seed(seed: int) -> Iterator[None]:
    """Seed numpy's global RNG (pyswarms draws from it) and restore the caller's state after."""
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        yield
    finally:
        np.random.set_state(state)


@contextlib.contextmanager
def _quiet_pyswarms() -> Iterator[None]:
    """Keep pyswarms from reconfiguring logging: each of its Reporters (some made at import)
    calls `logging.config.dictConfig`, which replaces the root handlers and creates
    `report.log` in the working directory."""
    with mock.patch("logging.config.dictConfig"):
        yield
