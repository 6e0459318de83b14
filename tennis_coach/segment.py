"""Stroke segmentation: find each stroke in a long clip, with its contact frame and phases.

A stroke is a burst of the hitting wrist's speed relative to the pelvis (torso lengths per
second, so the thresholds do not depend on the player's size in the image). On the cleaned,
right-handed sequence:
- the speed is smoothed (Gaussian, `smooth_s`); when the hitting wrist is seen (confidence at
  least `min_confidence`) in under `min_seen_fraction` of the frames, the other wrist's speed is
  used (a wrist hidden behind the body, or a two-handed backhand read as the other hand);
- thresholds adapt to the clip: a peak is a stroke when it is at least `min_peak_speed` high (an
  absolute floor, low enough for a slow volley), at least `min_prominence` x its height
  prominent, at least `min_relative_height` x the highest stroke within `relative_window_s` of it
  (a ready-position bounce, a toss or a second bump of the same swing is not a stroke), and
  `min_separation_s` from a higher stroke, and not within `edge_margin_s` of the clip's first or
  last frame (where the filters' edges make the speed jump); its frame is the *contact* (in 2D
  the wrist's peak speed lands at or just after the ball, and at the racket's fastest point for
  a shadow swing); a clip shorter than that margin on both sides of a peak
  (`min_stroke_frames`), or with a skeleton in fewer frames, holds no stroke, and
  `short_clip_reason` says so;
- the motion starts at the last frame before contact where the speed is below `rest_fraction`
  of the peak (the wrist at rest), and ends at the first such frame after contact;
- `analyze` then moves each contact to the frame the learned contact model finds most likely
  within the stroke's search span (`search_spans`, `moved_contacts`, `classify.contact`): the
  speed peak lands up to 0.5 s from the ball in half the clips, and a serve's on the racket drop
  or the swing down;
- phases: *ready* (`ready_s` before the motion starts), *backswing* (from the motion start to
  the frame where the wrist is farthest from where it will be at contact), *forward swing* (from
  there to contact), *contact* (the contact frame), *follow-through* (after contact to the end).
Seconds are those of the sequence's frame rate: give a slow-motion clip at its real-time rate
(`pipeline.load_skeleton` with `slow_motion`), so thresholds refer to the real motion.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np
import pandas as pd
from scipy.ndimage import gaussian_filter1d, median_filter

from tennis_coach.features import FeatureConfig, body_frame, contact_frame, prepare
from tennis_coach.kinematics import MIN_GRADIENT_FRAMES, to_right_handed
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.pose.skeleton import JOINT_INDEX

PHASES = ("ready", "backswing", "forward_swing", "contact", "follow_through")


@dataclass(frozen=True)
class SegmentConfig:
    """Thresholds of the segmenter (seconds of real time)."""

    smooth_s: float = 0.05
    min_confidence: float = 0.3  # wrist positions less sure than this are interpolated over
    min_seen_fraction: float = 0.5  # hitting wrist seen in fewer frames: use the other wrist
    min_peak_speed: float = 1.0  # torso lengths per s
    min_prominence: float = 0.3  # fraction of the peak's own height
    min_relative_height: float = 0.7  # of the highest stroke within relative_window_s
    relative_window_s: float = 2.5
    min_separation_s: float = 1.25  # chosen on strokes7 n = 1..20 (docs/classify.md)
    rest_fraction: float = 0.2
    ready_s: float = 0.3
    max_half_span_s: float = 1.5  # a stroke reaches at most this far either side of contact
    edge_margin_s: float = 0.15  # no contact this close to the clip's ends (as in `features`)


@dataclass(frozen=True)
class Phase:
    """One phase of a stroke: frames [start, end) by position in the sequence."""

    name: str
    start: int
    end: int


@dataclass(frozen=True)
class Stroke:
    """One stroke: frames [start, end) and the contact frame, by position in the sequence."""

    start: int
    contact: int
    end: int
    peak_speed: float  # torso lengths per second
    phases: tuple[Phase, ...]

    def to_dict(self, sequence: SkeletonSequence) -> dict[str, Any]:
        """First and last source frame (inclusive) and start and end time (s; the end is where
        the last frame ends) of the stroke and of each phase."""
        frames, times = sequence.frame_index, sequence.time_s
        last = sequence.n_frames - 1

        def span(start: int, end: int) -> dict[str, Any]:  # an empty last phase: the last frame
            return {"start_frame": int(frames[min(start, last)]),
                    "end_frame": int(frames[min(end, last + 1) - 1]),
                    "start_s": round(float(times[min(start, last)]), 3),
                    "end_s": round(float(times[min(end, last)]), 3)}

        return {**span(self.start, self.end), "contact_frame": int(frames[self.contact]),
                "contact_s": round(float(times[self.contact]), 3),
                "peak_wrist_speed": round(self.peak_speed, 2),
                "phases": [{"name": p.name, **span(p.start, p.end)} for p in self.phases]}


def find_strokes(sequence: SkeletonSequence, handedness: str = "auto",
                 config: SegmentConfig = SegmentConfig()) -> list[Stroke]:
    """All strokes in `sequence` (raw or cleaned), in time order."""
    return strokes_in(prepare(sequence, handedness), config)


def strokes_in(prepared: SkeletonSequence, config: SegmentConfig = SegmentConfig()
               ) -> list[Stroke]:
    """Strokes of a sequence already cleaned and made right-handed (`features.prepare`)."""
    index, wrist = _wrist_path(prepared, config)
    speed = _smoothed_speed(prepared, index, wrist, config)
    contacts = [int(c) for c in contact_frames(speed, prepared.fps, config)]
    return [_stroke(speed, wrist, contact, lower, upper, prepared.fps, config)
            for contact, (lower, upper) in zip(contacts, _halfway_bounds(contacts, len(speed)))]


def _halfway_bounds(contacts: list[int], n_frames: int) -> list[tuple[int, int]]:
    """Per contact, the frames [lower, upper] halfway to the neighbouring contacts."""
    return [((contacts[k - 1] + c) // 2 + 1 if k else 0,
             (c + contacts[k + 1]) // 2 if k + 1 < len(contacts) else n_frames - 1)
            for k, c in enumerate(contacts)]


def stroke_at(prepared: SkeletonSequence, contact: int,
              config: SegmentConfig = SegmentConfig()) -> Stroke:
    """The stroke around a known contact frame position (e.g. in a one-stroke clip)."""
    index, wrist = _wrist_path(prepared, config)
    speed = _smoothed_speed(prepared, index, wrist, config)
    return _stroke(speed, wrist, contact, 0, len(speed) - 1, prepared.fps, config)


def search_spans(strokes: list[Stroke], n_frames: int, fps: float,
                 config: SegmentConfig = SegmentConfig()) -> list[tuple[int, int]]:
    """Per stroke, the frames [first, last] where its contact may be: halfway to the
    neighbouring strokes' contacts, at most `max_half_span_s` from its own, and not within
    `edge_margin_s` of the clip's ends (where a clip too short for that margin keeps them)."""
    reach = int(round(config.max_half_span_s * fps))
    first, last = clip_span(n_frames, fps, config)
    contacts = [s.contact for s in strokes]
    return [(max(lower, contact - reach, first), min(upper, contact + reach, last))
            for contact, (lower, upper) in zip(contacts, _halfway_bounds(contacts, n_frames))]


def min_stroke_frames(fps: float, config: SegmentConfig = SegmentConfig()) -> int:
    """The fewest frames a clip at `fps` needs to hold a stroke: its contact is a speed peak
    (a frame either side) at least `edge_margin_s` from both ends (`contact_frames`)."""
    return 2 * max(int(config.edge_margin_s * fps), 1) + 1


def short_clip_reason(sequence: SkeletonSequence, config: SegmentConfig = SegmentConfig(),
                      real_time: bool = False) -> str | None:
    """Why `sequence` cannot hold a stroke: fewer frames than `min_stroke_frames`, or fewer
    with a skeleton (before cleaning fills gaps; `real_time`: its rate is a slow-motion clip's
    real-time rate); None when it can."""
    needed = min_stroke_frames(sequence.fps, config)
    seen = int(sequence.detected().sum())
    at = f"at least {needed} frames at {sequence.fps:g} fps{' in real time' if real_time else ''}"
    if sequence.n_frames < needed:
        n = sequence.n_frames
        return f"{n} frame{'' if n == 1 else 's'}: too short to hold a stroke ({at})"
    if seen < needed:
        return (f"skeleton in {seen} of {sequence.n_frames} frames: too few to hold a stroke "
                f"({at})")
    return None


def clip_span(n_frames: int, fps: float, config: SegmentConfig = SegmentConfig()
              ) -> tuple[int, int]:
    """The clip's frames [first, last] a contact may be on: not within `edge_margin_s` of its
    ends, unless the clip is too short for that margin."""
    margin = int(config.edge_margin_s * fps)
    return (margin, n_frames - 1 - margin) if n_frames > 2 * margin else (0, n_frames - 1)


def moved_contacts(prepared: SkeletonSequence, strokes: list[Stroke], contacts: list[int],
                   spans: list[tuple[int, int]], config: SegmentConfig = SegmentConfig()
                   ) -> list[Stroke]:
    """Each stroke around another contact frame within its span (motion start and end, phases
    found again around it), keeping its peak speed."""
    index, wrist = _wrist_path(prepared, config)
    speed = _smoothed_speed(prepared, index, wrist, config)
    return [replace(_stroke(speed, wrist, contact, min(first, stroke.start),
                            max(last, stroke.end - 1), prepared.fps, config),
                    peak_speed=stroke.peak_speed)
            for stroke, contact, (first, last) in zip(strokes, contacts, spans)]


def tracked_wrist(prepared: SkeletonSequence, config: SegmentConfig = SegmentConfig()) -> str:
    """`right_wrist` (the hitting wrist), or `left_wrist` when the hitting one is rarely seen."""
    seen = {name: float((prepared.confidence[:, JOINT_INDEX[name]] >= config.min_confidence)
                        .mean()) if prepared.n_frames else 0.0
            for name in ("right_wrist", "left_wrist")}
    hidden = seen["right_wrist"] < config.min_seen_fraction
    return "left_wrist" if hidden and seen["left_wrist"] > seen["right_wrist"] else "right_wrist"


def main_stroke(prepared: SkeletonSequence, config: SegmentConfig = SegmentConfig()
                ) -> tuple[Stroke, bool]:
    """The stroke of a one-stroke clip: the most prominent one the segmenter finds, else the
    stroke around the hitting wrist's peak speed (a volley too slow to count); and whether the
    segmenter found it."""
    strokes = strokes_in(prepared, config)
    if strokes:
        return max(strokes, key=lambda s: s.peak_speed), True
    return stroke_at(prepared, contact_frame(prepared), config), False


class HandReader(Protocol):
    """What reads the hitting side from a clip's strokes (`classify.handedness.HandModel`)."""

    def side(self, skeleton: SkeletonSequence, contacts: list[int]) -> str: ...


def side_and_strokes(skeleton: SkeletonSequence, cleaned: SkeletonSequence, handedness: str,
                     hands: HandReader | None, config: SegmentConfig = SegmentConfig()
                     ) -> tuple[str, SkeletonSequence, list[Stroke]]:
    """The hitting side, the cleaned skeleton with that arm on `right_*`, and its strokes.

    `handedness` "auto": the side of the faster wrist first, then (with a hand model) the side
    `hands` reads from the strokes found there (or from the main stroke when none counts); the
    strokes are found again when it differs. `skeleton` is the raw one the features read."""
    prepared, side = to_right_handed(cleaned, handedness)
    strokes = strokes_in(prepared, config)
    if hands is None or handedness != "auto":
        return side, prepared, strokes
    contacts = [s.contact for s in strokes] or [main_stroke(prepared, config)[0].contact]
    found = hands.side(skeleton, contacts)
    if found == side:
        return side, prepared, strokes
    prepared, _ = to_right_handed(cleaned, found)
    return found, prepared, strokes_in(prepared, config)


def stroke_contacts(skeletons: Sequence[SkeletonSequence],
                    config: FeatureConfig = FeatureConfig()) -> list[int]:
    """The contact of each one-stroke clip as the segmenter finds it on the faster wrist's side
    (its most prominent stroke, else the wrist's peak speed), the windows `analyze` classifies.

    (Taking them on the side the hand model reads instead, as `analyze` segments, was measured
    and not kept: block CV through analyze 0.821 against 0.836 for these.)"""
    return [main_stroke(prepare(skeleton, "auto", config))[0].contact for skeleton in skeletons]


def smoothed_speed(prepared: SkeletonSequence, config: SegmentConfig = SegmentConfig()
                   ) -> np.ndarray:
    """(T,) hitting (`tracked_wrist`) wrist speed in torso lengths per second, gaps filled,
    smoothed.

    Wrist positions below `min_confidence` are interpolated over; the path then goes through a
    running median `2 * smooth_s` long, which removes pose glitches of a few frames (in slow
    motion a one-frame jump would otherwise make a speed peak as high as a real stroke's); the
    speed is then Gaussian-smoothed (`smooth_s`).
    """
    return _smoothed_speed(prepared, *_wrist_path(prepared, config), config)


def _wrist_path(prepared: SkeletonSequence, config: SegmentConfig) -> tuple[int, np.ndarray]:
    """Joint index of the `tracked_wrist` and its (T, 2) body-frame path."""
    index = JOINT_INDEX[tracked_wrist(prepared, config)]
    return index, body_frame(prepared)[:, index]


def _smoothed_speed(prepared: SkeletonSequence, index: int, wrist: np.ndarray,
                    config: SegmentConfig) -> np.ndarray:
    fps = prepared.fps
    wrist = wrist.copy()
    wrist[prepared.confidence[:, index] < config.min_confidence] = np.nan
    wrist = pd.DataFrame(wrist).interpolate(limit_direction="both").fillna(0.0).to_numpy()
    window = 2 * int(config.smooth_s * fps) + 1
    wrist = median_filter(wrist, size=(window, 1), mode="nearest")
    if len(wrist) < MIN_GRADIENT_FRAMES:
        return np.zeros(len(wrist))
    speed = np.linalg.norm(np.gradient(wrist, axis=0), axis=1) * fps
    return gaussian_filter1d(speed, max(config.smooth_s * fps, 1e-3), mode="nearest")


def contact_frames(speed: np.ndarray, fps: float, config: SegmentConfig) -> np.ndarray:
    """Frame positions of the speed peaks that count as strokes (see the module docstring).

    Peaks are first filtered by height and relative prominence; then, highest first, each one
    is kept unless a kept one within `relative_window_s` is more than 1 / `min_relative_height`
    times higher or one is within `min_separation_s`. None in a clip shorter than
    `min_stroke_frames`.
    """
    # imported here: scipy.signal takes 0.7 s to import, which `analyze` would spend before it
    # starts the pose (`analysis._skeleton_and_models`) instead of beside it
    from scipy.signal import find_peaks, peak_prominences

    if len(speed) < min_stroke_frames(fps, config):
        return np.array([], dtype=int)
    peaks, _ = find_peaks(speed, height=config.min_peak_speed)
    margin = int(config.edge_margin_s * fps)
    peaks = peaks[(peaks >= margin) & (peaks < len(speed) - margin)]
    if not len(peaks):
        return peaks
    peaks = peaks[peak_prominences(speed, peaks)[0] >= config.min_prominence * speed[peaks]]
    separation, window = config.min_separation_s * fps, config.relative_window_s * fps
    kept: list[int] = []
    for peak in peaks[np.argsort(-speed[peaks], kind="stable")]:
        near = [speed[other] for other in kept if abs(peak - other) < window]
        if near and speed[peak] < config.min_relative_height * max(near):
            continue
        if all(abs(peak - other) >= separation for other in kept):
            kept.append(int(peak))
    return np.array(sorted(kept), dtype=int)


def _stroke(speed: np.ndarray, wrist: np.ndarray, contact: int, lower: int, upper: int,
            fps: float, config: SegmentConfig) -> Stroke:
    """The stroke around one contact within frames [lower, upper] (halfway to its neighbours)."""
    reach = int(round(config.max_half_span_s * fps))
    lower, upper = max(lower, contact - reach), min(upper, contact + reach)
    rest = speed < config.rest_fraction * speed[contact]
    before = np.flatnonzero(rest[lower:contact])
    after = np.flatnonzero(rest[contact + 1:upper + 1])
    motion_start = lower + int(before[-1]) if before.size else lower
    end = contact + 1 + int(after[0]) if after.size else upper
    start = max(lower, motion_start - int(round(config.ready_s * fps)))
    distance = np.linalg.norm(wrist[motion_start:contact + 1] - wrist[contact], axis=1)
    top = motion_start + int(np.nanargmax(distance)) if np.isfinite(distance).any() else contact
    bounds = (start, motion_start, top, contact, contact + 1, end + 1)
    phases = tuple(Phase(name, a, b) for name, a, b in zip(PHASES, bounds[:-1], bounds[1:]))
    return Stroke(start, contact, end + 1, float(speed[contact]), phases)
