"""Which hand holds the racket, read from the stroke itself: `HandednessClassifier`, `HandModel`.

The wrist-speed rule (`kinematics.detect_handedness`: the faster wrist) is misled by a
two-handed backhand and by a free arm that moves fast; on Nadal's shots in keypoints_movenet it
says left-handed for about a quarter of them. This model reads the hitting arm from the
features the stroke classifier uses (`features.mirror_pair`: the stroke and its mirror image,
both read with `right_*` as the hitting arm). For a stroke whose hitting hand is known, one of
the two views has the racket arm on `right_*` and the other has the free arm there;
`HandednessClassifier` learns a score "this view's `right_*` arm holds the racket" from both
views of every labelled stroke (the two classes are exactly balanced, so the answer does not
lean towards the majority hand, and right-handers alone are enough to train it). A new stroke
is right-handed when its own view scores higher than its mirror image; a clip's side adds the
margins of its strokes.

`train_hand_model` fits it from a CSV of clips or keypoint files with their hitting hand
(`tennis-coach handedness train`), with leave-one-group-out figures on its card; the shipped
`models/handedness.skops` is trained on by-eye labels (strokes7, serves) and keypoints_movenet
(see its card).
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC
from tqdm import tqdm

from tennis_coach.classify.labels import LabelledFiles, read_labelled_files
from tennis_coach.features import FeatureConfig, mirror_pair, stroke_window
from tennis_coach.files import write_atomic
from tennis_coach.models import HAND_MODEL_FILE, shipped_path
from tennis_coach.pose.sequence import SkeletonSequence

HANDS = ("right", "left")
HAND_MODEL_FORMAT = "tennis_coach.hand_model/1"
DEFAULT_HAND_MODEL_FILE = HAND_MODEL_FILE
RETRAIN_HANDS = "retrain with `tennis-coach handedness train LABELS.csv -o MODEL.skops`"


class HandednessClassifier(ClassifierMixin, BaseEstimator):
    """Hitting hand ("right" / "left") of strokes given as (n, 2, F) mirror pairs.

    Inside: StandardScaler + RBF SVC scoring single views (`C`, `gamma` as in `SVC`).
    `decision_function` is the score of the stroke's own view minus that of its mirror image:
    positive means right-handed (`classes_[1]`, as scikit-learn orders binary classes).
    """

    def __init__(self, C: float = 3.0, gamma: str | float = "scale"):
        self.C = C
        self.gamma = gamma

    def fit(self, X: Any, y: Any) -> "HandednessClassifier":
        X, y = _pairs(X), np.asarray(y)
        unknown = sorted(set(y.tolist()) - set(HANDS))
        if unknown:
            raise ValueError(f"hitting hands must be 'right' or 'left', got {unknown[:3]}")
        # view 0 has the racket arm on right_* for a right-hander, view 1 for a left-hander
        racket_view = np.column_stack([y == "right", y == "left"]).reshape(-1)
        self.model_ = make_pipeline(StandardScaler(), SVC(C=self.C, gamma=self.gamma))
        self.model_.fit(_views(X), racket_view.astype(int))
        self.classes_ = np.array(["left", "right"])
        return self

    def decision_function(self, X: Any) -> np.ndarray:
        X = _pairs(X)
        scores = self.model_.decision_function(_views(X)).reshape(len(X), 2)
        return scores[:, 0] - scores[:, 1]

    def predict(self, X: Any) -> np.ndarray:
        return np.where(self.decision_function(X) > 0, "right", "left")


def _pairs(X: Any) -> np.ndarray:
    X = np.asarray(X, dtype=float)
    if X.ndim != 3 or X.shape[1] != 2:
        raise ValueError(f"expected (n_strokes, 2, n_features) mirror pairs, got shape {X.shape}")
    return X


def _views(X: np.ndarray) -> np.ndarray:
    """(2n, F) rows, unknown values as 0 (the pelvis, as in `features`)."""
    return np.nan_to_num(X.reshape(-1, X.shape[2]), nan=0.0, posinf=0.0, neginf=0.0)


@dataclass
class HandModel:
    """A fitted `HandednessClassifier` with the feature settings it was trained with."""

    estimator: HandednessClassifier
    feature_config: FeatureConfig = field(default_factory=FeatureConfig)
    info: dict[str, Any] = field(default_factory=dict)
    format: str = HAND_MODEL_FORMAT
    versions: dict[str, str] = field(default_factory=dict)

    def margins(self, skeleton: SkeletonSequence, contacts: Sequence[int]) -> np.ndarray:
        """(len(contacts),) right-minus-left margin of the strokes at these frame positions of
        a raw (or cleaned) skeleton in the clip's own orientation."""
        pairs = [mirror_pair(*stroke_window(skeleton, contact, self.feature_config),
                             self.feature_config) for contact in contacts]
        return self.estimator.decision_function(np.stack(pairs)) if pairs else np.zeros(0)

    def side(self, skeleton: SkeletonSequence, contacts: Sequence[int]) -> str:
        """'right' or 'left' for the whole clip: the sign of the summed margins."""
        return "left" if self.margins(skeleton, contacts).sum() < 0 else "right"

    def save(self, path: str | Path) -> Path:
        from tennis_coach.classify.model_files import write_skops

        return write_skops(self, path)


def default_hand_model_path() -> Path:
    """The shipped hand model, installed with the package `tennis_coach.models`."""
    return shipped_path(DEFAULT_HAND_MODEL_FILE)


def load_hand_model(path: str | Path | None = None) -> HandModel:
    """A model written by `HandModel.save` (default: the shipped one), read like stroke models
    (`classify.model_files.read_skops`: trusted types only)."""
    from tennis_coach.classify.model_files import read_skops

    return read_skops(Path(path) if path is not None else default_hand_model_path(), HandModel,
                      HAND_MODEL_FORMAT, "hand model", RETRAIN_HANDS)


# ----- training -------------------------------------------------------------------------------
def read_hand_labels(csv_path: str | Path, root: str | Path | None = None) -> LabelledFiles:
    """A CSV with columns `file` and `hitting_hand` (optional `group`); files are relative to
    `root` (default: the CSV's folder). InputError naming the line of the first problem."""
    return read_labelled_files(csv_path, "hitting_hand", lambda v: v if v in HANDS else None,
                               "right or left", root)


def label_pairs(labels: LabelledFiles, cache_dir: Path, config: FeatureConfig = FeatureConfig(),
                progress: bool = True) -> np.ndarray:
    """(n, 2, F) mirror pairs of each file's main stroke, at the contact `analyze` finds
    before it knows the hand (the wrist-speed side), as `HandModel.margins` sees them."""
    from tennis_coach.datasets import cached_skeleton
    from tennis_coach.segment import stroke_contacts

    pairs = []
    for path in tqdm(labels.paths, desc="hand features", disable=not progress):
        skeleton = cached_skeleton(path, cache_dir).uniform()
        contact = stroke_contacts([skeleton], config)[0]
        pairs.append(mirror_pair(*stroke_window(skeleton, contact, config), config))
    return np.stack(pairs)


def grouped_hand_cv(X: np.ndarray, hands: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """Leave-one-group-out predicted hands."""
    predicted = np.empty(len(hands), dtype=object)
    for group in np.unique(groups):
        test = groups == group
        predicted[test] = HandednessClassifier().fit(X[~test], hands[~test]).predict(X[test])
    return predicted


def train_hand_model(labels_csv: str | Path, model_path: str | Path,
                     root: str | Path | None = None, cache_dir: str | Path = ".cache",
                     command: str = "", progress: bool = True) -> dict[str, Any]:
    """Leave-one-group-out figures, fit on every labelled file, write the model and its card
    (`<model>.card.json`); returns the card."""
    from tennis_coach.classify.model_files import library_versions

    labels = read_hand_labels(labels_csv, root)
    config = FeatureConfig()
    X = label_pairs(labels, Path(cache_dir), config, progress)
    started = time.perf_counter()
    predicted = grouped_hand_cv(X, labels.values, labels.groups)
    right = predicted == labels.values
    per_group = {str(g): {"files": int((labels.groups == g).sum()),
                          "correct": round(float(right[labels.groups == g].mean()), 3)}
                 for g in np.unique(labels.groups)}
    model = HandModel(HandednessClassifier().fit(X, labels.values), config)
    card = {
        "model": "HandednessClassifier: StandardScaler + RBF SVC (C 3, gamma scale) scoring "
                 "each view of a stroke's mirror pair; right-handed when the stroke's own view "
                 "scores higher than its mirror image",
        "labels": str(labels.source), "command": command,
        "files": len(labels.paths),
        "hands": {h: int((labels.values == h).sum()) for h in HANDS},
        "leave_one_group_out": {"correct": round(float(right.mean()), 3), "groups": per_group},
        "fit_seconds": round(time.perf_counter() - started, 1),
        "libraries": library_versions(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    model = replace(model, info={"name": Path(model_path).stem, **{
        k: card[k] for k in ("files", "hands", "leave_one_group_out")}})
    model.save(model_path)
    write_atomic(Path(model_path).with_suffix(".card.json"), json.dumps(card, indent=2))
    return card
