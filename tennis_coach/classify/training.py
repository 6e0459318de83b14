"""Training and evaluation of the stroke classifier: datasets, pose cache, folds, model, model card.

A dataset is a folder of class-named subfolders holding clips (videos) or keypoint files, like
`strokes7/<class>/<class><n>.mp4`. Videos go through the pose pipeline once: the raw skeleton is
cached as `<cache_dir>/pose/<sha1 of the clip's bytes>-<sha1 of the pose options>.json`, so a
renamed or moved clip reuses it and another clip of the same name never does.

Models are skops archives (`StrokeModel.save`, `load_model`): no pickle, only trusted types.

Folds: within every class, clips are ordered by the number in their file name and cut into
`n_blocks` blocks of consecutive numbers (strokes7: n 1-4, 5-8, ..., 17-20); block k of every
class is test fold k. Neighbouring clips, often near-duplicates from one session, never straddle
train and test. The PSO search inside each training fold uses the remaining blocks as its groups.
"""

from __future__ import annotations

import hashlib
import importlib.abc
import inspect
import io
import json
import platform
import re
import sys
import time
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from importlib import metadata
from importlib.util import find_spec
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, ClassifierMixin, clone
from sklearn.metrics import accuracy_score, confusion_matrix, recall_score
from tqdm import tqdm

from tennis_coach.classify.ensemble import StrokeEnsemble
from tennis_coach.classify.psosvc import PSOSVC
from tennis_coach.classify.sequence_model import NEEDS_TORCH
from tennis_coach.errors import InputError, warn
from tennis_coach.features import FeatureConfig, channel_names, pair_matrix, prepare
from tennis_coach.files import write_atomic
from tennis_coach.models import STROKE_MODEL_FILE, shipped_path
from tennis_coach.pose.sequence import SkeletonSequence, load_keypoints

VIDEO_SUFFIXES = {".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm"}
KEYPOINT_SUFFIXES = {".json", ".csv"}
DEFAULT_MODEL_FILE = STROKE_MODEL_FILE
MODEL_FORMAT = "tennis_coach.stroke_model/2"  # /1: joblib pickles of tennis-coach 0.1.0
# The only types `load_model` lets skops build, besides its own safe set (numpy, scikit-learn).
TRUSTED_TYPES = (
    "tennis_coach.classify.training.StrokeModel",
    "tennis_coach.classify.training.MirrorAveragedClassifier",
    "tennis_coach.classify.psosvc.PSOSVC",
    "tennis_coach.classify.ensemble.StrokeEnsemble",
    "tennis_coach.classify.sequence_model.SequenceCNNClassifier",
    "sklearn.ensemble._forest.ExtraTreesClassifier",
    "sklearn.tree._classes.ExtraTreeClassifier",
    "sklearn.tree._tree.Tree",
    "tennis_coach.features.FeatureConfig",
    "tennis_coach.kinematics.KinematicsConfig",
    "sklearn.calibration._CalibratedClassifier",
    "sklearn.calibration._SigmoidCalibration",
    "tennis_coach.classify.handedness.HandModel",
    "tennis_coach.classify.handedness.HandednessClassifier",
    "tennis_coach.classify.contact.ContactModel",
)
VERSIONED = ("tennis-coach", "numpy", "scipy", "scikit-learn", "skops")
RETRAIN = "retrain with `tennis-coach train DATA -o MODEL.skops`"
# The 5 stroke families of the issue: backhand includes the slice, both volleys are volleys.
STROKE_FAMILIES = {
    "forehand": "forehand", "backhand": "backhand", "b_slice": "backhand",
    "f_volley": "volley", "b_volley": "volley", "serve": "serve", "smash": "smash",
}
# 2: the skeletons keep BlazePose's 3D world landmarks (entries of format 1 lack them: not read);
# 3: a pose whose hips lie outside the crop it ran on is dropped (`pipeline.hips_in_crop`)
POSE_CACHE_FORMAT = 3
CARD_LIBRARIES = ("tennis-coach", "numpy", "scipy", "pandas", "scikit-learn", "pyswarms",
                  "skops", "mediapipe")


# ----- datasets --------------------------------------------------------------------------------
@dataclass(frozen=True)
class StrokeDataset:
    """Clips of a class-folder dataset: path, class label and clip number of each."""

    root: Path
    paths: tuple[Path, ...]
    labels: np.ndarray
    clip_numbers: np.ndarray

    @property
    def classes(self) -> list[str]:
        return sorted(set(self.labels))

    def counts(self) -> dict[str, int]:
        return pd.Series(self.labels).value_counts().sort_index().to_dict()

    def subset(self, indices: Sequence[int]) -> "StrokeDataset":
        keep = np.asarray(indices, dtype=int)
        return StrokeDataset(self.root, tuple(self.paths[k] for k in keep), self.labels[keep],
                             self.clip_numbers[keep])


def discover(root: str | Path) -> StrokeDataset:
    """All clips or keypoint files in the class subfolders of `root`."""
    root = Path(root)
    if not root.is_dir():
        raise InputError(root, "not a folder of class subfolders")
    paths = sorted((p for d in sorted(root.iterdir()) if d.is_dir() and not d.name.startswith(".")
                    for p in d.iterdir() if p.suffix.lower() in VIDEO_SUFFIXES | KEYPOINT_SUFFIXES),
                   key=lambda p: (p.parent.name, clip_number(p), p.name))
    labels = np.array([p.parent.name for p in paths])
    if len(set(labels)) < 2:
        raise InputError(root, "need at least 2 class subfolders holding clips or keypoint files")
    return StrokeDataset(root, tuple(paths), labels, np.array([clip_number(p) for p in paths]))


@dataclass(frozen=True)
class MatchShots:
    """Shots in `<match>/shots/<class>_NNN.csv` layout (keypoints_movenet): one group per match."""

    paths: tuple[Path, ...]
    labels: np.ndarray
    matches: np.ndarray
    handedness: tuple[str, ...]  # per shot, from the match


def match_shots(root: str | Path, left_handed: Sequence[str] = ("nadal",)) -> MatchShots:
    """All shot CSVs under `root`; shots of the matches in `left_handed` are flagged left.

    The flag is per match, as a coach would give it per player: per-shot detection from wrist
    speed is unreliable on 30-frame MoveNet shots.
    """
    paths = tuple(sorted(Path(root).glob("*/shots/*.csv")))
    if not paths:
        raise InputError(root, "no <match>/shots/<class>_NNN.csv files")
    matches = np.array([p.parents[1].name for p in paths])
    return MatchShots(paths, np.array([p.stem.rsplit("_", 1)[0] for p in paths]), matches,
                      tuple("left" if m in left_handed else "right" for m in matches))


def clip_number(path: Path) -> int:
    """The last number in a file name (`forehand12.mp4` -> 12); -1 if there is none."""
    numbers = re.findall(r"\d+", path.stem)
    return int(numbers[-1]) if numbers else -1


def block_groups(labels: np.ndarray, clip_numbers: np.ndarray, n_blocks: int = 5) -> np.ndarray:
    """Fold id of each clip: its block of consecutive clip numbers within its class."""
    groups = np.empty(len(labels), dtype=int)
    for label in np.unique(labels):
        members = np.flatnonzero(labels == label)
        ordered = members[np.argsort(clip_numbers[members], kind="stable")]
        for block, chunk in enumerate(np.array_split(ordered, n_blocks)):
            groups[chunk] = block
    return groups


def pose_cache_path(path: Path, cache_dir: Path, options: Any = None) -> Path:
    """`<cache_dir>/pose/<sha1 of the clip's bytes>-<sha1 of the pose options and
    POSE_CACHE_FORMAT>.json`."""
    from tennis_coach.pipeline import PoseOptions

    content = hashlib.sha1(path.read_bytes()).hexdigest()
    settings = json.dumps({**asdict(options or PoseOptions()), "format": POSE_CACHE_FORMAT},
                          sort_keys=True, default=str)
    return cache_dir / "pose" / f"{content}-{hashlib.sha1(settings.encode()).hexdigest()[:12]}.json"


def cached_skeleton(path: Path, cache_dir: Path) -> SkeletonSequence:
    """Raw skeleton of a keypoint file, or of a video through the pose cache."""
    if path.suffix.lower() in KEYPOINT_SUFFIXES:
        return load_keypoints(path)
    cache = pose_cache_path(path, cache_dir)
    if cache.exists():
        return load_keypoints(cache)
    from tennis_coach.pipeline import extract_skeleton

    skeleton = extract_skeleton(path).skeleton
    skeleton.save(cache)
    return skeleton


def load_skeletons(dataset: StrokeDataset, cache_dir: Path, progress: bool = True
                   ) -> tuple[StrokeDataset, list[SkeletonSequence], dict[str, str]]:
    """Skeletons of every clip; a clip that fails (no person, corrupt file) is left out and
    reported in the returned {path: problem}, and the others go on."""
    skeletons, kept, skipped = [], [], {}
    for k, path in enumerate(tqdm(dataset.paths, desc="pose", disable=not progress)):
        try:
            skeletons.append(cached_skeleton(path, cache_dir))
            kept.append(k)
        except InputError as error:
            skipped[str(path)] = error.problem
    return dataset.subset(kept), skeletons, skipped


# ----- cross-validation ------------------------------------------------------------------------
@dataclass
class CVResult:
    """Out-of-fold predictions of a grouped cross-validation and the scores derived from them."""

    classes: list[str]
    y_true: np.ndarray
    y_pred: np.ndarray
    fold: np.ndarray  # test fold (group) of each sample
    fit_seconds: float

    @property
    def accuracy(self) -> float:
        return float(accuracy_score(self.y_true, self.y_pred))

    def fold_accuracy(self) -> dict[str, float]:
        return {str(f): float(accuracy_score(self.y_true[self.fold == f],
                                             self.y_pred[self.fold == f]))
                for f in np.unique(self.fold)}

    def recall(self) -> dict[str, float]:
        values = recall_score(self.y_true, self.y_pred, labels=self.classes, average=None,
                              zero_division=0)
        return dict(zip(map(str, self.classes), map(float, values)))

    def confusion(self) -> pd.DataFrame:
        """Rows: true class, columns: predicted class."""
        matrix = confusion_matrix(self.y_true, self.y_pred, labels=self.classes)
        return pd.DataFrame(matrix, index=pd.Index(self.classes, name="true"),
                            columns=pd.Index(self.classes, name="predicted"))

    def merged_accuracy(self, families: dict[str, str] = STROKE_FAMILIES) -> float | None:
        """Accuracy once classes are merged into families; None if a class has no family."""
        if not set(self.classes) <= set(families):
            return None
        merge = np.vectorize(families.get)
        return float(accuracy_score(merge(self.y_true), merge(self.y_pred)))

    def to_dict(self) -> dict[str, Any]:
        return {
            "accuracy": self.accuracy, "fold_accuracy": self.fold_accuracy(),
            "mean_fold_accuracy": float(np.mean(list(self.fold_accuracy().values()))),
            "family_accuracy": self.merged_accuracy(), "recall": self.recall(),
            "confusion": {"labels": [str(c) for c in self.classes],
                          "matrix": self.confusion().to_numpy().tolist()},
            "fit_seconds": self.fit_seconds,
        }


def grouped_cv(estimator: ClassifierMixin, X: Any, y: np.ndarray, groups: np.ndarray,
               progress: bool = True,
               fit: Callable[[Any, Any, np.ndarray, np.ndarray], Any] | None = None) -> CVResult:
    """Leave-one-group-out CV; the estimator gets the training groups when it takes them.

    `fit(model, X_train, y_train, groups_train)` overrides how a fold's model is fitted.
    """
    y = np.asarray(y)
    y_pred = np.empty_like(y)
    started = time.perf_counter()
    for group in tqdm(np.unique(groups), desc="folds", disable=not progress):
        test = groups == group
        model = clone(estimator)
        (fit or _fit_with_groups)(model, _rows(X, ~test), y[~test], groups[~test])
        y_pred[test] = model.predict(_rows(X, test))
    return CVResult(sorted(set(y)), y, y_pred, np.asarray(groups), time.perf_counter() - started)


def _rows(X: Any, mask: np.ndarray) -> Any:
    return X[mask] if hasattr(X, "shape") else [x for x, keep in zip(X, mask) if keep]


def _fit_with_groups(model: Any, X: Any, y: np.ndarray, groups: np.ndarray) -> None:
    """`model.fit(X, y, groups=groups)` when fit takes groups, else without."""
    if "groups" in inspect.signature(model.fit).parameters:
        model.fit(X, y, groups=groups)
    else:
        model.fit(X, y)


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
            _fit_with_groups(self.estimator_, flat, y, np.repeat(np.asarray(groups), 2))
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


# ----- the model -------------------------------------------------------------------------------
@dataclass
class StrokeModel:
    """A fitted classifier with the feature settings it was trained with."""

    estimator: MirrorAveragedClassifier
    feature_config: FeatureConfig = field(default_factory=FeatureConfig)
    info: dict[str, Any] = field(default_factory=dict)
    format: str = MODEL_FORMAT
    versions: dict[str, str] = field(default_factory=dict)  # libraries that made the model

    @property
    def classes(self) -> list[str]:
        return [str(c) for c in self.estimator.classes_]

    def predict_proba(self, pair: np.ndarray) -> np.ndarray:
        """(n_classes,) probabilities of one stroke from its (2, F) `mirror_pair` features."""
        return self.estimator.predict_proba(np.asarray(pair)[None])[0]

    def save(self, path: Path) -> Path:
        return write_skops(self, path)


def write_skops(model: Any, path: str | Path) -> Path:
    """Write a model dataclass with a `versions` field as a skops archive (no pickle),
    recording the library versions that made it if not yet."""
    sio = skops_io()
    model = model if model.versions else replace(model, versions=library_versions(VERSIONED))
    write_atomic(path, sio.dumps(model, compression=zipfile.ZIP_DEFLATED))
    return Path(path)


def skops_io() -> Any:
    """The `skops.io` module, imported without torch: at import it lists scikit-learn's
    estimators by importing every subpackage, and so torch through
    `sklearn.externals.array_api_compat.torch` when torch is installed (the import alone 1.4 s
    here, about 1 s of every `analyze`, for a module no model file needs; a package that fails to
    import is skipped). Once torch is loaded, hiding it saves nothing."""
    hidden = _NoTorch() if "torch" not in sys.modules else None
    if hidden:
        sys.meta_path.insert(0, hidden)
    try:
        import skops.io
    finally:
        if hidden:
            sys.meta_path.remove(hidden)
    return skops.io


class _NoTorch(importlib.abc.MetaPathFinder):
    """An import finder for which torch does not exist."""

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> None:
        if name.split(".")[0] == "torch":
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


def default_model_path() -> Path:
    """The shipped strokes7 model, as installed with the package `tennis_coach.models`."""
    return shipped_path(DEFAULT_MODEL_FILE)


DEFAULT_MODEL = default_model_path()


def load_model(path: str | Path | None = None) -> StrokeModel:
    """A model written by `StrokeModel.save` (default: the shipped strokes7 model).

    The file is read with skops, which builds only the types in `TRUSTED_TYPES` (never runs
    code from the file); anything else gets one InputError saying what the file is.
    """
    return read_skops(Path(path) if path is not None else DEFAULT_MODEL, StrokeModel,
                      MODEL_FORMAT, "stroke model", RETRAIN)


def read_skops(path: Path, kind: type, model_format: str, what: str, retrain: str) -> Any:
    """An object of type `kind` and `model_format` from a skops archive built only from
    `TRUSTED_TYPES`; InputError (ending with `retrain`) for anything else."""
    sio = skops_io()
    if not path.is_file():
        raise InputError(path, f"model file not found ({retrain})")
    if not zipfile.is_zipfile(path):
        raise InputError(path, f"not a readable model file: {_foreign_kind(path)} ({retrain})")
    try:
        untrusted = sorted(set(sio.get_untrusted_types(file=path)) - set(TRUSTED_TYPES))
    except Exception as error:  # skops raises many types on a zip that is not its own
        raise InputError(path, f"not a readable model file: a zip archive but no skops model "
                               f"({type(error).__name__}; {retrain})") from None
    if untrusted:
        raise InputError(path, f"refused: the file holds types a {what} never has "
                               f"({', '.join(untrusted[:3])}); {retrain}")
    try:
        model = sio.load(path, trusted=list(TRUSTED_TYPES))
    except Exception as error:  # the archive's content does not fit these library versions
        raise InputError(path, f"cannot be read with {_versions_text()} "
                               f"({type(error).__name__}): {retrain}") from None
    if not isinstance(model, kind) or model.format != model_format:
        found = getattr(model, "format", type(model).__name__)
        raise InputError(path, f"not a tennis_coach {what} of format {model_format} "
                               f"(found {found}): {retrain}")
    _warn_if_versions_differ(path, model.versions, retrain)
    return model


def _foreign_kind(path: Path) -> str:
    """What a file that is not a skops archive looks like."""
    with path.open("rb") as file:
        head = file.read(2)
    if head[:1] == b"\x80":
        return "a Python pickle, refused because loading it could run code"
    if head[:1] == b"\x78":  # zlib: how joblib compresses (tennis-coach 0.1.0 models)
        return "a compressed joblib pickle, refused because loading it could run code"
    return "not a skops archive"


def _versions_text(names: Sequence[str] = ("scikit-learn", "skops")) -> str:
    installed = library_versions(names)
    return ", ".join(f"{name} {installed[name]}" for name in names)


def _warn_if_versions_differ(path: Path, made_with: dict[str, str], retrain: str) -> None:
    """Warn when the model was made with another minor version of scikit-learn."""
    made = made_with.get("scikit-learn", "unknown")
    here = library_versions(("scikit-learn",))["scikit-learn"]
    if made.split(".")[:2] != here.split(".")[:2]:
        warn(path, f"model made with scikit-learn {made}, this is {here}: if the classes look "
                   f"wrong, {retrain}")


# ----- training --------------------------------------------------------------------------------
@dataclass(frozen=True)
class TrainingOptions:
    """What `train` does: folds, PSO budget, the CNN member's epochs, seed."""

    n_blocks: int = 5
    n_particles: int = 10
    n_iterations: int = 10
    cnn_epochs: int = 150
    random_state: int = 0
    feature_config: FeatureConfig = field(default_factory=FeatureConfig)

    def __post_init__(self) -> None:
        # 3 blocks at least: the PSO search inside a training fold cross-validates on the others
        for option, value, least in (("--blocks", self.n_blocks, 3),
                                     ("--particles", self.n_particles, 1),
                                     ("--iterations", self.n_iterations, 1),
                                     ("--cnn-epochs", self.cnn_epochs, 1),
                                     ("--seed", self.random_state, 0)):
            if value < least:
                raise InputError(option, f"must be at least {least}, got {value}")

    def estimator(self) -> StrokeEnsemble:
        """The default model: calibrated PSOSVC + extra trees + 1D-CNN (`classify.ensemble`)."""
        window = (self.feature_config.n_samples, len(channel_names()))
        return StrokeEnsemble(n_particles=self.n_particles, n_iterations=self.n_iterations,
                              cnn_window=window, cnn_epochs=self.cnn_epochs,
                              random_state=self.random_state)

    def svm(self) -> MirrorAveragedClassifier:
        """The PSO-tuned SVM alone, mirror-averaged."""
        return MirrorAveragedClassifier(PSOSVC(n_particles=self.n_particles,
                                               n_iterations=self.n_iterations,
                                               random_state=self.random_state))


def train(data: str | Path, model_path: str | Path, cache_dir: str | Path = ".cache",
          options: TrainingOptions = TrainingOptions(), command: str = "",
          progress: bool = True) -> dict[str, Any]:
    """Cross-validate, fit on all of `data`, write the model and its card; returns the card."""
    if find_spec("torch") is None:  # before the pose and the PSO, not after
        raise InputError(None, NEEDS_TORCH)
    found = discover(data)
    _check_class_sizes(found, options.n_blocks)
    dataset, skeletons, skipped = load_skeletons(found, Path(cache_dir), progress)
    for path, problem in skipped.items():
        warn(path, f"skipped: {problem}")
    if len(set(dataset.labels)) < 2:
        raise InputError(data, "fewer than 2 classes left with a readable clip")
    _check_class_sizes(dataset, options.n_blocks)
    X = pair_matrix(skeletons, options.feature_config, progress,
                    stroke_contacts(skeletons, options.feature_config))
    groups = block_groups(dataset.labels, dataset.clip_numbers, options.n_blocks)
    cv = grouped_cv(options.estimator(), X, dataset.labels, groups, progress)
    started = time.perf_counter()
    estimator = options.estimator().fit(X, dataset.labels, groups=groups)
    card = model_card(dataset, options, cv, estimator, command,
                      fit_seconds=time.perf_counter() - started)
    card["data"]["skipped"] = skipped
    card["name"] = Path(model_path).name
    model = StrokeModel(estimator, options.feature_config, card)
    model.save(Path(model_path))
    write_model_card(Path(model_path), card, cv.confusion())
    return card


def stroke_contacts(skeletons: Sequence[SkeletonSequence],
                    config: FeatureConfig = FeatureConfig()) -> list[int]:
    """The contact of each one-stroke clip as the segmenter finds it on the faster wrist's side
    (its most prominent stroke, else the wrist's peak speed), the windows `analyze` classifies.

    (Taking them on the side the hand model reads instead, as `analyze` segments, was measured
    and not kept: block CV through analyze 0.821 against 0.836 for these.)"""
    from tennis_coach.segment import main_stroke

    return [main_stroke(prepare(skeleton, "auto", config))[0].contact for skeleton in skeletons]


def _check_class_sizes(dataset: StrokeDataset, n_blocks: int) -> None:
    """InputError if a class has fewer clips than cross-validation folds."""
    small = {label: n for label, n in dataset.counts().items() if n < n_blocks}
    if small:
        listed = ", ".join(f"{label} ({n})" for label, n in small.items())
        raise InputError(dataset.root, f"fewer clips than the {n_blocks} CV folds in class(es) "
                                       f"{listed}: add clips or lower --blocks")


def model_card(dataset: StrokeDataset, options: TrainingOptions, cv: CVResult,
               ensemble: StrokeEnsemble, command: str, fit_seconds: float) -> dict[str, Any]:
    estimator = ensemble.members_[0].estimator_
    return {
        "model": ("StrokeEnsemble: the mean of the class probabilities of PSOSVC (StandardScaler "
                  "+ RBF SVC, log10 C and gamma searched by PSO), ExtraTreesClassifier"
                  + (" and a 1D-CNN over the sampled channels (SequenceCNNClassifier)"
                     if ensemble.cnn_window is not None else "")
                  + ", each trained on every clip and its mirror image with probabilities "
                  "averaged over both, calibrated by a temperature fitted on out-of-group "
                  "predictions"),
        "command": command,
        "data": {"folder": str(dataset.root), "n_clips": len(dataset.paths),
                 "classes": dataset.classes, "counts": dataset.counts()},
        "pose": ("videos: tennis_coach.pipeline.extract_skeleton (region-growing player crop, "
                 "BlazePose), cached in the pose cache; keypoint files: read as given"),
        "features": ("tennis_coach.features.mirror_pair: cleaned body-frame, facing-normalised "
                     "channels resampled around the contact the segmenter finds, their summary "
                     "statistics and wrist-path shape descriptors, for the clip and its mirror "
                     "image"),
        "split": (f"grouped {options.n_blocks}-fold CV: in every class, clips ordered by the "
                  f"number in their name are cut into {options.n_blocks} blocks of consecutive "
                  "numbers; block k of every class is test fold k. The PSO search inside a "
                  "training fold uses the other blocks as groups."),
        "options": _plain(asdict(options)),
        "cv": cv.to_dict(),
        "final_fit": {"best_params": estimator.best_params_,
                      "best_log10_params": estimator.best_log10_params_,
                      "cv_accuracy_at_best": estimator.best_score_,
                      "cost_history": estimator.cost_history_.tolist(),
                      "n_cost_evaluations": estimator.n_cost_evaluations_,
                      "temperature": ensemble.temperature_,
                      "fit_seconds": fit_seconds},
        "environment": {"python": platform.python_version(), "libraries": library_versions()},
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def library_versions(names: Sequence[str] = CARD_LIBRARIES) -> dict[str, str]:
    versions = {}
    for name in names:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


def write_model_card(model_path: Path, card: dict[str, Any], confusion: pd.DataFrame) -> None:
    """`<model>.card.json`, `<model>.card.md` and `<model>.confusion.png` next to the model."""
    stem = model_path.with_suffix("")
    png = stem.with_name(f"{stem.name}.confusion.png")
    write_atomic(png, confusion_png(confusion, f"{card['data']['folder']}: grouped CV"))
    write_atomic(stem.with_name(f"{stem.name}.card.json"), json.dumps(card, indent=2))
    write_atomic(stem.with_name(f"{stem.name}.card.md"), card_markdown(card, confusion, png.name))


def confusion_png(confusion: pd.DataFrame, title: str) -> bytes:
    """The confusion matrix as a PNG image."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 5))
    ax.imshow(confusion.to_numpy(), cmap="Blues")
    ax.set_xticks(range(len(confusion.columns)), confusion.columns, rotation=45, ha="right")
    ax.set_yticks(range(len(confusion.index)), confusion.index)
    for (i, j), count in np.ndenumerate(confusion.to_numpy()):
        ax.text(j, i, str(count), ha="center", va="center")
    ax.set(xlabel="predicted", ylabel="true", title=title)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    return buffer.getvalue()


def card_markdown(card: dict[str, Any], confusion: pd.DataFrame, png_name: str) -> str:
    cv, fit = card["cv"], card["final_fit"]
    family = ("" if cv["family_accuracy"] is None else
              f"- accuracy with classes merged into 5 families (forehand, backhand incl. slice, "
              f"volley, serve, smash): **{cv['family_accuracy']:.3f}**\n")
    recall = "\n".join(f"| {name} | {value:.2f} |" for name, value in cv["recall"].items())
    libraries = ", ".join(f"{k} {v}" for k, v in card["environment"]["libraries"].items())
    skipped = "".join(f"\n- left out, {problem}: `{path}`"
                      for path, problem in card["data"].get("skipped", {}).items())
    return f"""# Stroke classifier model card

{card['model']}

## Training
- command: `{card['command']}`
- pose: {card['pose']}
- features: {card['features']}
- data: `{card['data']['folder']}`, {card['data']['n_clips']} clips, classes and counts: \
{card['data']['counts']}{skipped}
- split: {card['split']}
- final model: C = {fit['best_params']['C']:.4g}, gamma = {fit['best_params']['gamma']:.4g} \
(CV accuracy there {fit['cv_accuracy_at_best']:.3f}, {fit['n_cost_evaluations']} cost \
evaluations, {fit['fit_seconds']:.1f} s)

## Cross-validated scores (out-of-fold predictions)
- accuracy: **{cv['accuracy']:.3f}** (per fold: \
{', '.join(f'{v:.3f}' for v in cv['fold_accuracy'].values())})
{family}
| class | recall |
|---|---|
{recall}

Confusion matrix (rows true, columns predicted):

{markdown_table(confusion)}

![confusion matrix]({png_name})

## Environment
Python {card['environment']['python']}; {libraries}. Created {card['created']}.
"""


def markdown_table(table: pd.DataFrame) -> str:
    """A DataFrame as a markdown table, its index as the first column."""
    corner = f"{table.index.name or ''} \\ {table.columns.name or ''}"
    header = [corner] + list(map(str, table.columns))
    rows = [[str(i)] + [str(v) for v in row] for i, row in zip(table.index, table.to_numpy())]
    lines = [header, ["---"] * len(header)] + rows
    return "\n".join("| " + " | ".join(line) + " |" for line in lines)


def _plain(value: Any) -> Any:
    """JSON-ready copy of nested dataclass dicts (tuples to lists)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value
