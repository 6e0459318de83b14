"""Where the data sets and the pose cache live: class-folder discovery, clip numbers, block folds,
the MoveNet match shots, and the content-keyed pose cache.

A dataset is a folder of class-named subfolders holding clips (videos) or keypoint files, like
`strokes7/<class>/<class><n>.mp4`. Videos go through the pose pipeline once: the raw skeleton is
cached as `<cache_dir>/pose/<sha1 of the clip's bytes>-<sha1 of the pose options>.json`, so a
renamed or moved clip reuses it and another clip of the same name never does.

Folds: within every class, clips are ordered by the number in their file name and cut into
`n_blocks` blocks of consecutive numbers (strokes7: n 1-4, 5-8, ..., 17-20); block k of every
class is test fold k. Neighbouring clips, often near-duplicates from one session, never straddle
train and test.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from tennis_coach.errors import InputError
from tennis_coach.pose.sequence import SkeletonSequence, load_keypoints

VIDEO_SUFFIXES = {".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm"}
KEYPOINT_SUFFIXES = {".json", ".csv"}
# 2: the skeletons keep BlazePose's 3D world landmarks (entries of format 1 lack them: not read);
# 3: a pose whose hips lie outside the crop it ran on is dropped (`pipeline.hips_in_crop`)
POSE_CACHE_FORMAT = 3
# Pose options added after the cache format: left out of the key at these defaults, so the keys
# of the clips posed before them stay valid (their results are the same).
KEY_NEUTRAL_DEFAULTS = {"player": "auto"}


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

    def subset(self, indices: Sequence[int]) -> "MatchShots":
        keep = np.asarray(indices, dtype=int)
        return MatchShots(tuple(self.paths[k] for k in keep), self.labels[keep],
                          self.matches[keep], tuple(self.handedness[k] for k in keep))

    def drawn(self, per_class_and_match: int, classes: Sequence[str], seed: int = 0
              ) -> "MatchShots":
        """At most `per_class_and_match` shots of each of `classes` from every match, drawn at
        random (`seed`), in file order."""
        rng = np.random.default_rng(seed)
        picked = [k for match in np.unique(self.matches) for label in sorted(classes)
                  for k in rng.permutation(np.flatnonzero((self.matches == match) &
                                                          (self.labels == label)))
                  [:per_class_and_match]]
        return self.subset(sorted(picked))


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
    values = {k: v for k, v in asdict(options or PoseOptions()).items()  # how a long clip is
              if k != "chunks" and KEY_NEUTRAL_DEFAULTS.get(k, ...) != v}  # split: no change
    settings = json.dumps({**values, "format": POSE_CACHE_FORMAT}, sort_keys=True, default=str)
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


