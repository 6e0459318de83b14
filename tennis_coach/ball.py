"""Ball stage: find the tennis ball in a clip's frames and follow it from frame to frame.

A ball candidate is a small blob of optic-yellow colour (HSV) that moved against both the
previous and the next frame, on the screen (an overlay stays put) and in the scene once the
camera's own motion is taken out (the median optical flow of each frame's corners, so a panning
camera does not make the background move). In a frame that repeats its neighbour (some
slow-motion clips are padded with copies) the ball has not moved, so it is not found there and
its track has a gap. Candidates are linked into tracks by nearest neighbour to a
constant-velocity prediction, across gaps of a few frames. Positions are in the first frame's
camera coordinates (`xy_px`), and in the frame's own pixels (`image_xy_px`) to compare with the
skeleton. The blob's diameter is taken across its motion (4 standard deviations along its short
axis), so motion blur does not inflate it: it gives the scale in pixels per metre at the ball's
own depth (a tennis ball is 6.7 cm across).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from tennis_coach.video import DEFAULT_MAX_SIDE_PX, Frame, iter_frames, probe

BALL_DIAMETER_M = 0.067
SAMPLE_WINDOWS = 4  # a long clip's ball is looked for in this many windows (`sample_frames`)
# frames of a long clip read for the slow-motion factor (in `SAMPLE_WINDOWS` windows of 450)
LONG_CLIP_SAMPLE_FRAMES = 1800


@dataclass(frozen=True)
class BallConfig:
    """Colour, motion and size limits of a ball candidate, and how tracks are linked."""

    hue_range: tuple[int, int] = (22, 45)  # OpenCV hue (0-180): optic yellow
    min_saturation: int = 70
    min_value: int = 110
    min_motion: float = 12.0  # grey levels the blob differs from the neighbouring frames by
    area_px: tuple[int, int] = (3, 400)
    max_gap_frames: int = 6  # frames a track may miss the ball for
    gate_diameters: float = 1.5  # search radius around the prediction, in ball diameters
    analysis_px: int = 320  # longest side of the downscaled frames used for camera motion


@dataclass(frozen=True)
class BallTrack:
    """One ball followed over frames; arrays have one row per detection."""

    frame_index: np.ndarray  # (n,) the clip's frame numbers
    step: np.ndarray  # (n,) frames since the first one read (the track's time axis)
    xy_px: np.ndarray  # (n, 2) in the first frame's camera coordinates
    image_xy_px: np.ndarray  # (n, 2) in the frame's own pixels
    diameter_px: np.ndarray  # (n,)
    camera_px: np.ndarray  # (n, 2) how far the picture had moved since the first frame

    def __len__(self) -> int:
        return len(self.step)

    def subset(self, keep: np.ndarray | slice) -> BallTrack:
        return BallTrack(self.frame_index[keep], self.step[keep], self.xy_px[keep],
                         self.image_xy_px[keep], self.diameter_px[keep], self.camera_px[keep])


@dataclass(frozen=True)
class BallDetections:
    """Ball tracks of a clip, with its frame rate (the tracks' time axis)."""

    tracks: list[BallTrack]
    n_frames: int
    fps: float


@dataclass
class _Frame:
    """A decoded frame as the candidate search reads it."""

    index: int
    step: int
    gray: np.ndarray
    hsv: np.ndarray
    offset_px: np.ndarray  # camera offset against the first frame, in this frame's pixels


@dataclass(frozen=True)
class _Place:
    """Where a frame's candidates were found: what linking needs of the frame, without its
    pictures (a long clip's frames are not kept)."""

    index: int
    step: int
    offset_px: np.ndarray


def find_balls(frames: Iterable[Frame], fps: float, config: BallConfig = BallConfig()
               ) -> BallDetections:
    """Ball tracks of a clip's frames (any length; three frames held at a time)."""
    window: list[_Frame] = []
    candidates: list[tuple[_Place, list[tuple[float, float, float]]]] = []
    previous_small, offset, scale, original_scale = None, np.zeros(2), 1.0, 1.0
    for step, frame in enumerate(frames):
        if previous_small is None:
            scale = config.analysis_px / max(frame.image.shape[:2])
        small = _small_gray(frame.image, scale)
        if previous_small is not None:
            offset = offset + _shift_px(previous_small, small) / scale
        previous_small = small
        window = (window + [_Frame(
            frame.index, step, cv2.cvtColor(frame.image, cv2.COLOR_BGR2GRAY).astype(np.int16),
            cv2.cvtColor(frame.image, cv2.COLOR_BGR2HSV), offset)])[-3:]
        if len(window) == 3:
            middle = window[1]
            candidates.append((_Place(middle.index, middle.step, middle.offset_px),
                               _candidates(*window, config)))
        original_scale = frame.scale
    tracks = [_as_track(t, original_scale) for t in _link(candidates, config)]
    return BallDetections(tracks, window[-1].step + 1 if window else 0, fps)


def find_balls_in_clip(path: str | Path, start_frame: int = 0, end_frame: int | None = None,
                      max_side_px: int = DEFAULT_MAX_SIDE_PX, config: BallConfig = BallConfig(),
                      sample_frames: int | None = LONG_CLIP_SAMPLE_FRAMES) -> BallDetections:
    """Ball tracks of a video's frames [start_frame, end_frame), read as the pose reads them.

    A range longer than `sample_frames` is read in `SAMPLE_WINDOWS` windows spread evenly over
    it, `sample_frames` frames in all (None: every frame): the slow-motion factor needs a few
    ball flights, not every frame of an hour's lesson."""
    info = probe(path)
    end = min(end_frame or info.n_frames, info.n_frames)
    if sample_frames is None or not info.n_frames or end - start_frame <= sample_frames:
        return find_balls(iter_frames(path, start_frame, end_frame, max_side_px), info.fps, config)
    parts = [find_balls(iter_frames(path, a, b, max_side_px), info.fps, config)
             for a, b in sample_windows(start_frame, end, sample_frames)]
    return BallDetections([track for part in parts for track in part.tracks],
                          sum(part.n_frames for part in parts), info.fps)


def sample_windows(start: int, end: int, sample_frames: int) -> list[tuple[int, int]]:
    """`SAMPLE_WINDOWS` frame ranges of `sample_frames` frames in all, centred in equal parts
    of [start, end)."""
    size = sample_frames // SAMPLE_WINDOWS
    part = (end - start) / SAMPLE_WINDOWS
    firsts = [start + round((k + 0.5) * part - size / 2) for k in range(SAMPLE_WINDOWS)]
    return [(first, first + size) for first in firsts]


def _small_gray(image: np.ndarray, scale: float) -> np.ndarray:
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    return cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)


def _shift_px(before: np.ndarray, after: np.ndarray, min_points: int = 12) -> np.ndarray:
    """How far the picture moved from `before` to `after` (x, y): the median optical flow of
    its corners, so one moving object (the ball) does not move it; zero when the picture has
    too few corners to follow."""
    corners = cv2.goodFeaturesToTrack(before, maxCorners=200, qualityLevel=0.01, minDistance=8)
    if corners is None or len(corners) < min_points:
        return np.zeros(2)
    moved, found, _ = cv2.calcOpticalFlowPyrLK(before, after, corners, None)
    found = found.ravel() == 1
    if found.sum() < min_points:
        return np.zeros(2)
    return np.median((moved - corners)[found].reshape(-1, 2), axis=0)


def _candidates(previous: _Frame, current: _Frame, following: _Frame,
                config: BallConfig) -> list[tuple[float, float, float]]:
    """(x, y, diameter) in the current frame's pixels, of the ball-coloured moving blobs."""
    low = (config.hue_range[0], config.min_saturation, config.min_value)
    mask = cv2.inRange(current.hsv, low, (config.hue_range[1], 255, 255))
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask)
    height, width = mask.shape
    found = []
    for k in range(1, count):
        x0, y0, w, h, area = stats[k]
        if not config.area_px[0] <= area <= config.area_px[1]:
            continue
        ys, xs = np.nonzero(labels[y0:y0 + h, x0:x0 + w] == k)
        ys, xs = ys + y0, xs + x0
        # moved in the scene and on the screen (an overlay, a logo, stays put on the screen)
        if not all(_moved(current, other, xs, ys, width, height, config.min_motion, follow)
                   for other in (previous, following) for follow in (True, False)):
            continue
        found.append((float(xs.mean()), float(ys.mean()), _diameter_px(xs, ys)))
    return found


def _moved(current: _Frame, other: _Frame, xs: np.ndarray, ys: np.ndarray,
           width: int, height: int, min_motion: float, follow_camera: bool) -> bool:
    """Whether the blob's pixels differ from the same scene points in `other` (or the same
    screen points, without `follow_camera`)."""
    shift = other.offset_px - current.offset_px if follow_camera else np.zeros(2)
    dx, dy = np.round(shift).astype(int)
    other_x, other_y = np.clip(xs + dx, 0, width - 1), np.clip(ys + dy, 0, height - 1)
    change = np.abs(current.gray[ys, xs] - other.gray[other_y, other_x]).mean()
    return bool(change > min_motion)


def _diameter_px(xs: np.ndarray, ys: np.ndarray) -> float:
    """Width of a blob along its shortest axis, across the motion blur (a disc's diameter is 4
    standard deviations)."""
    if len(xs) < 3:
        return 1.0
    smallest = np.linalg.eigvalsh(np.cov(np.vstack([xs, ys])))[0]
    return 4.0 * float(np.sqrt(max(smallest, 1 / 16)))


def _link(candidates: list[tuple[_Place, list[tuple[float, float, float]]]],
          config: BallConfig) -> list[list[tuple[float, ...]]]:
    """Tracks by nearest neighbour to each track's constant-velocity prediction; a point is
    (frame number, step, scene x, y, image x, y, diameter, camera offset x, y)."""
    live: list[list[tuple[float, ...]]] = []
    done: list[list[tuple[float, ...]]] = []
    for frame, found in candidates:
        points = [(frame.index, frame.step, x - frame.offset_px[0], y - frame.offset_px[1],
                   x, y, d, *frame.offset_px) for x, y, d in found]
        taken: set[int] = set()
        for track in sorted(live, key=len, reverse=True):
            best = _nearest(track, points, taken, frame.step, config.gate_diameters)
            if best is not None:
                taken.add(best)
                track.append(points[best])
        live += [[p] for k, p in enumerate(points) if k not in taken]
        done += [t for t in live if frame.step - t[-1][1] > config.max_gap_frames]
        live = [t for t in live if frame.step - t[-1][1] <= config.max_gap_frames]
    return [t for t in done + live if len(t) > 1]


def _nearest(track: list[tuple[float, ...]], points: list[tuple[float, ...]], taken: set[int],
             step: int, gate_diameters: float) -> int | None:
    """The point nearest to the track's prediction at `step`, if inside the gate."""
    _, last_step, x, y, _, _, diameter, *_ = track[-1]
    velocity = np.zeros(2)
    if len(track) > 1:
        _, before_step, bx, by, *_ = track[-2]
        velocity = np.array([x - bx, y - by]) / (last_step - before_step)
    dt = step - last_step
    predicted = np.array([x, y]) + velocity * dt
    # a new track does not know its velocity yet: a wider gate
    gate = max(4.0, gate_diameters * diameter) * np.sqrt(dt) * (1 if len(track) > 1 else 10)
    best, best_distance = None, gate
    for k, point in enumerate(points):
        distance = float(np.hypot(point[2] - predicted[0], point[3] - predicted[1]))
        if k not in taken and distance < best_distance and 0.4 < point[6] / diameter < 2.5:
            best, best_distance = k, distance
    return best


def _as_track(points: list[tuple[float, ...]], scale: float) -> BallTrack:
    """A linked track, its positions back in the clip's original pixels."""
    rows = np.array(points, float)
    return BallTrack(rows[:, 0].astype(int), rows[:, 1].astype(int), rows[:, 2:4] / scale,
                     rows[:, 4:6] / scale, rows[:, 6] / scale, rows[:, 7:9] / scale)
