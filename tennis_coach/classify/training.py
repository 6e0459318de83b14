"""Training the stroke classifier: `tennis-coach train`'s options, cross-validation over block
folds, the final fit, the model file and its card.

The data sets and the pose cache are in `tennis_coach.datasets`, cross-validation in
`classify.validation`, model files in `classify.model_files`, cards in `classify.cards`. The
PSO search inside each training fold uses the remaining blocks as its groups.
"""

from __future__ import annotations

import platform
import time
from dataclasses import asdict, dataclass, field
from importlib.util import find_spec
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tennis_coach import datasets, segment
from tennis_coach.classify import cards, ensemble, model_files, validation
from tennis_coach.classify.psosvc import PSOSVC
from tennis_coach.classify.sequence_model import NEEDS_TORCH
from tennis_coach.deprecation import moved_names
from tennis_coach.errors import InputError, warn
from tennis_coach.features import FeatureConfig, channel_names, pair_matrix
from tennis_coach.pose.sequence import load_keypoints

# Names this module held before tennis-coach 0.2, now in the module of their job: they still
# work for one release, with a DeprecationWarning naming the new place.
__getattr__ = moved_names(__name__, {
    **{name: "tennis_coach.datasets" for name in (
        "VIDEO_SUFFIXES", "KEYPOINT_SUFFIXES", "POSE_CACHE_FORMAT", "StrokeDataset", "discover",
        "MatchShots", "match_shots", "clip_number", "block_groups", "pose_cache_path",
        "cached_skeleton", "load_skeletons")},
    **{name: "tennis_coach.classify.validation"
       for name in ("STROKE_FAMILIES", "CVResult", "grouped_cv")},
    **{name: "tennis_coach.classify.model_files" for name in (
        "DEFAULT_MODEL_FILE", "MODEL_FORMAT", "TRUSTED_TYPES", "VERSIONED", "RETRAIN",
        "CARD_LIBRARIES", "StrokeModel", "write_skops", "skops_io", "default_model_path",
        "DEFAULT_MODEL", "load_model", "read_skops", "library_versions")},
    **{name: "tennis_coach.classify.cards"
       for name in ("write_model_card", "confusion_png", "card_markdown", "markdown_table")},
    "MirrorAveragedClassifier": "tennis_coach.classify.ensemble",
    "stroke_contacts": "tennis_coach.segment",
})


@dataclass(frozen=True)
class TrainingOptions:
    """What `train` does: folds, PSO budget, the CNN member's epochs, seed."""

    n_blocks: int = 5
    n_particles: int = 10
    n_iterations: int = 10
    cnn_epochs: int = 150
    random_state: int = 0
    feature_config: FeatureConfig = field(default_factory=FeatureConfig)
    extra_shots: str | None = None  # a keypoints_movenet-style folder added to every training set
    shots_per_match: int = 4  # of each class the data set shares, drawn from every match

    def __post_init__(self) -> None:
        # 3 blocks at least: the PSO search inside a training fold cross-validates on the others
        for option, value, least in (("--blocks", self.n_blocks, 3),
                                     ("--particles", self.n_particles, 1),
                                     ("--iterations", self.n_iterations, 1),
                                     ("--cnn-epochs", self.cnn_epochs, 1),
                                     ("--seed", self.random_state, 0),
                                     ("--shots-per-match", self.shots_per_match, 1)):
            if value < least:
                raise InputError(option, f"must be at least {least}, got {value}")

    def estimator(self) -> ensemble.StrokeEnsemble:
        """The default model: calibrated PSOSVC + extra trees + 1D-CNN (`classify.ensemble`)."""
        window = (self.feature_config.n_samples, len(channel_names()))
        return ensemble.StrokeEnsemble(n_particles=self.n_particles,
                                       n_iterations=self.n_iterations, cnn_window=window,
                                       cnn_epochs=self.cnn_epochs, random_state=self.random_state)

    def svm(self) -> ensemble.MirrorAveragedClassifier:
        """The PSO-tuned SVM alone, mirror-averaged."""
        return ensemble.MirrorAveragedClassifier(PSOSVC(n_particles=self.n_particles,
                                                        n_iterations=self.n_iterations,
                                                        random_state=self.random_state))


def train(data: str | Path, model_path: str | Path, cache_dir: str | Path = ".cache",
          options: TrainingOptions = TrainingOptions(), command: str = "",
          progress: bool = True) -> dict[str, Any]:
    """Cross-validate, fit on all of `data`, write the model and its card; returns the card."""
    if find_spec("torch") is None:  # before the pose and the PSO, not after
        raise InputError(None, NEEDS_TORCH)
    found = datasets.discover(data)
    _check_class_sizes(found, options.n_blocks)
    dataset, skeletons, skipped = datasets.load_skeletons(found, Path(cache_dir), progress)
    for path, problem in skipped.items():
        warn(path, f"skipped: {problem}")
    if len(set(dataset.labels)) < 2:
        raise InputError(data, "fewer than 2 classes left with a readable clip")
    _check_class_sizes(dataset, options.n_blocks)
    X = pair_matrix(skeletons, options.feature_config, progress,
                    segment.stroke_contacts(skeletons, options.feature_config))
    groups = datasets.block_groups(dataset.labels, dataset.clip_numbers, options.n_blocks)
    shots = (ShotRows.read(options.extra_shots, options.shots_per_match, dataset.classes,
                           options.feature_config, options.random_state)
             if options.extra_shots else None)
    cv = validation.grouped_cv(options.estimator(), X, dataset.labels, groups, progress,
                               fit=shots.fitted if shots else None)
    started = time.perf_counter()
    estimator = (shots.fitted(options.estimator(), X, dataset.labels, groups) if shots
                 else options.estimator().fit(X, dataset.labels, groups=groups))
    card = model_card(dataset, options, cv, estimator, command,
                      fit_seconds=time.perf_counter() - started)
    card["data"]["skipped"] = skipped
    if shots:
        card["data"]["extra_shots"] = shots.summary()
    card["name"] = Path(model_path).name
    model = model_files.StrokeModel(estimator, options.feature_config, card)
    model.save(Path(model_path))
    cards.write_model_card(Path(model_path), card, cv.confusion())
    return card


@dataclass(frozen=True)
class ShotRows:
    """Features of match shots (`datasets.match_shots`) added to every training set: to each
    cross-validation fold's training blocks (never to its test block, so the figure is that of
    the data set's clips) and to the final fit. In the PSO's and the calibration's inner folds,
    the shots of one match stay in one block; the temperature is fitted on the clips alone."""

    folder: str
    shots: datasets.MatchShots
    X: np.ndarray

    @classmethod
    def read(cls, folder: str, per_class_and_match: int, classes: list[str],
             config: FeatureConfig, seed: int) -> "ShotRows":
        shots = datasets.match_shots(folder)
        shots = shots.drawn(per_class_and_match, [c for c in classes if c in set(shots.labels)],
                            seed)
        if not shots.paths:
            raise InputError(folder, f"no shot of the classes {', '.join(classes)}")
        skeletons = [load_keypoints(path) for path in shots.paths]
        X = pair_matrix(skeletons, config, contacts=segment.stroke_contacts(skeletons, config))
        return cls(str(folder), shots, X)

    def added(self, X: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.concatenate([X, self.X]), np.concatenate([y, self.shots.labels])

    def added_groups(self, groups: np.ndarray) -> np.ndarray:
        """`groups` and, after them, each shot's: match k of the sorted matches goes to the k-th
        of `groups`' blocks, cycling."""
        blocks = np.unique(groups)
        names = sorted(set(self.shots.matches))
        return np.concatenate([groups, [blocks[names.index(m) % len(blocks)]
                                        for m in self.shots.matches]])

    def fitted(self, model: ensemble.StrokeEnsemble, X: np.ndarray, y: np.ndarray,
               groups: np.ndarray) -> ensemble.StrokeEnsemble:
        """`model` fitted on the clips and the shots (also a fold's fit in
        `validation.grouped_cv`); its temperature is fitted on the clips' out-of-group
        predictions alone, so their probabilities keep their meaning."""
        clips = np.arange(len(y) + len(self.shots.paths)) < len(y)
        return model.fit(*self.added(X, y), groups=self.added_groups(groups),
                         calibrate_on=clips)

    def summary(self) -> dict[str, Any]:
        return {"folder": self.folder, "n_shots": len(self.shots.paths),
                "counts": pd.Series(self.shots.labels).value_counts().sort_index().to_dict(),
                "matches": sorted(set(self.shots.matches.tolist()))}


def _check_class_sizes(dataset: datasets.StrokeDataset, n_blocks: int) -> None:
    """InputError if a class has fewer clips than cross-validation folds."""
    small = {label: n for label, n in dataset.counts().items() if n < n_blocks}
    if small:
        listed = ", ".join(f"{label} ({n})" for label, n in small.items())
        raise InputError(dataset.root, f"fewer clips than the {n_blocks} CV folds in class(es) "
                                       f"{listed}: add clips or lower --blocks")



def model_card(dataset: datasets.StrokeDataset, options: TrainingOptions, cv: validation.CVResult,
               fitted: ensemble.StrokeEnsemble, command: str, fit_seconds: float) -> dict[str, Any]:
    """The card of a model: what it is, its data, split, options, CV figures and environment."""
    estimator = fitted.members_[0].estimator_
    return {
        "model": ("StrokeEnsemble: the mean of the class probabilities of PSOSVC (StandardScaler "
                  "+ RBF SVC, log10 C and gamma searched by PSO), ExtraTreesClassifier"
                  + (" and a 1D-CNN over the sampled channels (SequenceCNNClassifier)"
                     if fitted.cnn_window is not None else "")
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
                      "temperature": fitted.temperature_,
                      "fit_seconds": fit_seconds},
        "environment": {"python": platform.python_version(), "libraries": model_files.library_versions()},
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }



def _plain(value: Any) -> Any:
    """JSON-ready copy of nested dataclass dicts (tuples to lists)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value
