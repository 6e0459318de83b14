"""The contact frame, learned from by-eye labels: `ContactModel`.

The segmenter finds a stroke at a peak of the hitting wrist's speed, but in 2D that peak lands
up to 0.5 s from the ball in about half the clips (the follow-through across the body moves
faster on screen than the swing towards the camera; a serve's peaks are the racket drop and
the swing down). `ContactModel` scores every frame of a stroke's search span
(`segment.search_spans`) "the ball meets the strings here" with extremely randomised trees on
per-frame features of the right-handed skeleton (`frame_features`): the 43 feature channels of
`features.frame_channels` (body-frame positions, joint angles, wrist speeds and distance, body
turn), their rates of change, and the hitting wrist's speed relative to its highest in the
span, at the frame and `CONTEXT_S` before and after it. The stroke then moves to the best frame
(`segment.moved_contacts`: motion start, end and phases found again around it).

`train_contact_model` fits it from a CSV of clips or keypoint files with their contact frame
(`tennis-coach contact train`), with leave-one-group-out figures on its card; the shipped
`models/contact.skops` is trained on the by-eye contacts of 105 strokes7 clips (see its card;
the other 35 labelled strokes7 clips and the serves are kept for measuring).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.ensemble import ExtraTreesClassifier
from tqdm import tqdm

from tennis_coach.classify.labels import LabelledFiles, read_labelled_files
from tennis_coach.features import frame_channels
from tennis_coach.files import write_atomic
from tennis_coach.kinematics import MIN_GRADIENT_FRAMES
from tennis_coach.models import CONTACT_MODEL_FILE, shipped_path
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.segment import (SegmentConfig, Stroke, clip_span, moved_contacts,
                                  search_spans, side_and_strokes, smoothed_speed)

CONTACT_MODEL_FORMAT = "tennis_coach.contact_model/1"
DEFAULT_CONTACT_MODEL_FILE = CONTACT_MODEL_FILE
RETRAIN_CONTACTS = "retrain with `tennis-coach contact train LABELS.csv -o MODEL.skops`"
CONTEXT_S = 0.1  # the features also hold the skeleton this long before and after the frame
POSITIVE_FRAMES = 1  # training: frames this close to the labelled contact count as contact
TOLERANCE_FRAMES = 3  # the card's figure: share of contacts found this close to the label


def frame_features(prepared: SkeletonSequence, span: tuple[int, int]) -> np.ndarray:
    """(last - first + 1, F) features of the frames of `span` = (first, last) of a cleaned,
    right-handed sequence (see the module docstring)."""
    return span_features(prepared, [span])[0]


def span_features(prepared: SkeletonSequence, spans: list[tuple[int, int]]
                  ) -> list[np.ndarray]:
    """`frame_features` of several spans of one sequence, its channels computed once."""
    channels = np.nan_to_num(frame_channels(prepared).to_numpy(dtype=float))
    n = len(channels)
    rates = (np.gradient(channels, axis=0) * prepared.fps if n >= MIN_GRADIENT_FRAMES
             else np.zeros_like(channels))
    speed = smoothed_speed(prepared, SegmentConfig())
    shift = max(1, int(round(CONTEXT_S * prepared.fps)))
    shifted = [np.clip(np.arange(n) + step, 0, n - 1) for step in (-shift, shift)]
    features = []
    for first, last in spans:  # the span's rows only: a long clip's strokes are many
        rows = slice(first, last + 1)
        relative = (speed / max(float(speed[rows].max()), 1e-6))[:, None]
        columns = [channels[rows], rates[rows], relative[rows]]
        for at in shifted:
            columns += [channels[at[rows]], relative[at[rows]]]
        features.append(np.concatenate(columns, axis=1))
    return features


@dataclass
class ContactModel:
    """A fitted frame scorer (`ExtraTreesClassifier`) and where it came from."""

    estimator: ExtraTreesClassifier
    info: dict[str, Any] = field(default_factory=dict)
    format: str = CONTACT_MODEL_FORMAT
    versions: dict[str, str] = field(default_factory=dict)

    def refine(self, prepared: SkeletonSequence, strokes: list[Stroke],
               config: SegmentConfig = SegmentConfig()) -> list[Stroke]:
        """The strokes with their contacts moved to the most likely frame of their spans (a
        stroke whose span is empty stays as it is)."""
        spans = search_spans(strokes, prepared.n_frames, prepared.fps, config)
        kept = [k for k, (first, last) in enumerate(spans) if first <= last]
        features = span_features(prepared, [spans[k] for k in kept])
        contacts = [spans[k][0] + int(np.argmax(self.estimator.predict_proba(f)[:, 1]))
                    for k, f in zip(kept, features)]
        moved = moved_contacts(prepared, [strokes[k] for k in kept], contacts,
                               [spans[k] for k in kept], config)
        out = list(strokes)
        for k, stroke in zip(kept, moved):
            out[k] = stroke
        return out

    def save(self, path: str | Path) -> Path:
        from tennis_coach.classify.model_files import write_skops

        return write_skops(self, path)


def default_contact_model_path() -> Path:
    """The shipped contact model, installed with the package `tennis_coach.models`."""
    return shipped_path(DEFAULT_CONTACT_MODEL_FILE)


def load_contact_model(path: str | Path | None = None) -> ContactModel:
    """A model written by `ContactModel.save` (default: the shipped one), read like stroke
    models (`classify.model_files.read_skops`: trusted types only)."""
    from tennis_coach.classify.model_files import read_skops

    return read_skops(Path(path) if path is not None else default_contact_model_path(),
                      ContactModel, CONTACT_MODEL_FORMAT, "contact model", RETRAIN_CONTACTS)


# ----- training -------------------------------------------------------------------------------
def read_contact_labels(csv_path: str | Path, root: str | Path | None = None) -> LabelledFiles:
    """A CSV with columns `file` and `contact_frame` (the decoded frame, from 0; optional
    `group`); files are relative to `root` (default: the CSV's folder)."""
    return read_labelled_files(csv_path, "contact_frame", _frame_number, "a frame number >= 0",
                               root)


def _frame_number(text: str) -> int | None:
    return int(text) if text.strip().isdigit() else None


@dataclass(frozen=True)
class LabelledClip:
    """One labelled file as the contact model sees it: its frames' features, labelled frame."""

    features: np.ndarray  # (n, F) frames of the span
    first: int  # frame position of the span's first frame
    contact: int  # frame position of the labelled contact


def labelled_clips(labels: LabelledFiles, cache_dir: Path, hands: Any = None,
                   progress: bool = True) -> list[LabelledClip]:
    """Each file's skeleton as `analyze` prepares it (cleaned; hitting side read by the hand
    model `hands`, default the shipped one) and its whole span, away from the clip's ends."""
    from tennis_coach.classify.handedness import load_hand_model
    from tennis_coach.datasets import cached_skeleton
    from tennis_coach.kinematics import clean

    hands = load_hand_model() if hands is None else hands
    clips = []
    for path, frame in tqdm(list(zip(labels.paths, labels.values)), desc="contact features",
                            disable=not progress):
        skeleton = cached_skeleton(path, cache_dir).uniform()
        _, prepared, _ = side_and_strokes(skeleton, clean(skeleton)[0], "auto", hands)
        span = clip_span(prepared.n_frames, prepared.fps)
        contact = int(np.argmin(np.abs(prepared.frame_index - int(frame))))
        clips.append(LabelledClip(frame_features(prepared, span), span[0], contact))
    return clips


def fit_contact_model(clips: list[LabelledClip], random_state: int = 0) -> ExtraTreesClassifier:
    """Trees scoring frames as contact (within `POSITIVE_FRAMES` of the label) or not."""
    X = np.concatenate([clip.features for clip in clips])
    y = np.concatenate([np.abs(clip.first + np.arange(len(clip.features)) - clip.contact)
                        <= POSITIVE_FRAMES for clip in clips]).astype(int)
    model = ExtraTreesClassifier(n_estimators=200, min_samples_leaf=3, class_weight="balanced",
                                 n_jobs=1, random_state=random_state)
    return model.fit(X, y)


def grouped_contact_offsets(clips: list[LabelledClip], groups: np.ndarray) -> np.ndarray:
    """Leave-one-group-out offsets (frames) of the found contact from the labelled one."""
    offsets = np.zeros(len(clips), dtype=int)
    for group in np.unique(groups):
        test = groups == group
        trees = fit_contact_model([c for c, t in zip(clips, test) if not t])
        for k in np.flatnonzero(test):
            scores = trees.predict_proba(clips[k].features)[:, 1]
            offsets[k] = clips[k].first + int(np.argmax(scores)) - clips[k].contact
    return offsets


def train_contact_model(labels_csv: str | Path, model_path: str | Path,
                        root: str | Path | None = None, cache_dir: str | Path = ".cache",
                        command: str = "", progress: bool = True) -> dict[str, Any]:
    """Leave-one-group-out figures, fit on every labelled file, write the model and its card
    (`<model>.card.json`); returns the card."""
    from tennis_coach.classify.model_files import library_versions

    labels = read_contact_labels(labels_csv, root)
    clips = labelled_clips(labels, Path(cache_dir), progress=progress)
    started = time.perf_counter()
    offsets = np.abs(grouped_contact_offsets(clips, labels.groups))
    within = offsets <= TOLERANCE_FRAMES
    model = ContactModel(fit_contact_model(clips))
    card = {
        "model": "ExtraTreesClassifier (200 trees, leaves of 3, balanced classes) scoring each "
                 f"frame as contact (within {POSITIVE_FRAMES} frame of the label) from "
                 "`contact.frame_features`; a stroke's contact is its span's best frame",
        "labels": str(labels.source), "command": command, "files": len(clips),
        "leave_one_group_out": {
            f"within_{TOLERANCE_FRAMES}_frames": round(float(within.mean()), 3),
            "median_offset_frames": float(np.median(offsets)),
            "groups": {str(g): round(float(within[labels.groups == g].mean()), 3)
                       for g in np.unique(labels.groups)}},
        "fit_seconds": round(time.perf_counter() - started, 1),
        "libraries": library_versions(),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    model = replace(model, info={"name": Path(model_path).stem, "files": len(clips),
                                 "leave_one_group_out": card["leave_one_group_out"]})
    model.save(model_path)
    write_atomic(Path(model_path).with_suffix(".card.json"), json.dumps(card, indent=2))
    return card
