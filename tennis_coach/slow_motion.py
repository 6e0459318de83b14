"""Slow-motion factor of a clip, from the ball's flight: a ball in the air falls at g.

A clip played k times slower than real time shows the ball falling k^2 times slower, so the
ratio of the fall acceleration measured in the clip to g gives k = 1 / sqrt(ratio). The scale is
the ball itself (6.7 cm across, measured across its motion), at its own depth, so neither the
player's size nor the camera's distance enters. Each ball track (`tennis_coach.ball`) is cut into
pieces that one parabola fits (between bounces and hits); a piece counts as a flight when the
ball is big enough to measure and of a steady size (a wavering ruler measures nothing), travels
several diameters, stays clear of the player's body (the ball in the tossing hand, or a yellow
patch of clothing, is not in free flight), flies alone (balls carried in a basket come in
groups) and falls measurably. Topspin makes a ball fall faster than g, backspin slower, so one
flight can be out by a factor of about 1.4 on k; the estimate is the median over the flights. A
clip without a measurable flight (a real-speed ball is a faint streak, or out of view) reads as
real time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tennis_coach.ball import BALL_DIAMETER_M, BallDetections, BallTrack, find_balls_in_clip
from tennis_coach.errors import InputError
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.video import DEFAULT_MAX_SIDE_PX

GRAVITY_M_S2 = 9.81

# Limbs and trunk the ball must stay clear of to be in flight.
BODY_SEGMENTS = (("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"),
                 ("left_shoulder", "left_hip"), ("right_shoulder", "right_hip"),
                 ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
                 ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"),
                 ("left_hip", "left_knee"), ("left_knee", "left_ankle"),
                 ("right_hip", "right_knee"), ("right_knee", "right_ankle"),
                 ("nose", "left_shoulder"), ("nose", "right_shoulder"))


@dataclass(frozen=True)
class SlowMotionConfig:
    """What makes a ball track a measurable flight, and when a clip counts as slowed."""

    min_steps: int = 10  # frames with the ball in a flight
    min_diameter_px: float = 5.0
    min_travel_diameters: float = 6.0
    fit_tolerance_diameters: float = 0.15  # RMS distance to the parabola (at least 1 px)
    body_clearance_torso: float = 0.5  # distance to the nearest limb, in torso lengths
    # the ball's size may change this much over a flight (more: it moves in depth, and
    # perspective bends its path)
    max_diameter_change: float = 0.12
    # the ball's measured size may spread this much over a flight (interquartile range over the
    # median): a ruler that wavers (a blurred streak) does not measure the fall
    max_diameter_spread: float = 0.2
    max_camera_diameters: float = 1.0  # camera motion per frame, in ball diameters
    neighbour_diameters: float = 5.0  # another candidate this close is a neighbour
    max_crowded_share: float = 0.1  # of a flight's frames with a neighbour
    slowed_from: float = 1.5  # factors below this read as real time


@dataclass(frozen=True)
class Flight:
    """One ball flight: frames, and its fall acceleration as a fraction of g."""

    first_frame: int
    last_frame: int
    gravity_ratio: float  # measured fall / g at the clip's frame rate: 1 / factor^2
    gravity_ratio_sd: float
    diameter_px: float

    @property
    def factor(self) -> float:
        return 1.0 / math.sqrt(self.gravity_ratio)


@dataclass(frozen=True)
class SlowMotionEstimate:
    """How many times slower than real time the clip plays (1.0: real time, or not known)."""

    factor: float
    flights: tuple[Flight, ...]
    measured: bool  # False: no flight to measure, so the factor is an assumption

    @property
    def slowed(self) -> bool:
        return self.factor > 1.0

    def to_dict(self) -> dict:
        return {"factor": self.factor, "measured": self.measured,
                "flights": [{"frames": [f.first_frame, f.last_frame],
                             "factor": round(f.factor, 2)} for f in self.flights]}


def check_measurable_input(path: str | Path) -> None:
    """InputError unless `path` is a video (a keypoint file has no frames to find the ball in)."""
    from tennis_coach.pipeline import KEYPOINT_SUFFIXES

    if Path(path).suffix.lower() in KEYPOINT_SUFFIXES:
        raise InputError(path, "--slow-motion auto needs a video (it measures the ball's fall); "
                               "give the factor of a keypoint file")


def estimate_slow_motion(path: str | Path, skeleton: SkeletonSequence | None = None,
                         config: SlowMotionConfig = SlowMotionConfig(),
                         start_frame: int = 0, end_frame: int | None = None,
                         max_side_px: int = DEFAULT_MAX_SIDE_PX) -> SlowMotionEstimate:
    """The slow-motion factor of a video's frames [start_frame, end_frame) from its ball
    flights (`skeleton`: the clip's raw skeleton in pixels, to leave out the ball while it is
    on the body); a long clip's ball is looked for in a sample of its frames (`ball`)."""
    detections = find_balls_in_clip(path, start_frame, end_frame, max_side_px)
    return factor_from_balls(detections, skeleton, config)


def factor_from_balls(detections: BallDetections, skeleton: SkeletonSequence | None = None,
                      config: SlowMotionConfig = SlowMotionConfig()) -> SlowMotionEstimate:
    """The slow-motion factor from a clip's ball tracks."""
    flights = []
    others = _points_by_frame(detections.tracks)
    for k, track in enumerate(detections.tracks):
        if skeleton is not None:
            track = track.subset(clear_of_body(track, skeleton, config.body_clearance_torso))
        for piece in parabolic_pieces(track, config):
            flight = measure_flight(piece, detections.fps)
            if _measurable(flight, piece, config) and _alone(piece, k, others, config):
                flights.append(flight)
    if not flights:
        return SlowMotionEstimate(1.0, (), False)
    ratio = float(np.median([f.gravity_ratio for f in flights]))
    factor = 1.0 / math.sqrt(ratio)
    return SlowMotionEstimate(round(factor, 1) if factor >= config.slowed_from else 1.0,
                              tuple(flights), True)


def _points_by_frame(tracks: list[BallTrack]) -> dict[int, list[tuple[int, np.ndarray]]]:
    """frame number -> (track number, image position) of every tracked candidate."""
    points: dict[int, list[tuple[int, np.ndarray]]] = {}
    for k, track in enumerate(tracks):
        for frame, xy in zip(track.frame_index, track.image_xy_px):
            points.setdefault(int(frame), []).append((k, xy))
    return points


def _alone(piece: BallTrack, track_number: int, others: dict[int, list[tuple[int, np.ndarray]]],
           config: SlowMotionConfig) -> bool:
    """Whether the ball flies alone: a ball in the air has no other ball-coloured moving blob
    beside it, while yellow patches on a person or balls carried in a hand or basket come in
    groups (at most `max_crowded_share` of the frames with a neighbour within
    `neighbour_diameters`)."""
    reach = config.neighbour_diameters * float(np.median(piece.diameter_px))
    crowded = [any(k != track_number and np.linalg.norm(xy - point) < reach
                   for k, xy in others.get(int(frame), []))
               for frame, point in zip(piece.frame_index, piece.image_xy_px)]
    return float(np.mean(crowded)) <= config.max_crowded_share


def clear_of_body(track: BallTrack, skeleton: SkeletonSequence,
                  clearance_torso: float) -> np.ndarray:
    """(n,) True where the ball is farther than `clearance_torso` from every limb (frames
    without a skeleton count as clear)."""
    row_of = {int(f): k for k, f in enumerate(skeleton.frame_index)}
    names = skeleton.joint_names
    pairs = [(names.index(a), names.index(b)) for a, b in BODY_SEGMENTS
             if a in names and b in names]
    limit = clearance_torso * skeleton.torso_length()
    clear = np.ones(len(track), bool)
    for k, (frame, point) in enumerate(zip(track.frame_index, track.image_xy_px)):
        row = row_of.get(int(frame))
        if row is None:
            continue
        xy = skeleton.xy[row]
        distances = np.array([_segment_distance(point, xy[a], xy[b]) for a, b in pairs])
        clear[k] = not (distances[np.isfinite(distances)] < limit).any()
    return clear


def _segment_distance(point: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance from a point to the segment a-b (nan when a joint is missing)."""
    ab = b - a
    t = np.clip(np.dot(point - a, ab) / max(float(np.dot(ab, ab)), 1e-9), 0.0, 1.0)
    return float(np.linalg.norm(point - (a + t * ab)))


def parabolic_pieces(track: BallTrack, config: SlowMotionConfig) -> list[BallTrack]:
    """Consecutive pieces of a track that one parabola per axis fits within the tolerance,
    each grown as long as it fits (a bounce or a hit ends one)."""
    tolerance = max(1.0, config.fit_tolerance_diameters * float(np.median(track.diameter_px))
                    ) if len(track) else 1.0
    pieces, start, n = [], 0, config.min_steps
    while start + n <= len(track):
        end = start + n
        if _fit_rms(track.subset(slice(start, end))) > tolerance:
            start += 1
            continue
        while end < len(track) and _fit_rms(track.subset(slice(start, end + 1))) <= tolerance:
            end += 1
        pieces.append(track.subset(slice(start, end)))
        start = end
    return pieces


def _design(steps: np.ndarray) -> np.ndarray:
    centred = steps - steps.mean()
    return np.column_stack([centred ** 2, centred, np.ones_like(centred)])


def _fit_rms(piece: BallTrack) -> float:
    """RMS distance of the positions to their best parabola in time."""
    design = _design(piece.step.astype(float))
    coef, *_ = np.linalg.lstsq(design, piece.xy_px, rcond=None)
    return float(np.sqrt(((piece.xy_px - design @ coef) ** 2).sum(axis=1).mean()))


def measure_flight(piece: BallTrack, fps: float) -> Flight:
    """The piece's vertical acceleration as a fraction of g, with its standard error."""
    design = _design(piece.step.astype(float))
    coef, *_ = np.linalg.lstsq(design, piece.xy_px[:, 1], rcond=None)
    residual = piece.xy_px[:, 1] - design @ coef
    sigma2 = float((residual ** 2).sum()) / max(len(piece) - 3, 1)
    sd = math.sqrt(sigma2 * np.linalg.inv(design.T @ design)[0, 0])
    diameter = float(np.median(piece.diameter_px))
    gravity_px = GRAVITY_M_S2 * diameter / BALL_DIAMETER_M / fps ** 2  # px per step^2
    return Flight(int(piece.frame_index[0]), int(piece.frame_index[-1]),
                  2 * float(coef[0]) / gravity_px, 2 * sd / gravity_px, diameter)


def _measurable(flight: Flight, piece: BallTrack, config: SlowMotionConfig) -> bool:
    """Big and far-travelled enough, of a steady size, in the picture's plane, under a steady
    camera, and falling measurably."""
    diameter = flight.diameter_px
    travel = float(np.linalg.norm(piece.xy_px[-1] - piece.xy_px[0]))
    third = max(len(piece) // 3, 1)
    sizes = np.median(piece.diameter_px[:third]), np.median(piece.diameter_px[-third:])
    quartiles = np.percentile(piece.diameter_px, [25, 75])
    camera_speed = np.linalg.norm(np.diff(piece.camera_px, axis=0), axis=1) / np.diff(piece.step)
    return (len(piece) >= config.min_steps and diameter >= config.min_diameter_px
            and travel >= config.min_travel_diameters * diameter
            and abs(sizes[1] - sizes[0]) <= config.max_diameter_change * diameter
            and quartiles[1] - quartiles[0] <= config.max_diameter_spread * diameter
            and float(np.median(camera_speed)) <= config.max_camera_diameters * diameter
            and flight.gravity_ratio - 2 * flight.gravity_ratio_sd > 0)
