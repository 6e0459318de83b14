"""The pose of a player filmed from afar: BlazePose on an upscaled crop that follows the person
who plays, with the screen-recording frames dropped.

`pipeline.extract_skeleton` runs this when the player is small (the skeleton it found is under
`SMALL_BODY_PX` tall, or found in under half of the frames), or when `PoseOptions.player` asks
for the near or the far player. Three reads of the clip: the overlay scan
(`tennis_coach.overlays`) with the frames sampled for the background, the moving blobs and the
player's track (`tennis_coach.pose.player_search`), then the pose on the upscaled crop. Frames
dropped by the scan get no skeleton (gaps); the pose never falls back to the whole frame, where
the largest person in view (a line judge) would be found instead of the player.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tennis_coach.errors import warn
from tennis_coach.overlays import OverlayScan, OverlayScanner
from tennis_coach.pose.player_search import (PlayerTrack, SearchConfig, UpscaledCrop, blobs_of,
                                             follow_player, moving_mask, to_lab)
from tennis_coach.pose.skeleton import BLAZEPOSE_LANDMARKS
from tennis_coach.video import Frame, iter_frames, probe

SMALL_BODY_PX = 130  # a skeleton shorter than this (median, processed pixels): a small player
MIN_DETECTED_SHARE = 0.5  # a skeleton in fewer frames than this share: look for a small player
HIP_REACH = 0.6  # hips farther than this (x the player's height) from their box: someone else
HEIGHT_FRAMES = 15  # the player's height: the median of the last skeletons' heights
RESIZE_SHARE = 0.25  # the crop is made anew when the player's height changed by this share
PLAYERS = ("auto", "near", "far")
_HIPS = [BLAZEPOSE_LANDMARKS.index("left_hip"), BLAZEPOSE_LANDMARKS.index("right_hip")]


@dataclass(frozen=True)
class SmallPlayerRun:
    """Per frame (processed pixels): landmarks (T, 33, 3), world landmarks, the player's box,
    whether a skeleton came from the crop; the overlay scan and the track followed."""

    landmarks: np.ndarray
    world_xyz: np.ndarray
    boxes_px: np.ndarray
    used_crop: np.ndarray
    times_s: np.ndarray
    indices: np.ndarray
    scan: OverlayScan
    track: PlayerTrack
    search_ms: np.ndarray  # time of the two search reads, per frame
    upscale: float  # the crop's upscaling factor

    @property
    def detected(self) -> np.ndarray:
        return np.isfinite(self.landmarks[..., 0]).any(axis=1)

    def lists(self) -> tuple[list, ...]:
        """landmarks, world landmarks, boxes, used crop, search ms, times, frame numbers: as
        `pipeline.extract_skeleton` collects them."""
        return tuple(list(a) for a in (self.landmarks, self.world_xyz, self.boxes_px,
                                       self.used_crop, self.search_ms, self.times_s, self.indices))

    @property
    def player(self) -> str:
        """Which person was followed, and why."""
        return self.track.reason


def run_if_small(path: str | Path, options: Any, landmarks: np.ndarray,
                 pose_model: Callable[[float], Any]) -> SmallPlayerRun | None:
    """The small player's run when `options.player` (a `PoseOptions`) asks for it, or when it is
    "auto" and the `landmarks` (T, 33, 3) the full-size path found `looks_small`; None when not
    wanted, or "auto" found no skeleton on the player (the full-size result stands)."""
    if options.player == "auto" and not (options.use_crop and looks_small(landmarks)):
        return None
    side = "near" if options.player == "auto" else options.player
    run = extract(path, side, options.start_frame, options.end_frame, options.max_side_px,
                  lambda: pose_model(options.min_detection_confidence))
    if not run.detected.any() and options.player == "auto":
        return None
    if run.scan.warning():
        warn(path, run.scan.warning())
    warn(path, f"small player: pose on a crop upscaled {run.upscale:.1f} x, following "
               f"{run.player}")
    return run


def looks_small(landmarks_px: np.ndarray, min_visibility: float = 0.5) -> bool:
    """Whether a (T, 33, 3) skeleton is rare (under `MIN_DETECTED_SHARE` of the frames) or
    shorter than `SMALL_BODY_PX` (median over the frames, visible landmarks)."""
    visible = landmarks_px[..., 2] > min_visibility
    found = visible.sum(axis=1) >= 3
    if found.mean() < MIN_DETECTED_SHARE if len(found) else True:
        return True
    ys = np.where(visible, landmarks_px[..., 1], np.nan)[found]
    return float(np.median(np.nanmax(ys, axis=1) - np.nanmin(ys, axis=1))) < SMALL_BODY_PX


def extract(path: str | Path, side: str, start_frame: int, end_frame: int | None,
            max_side_px: int, pose_model: Callable[[], Any],
            config: SearchConfig = SearchConfig()) -> SmallPlayerRun:
    """The `side` ("near" or "far") player's skeleton in frames [start_frame, end_frame) of the
    clip, with the BlazePose that `pose_model()` opens (a context manager)."""
    def frames() -> Iterator[Frame]:
        return iter_frames(path, start_frame, end_frame, max_side_px)

    started = time.perf_counter()
    scan, track, _ = search(path, side, start_frame, end_frame, max_side_px, config)
    n_frames = len(scan.dropped)
    search_ms = np.full(n_frames, 1000 * (time.perf_counter() - started) / max(n_frames, 1))
    with pose_model() as pose:
        return _pose_on_track(frames, pose, track, scan, search_ms, config)


def search(path: str | Path, side: str, start_frame: int, end_frame: int | None,
           max_side_px: int, config: SearchConfig = SearchConfig()
           ) -> tuple[OverlayScan, PlayerTrack, float]:
    """The overlay scan, the `side` player's track (processed pixels) and the processing scale
    (processed pixels per original pixel) of frames [start_frame, end_frame) of the clip."""
    def frames() -> Iterator[Frame]:
        return iter_frames(path, start_frame, end_frame, max_side_px)

    info = probe(path)
    scan, background = _scan(frames, info.n_frames, config)
    blobs, heat, scale = _blobs(frames, background, scan.dropped, config)
    return (scan, follow_player(blobs, heat, ~scan.dropped, side, scale, config),
            min(1.0, max_side_px / max(info.width, info.height)))


def _scan(frames: Callable[[], Iterator[Frame]], n_frames_hint: int, config: SearchConfig
          ) -> tuple[OverlayScan, np.ndarray]:
    """First read: the overlay scan and the median background of frames not dropped."""
    scanner = OverlayScanner()
    every = max(1, n_frames_hint // (2 * config.background_frames))
    samples: list[tuple[int, np.ndarray]] = []
    for n, frame in enumerate(frames()):
        scanner.add(frame.image, frame.time_s)
        if n % every == 0:
            samples.append((n, to_lab(frame.image, config.work_width_px)))
    scan = scanner.result()
    kept = [lab for n, lab in samples if not scan.dropped[n]] or [lab for _, lab in samples]
    step = max(1, len(kept) // config.background_frames)
    return scan, np.median(np.stack(kept[::step]), axis=0)


def _blobs(frames: Callable[[], Iterator[Frame]], background: np.ndarray, dropped: np.ndarray,
           config: SearchConfig) -> tuple[list[np.ndarray], np.ndarray, float]:
    """Second read: each frame's moving blobs, their heat over the clip, frame px per work px."""
    blobs, heat, scale = [], np.zeros(background.shape[:2], np.float32), 1.0
    for n, frame in enumerate(frames()):
        mask = moving_mask(frame.image, background, config)
        scale = frame.image.shape[1] / mask.shape[1]
        blobs.append(blobs_of(mask, config.min_blob_px))
        if not dropped[n] and len(blobs[-1]):
            heat += mask
    return blobs, heat, scale


def _pose_on_track(frames: Callable[[], Iterator[Frame]], pose: Any, track: PlayerTrack,
                   scan: OverlayScan, search_ms: np.ndarray, config: SearchConfig
                   ) -> SmallPlayerRun:
    """Third read: BlazePose on the upscaled crop around the player, frame by frame."""
    landmarks, world, boxes, used, times, indices = [], [], [], [], [], []
    follower = _Follower(track, config)
    for n, frame in enumerate(frames()):
        points, world_xyz, box = np.full((33, 3), np.nan), np.full((33, 3), np.nan), None
        if not scan.dropped[n] and np.isfinite(track.boxes_px[n]).all():
            box, crop = follower.crop_for(n, frame.image.shape)
            found = pose.process(crop.image(frame.image))
            if found is not None and follower.accept(crop.to_frame(found.points), box):
                points = crop.to_frame(found.points)
                world_xyz = found.world_xyz if found.world_xyz is not None else world_xyz
        follower.saw(points)
        landmarks.append(points)
        world.append(world_xyz)
        boxes.append(box or (np.nan,) * 4)
        used.append(bool(np.isfinite(points[:, 0]).any()))
        times.append(frame.time_s)
        indices.append(frame.index)
    return SmallPlayerRun(np.array(landmarks), np.array(world), np.array(boxes, float),
                          np.array(used), np.array(times), np.array(indices), scan, track,
                          search_ms, follower.crop.upscale if follower.crop else 1.0)


class _Follower:
    """Where the crop goes: around the last skeleton while it stays with the moving person
    the track follows, else around the track's box; its size from the skeleton's height once
    there is one (the moving blob can be only the part of the player that moved)."""

    def __init__(self, track: PlayerTrack, config: SearchConfig):
        self.track, self.config = track, config
        self.height_px = max(track.height_px, config.min_player_px)
        self.heights: list[float] = []
        self.skeleton_box: tuple[float, float, float, float] | None = None
        self.crop: UpscaledCrop | None = None

    def crop_for(self, n: int, shape: tuple[int, ...]
                 ) -> tuple[tuple[float, float, float, float], UpscaledCrop]:
        """The player's box in frame `n` and the crop around it."""
        box = tuple(self.track.boxes_px[n])
        if self.skeleton_box is not None and not (
                self.track.seen[n] and not _near(self.skeleton_box, box, self.height_px)):
            box = self.skeleton_box
        if self.crop is None or abs(self.crop.height_px / self.height_px - 1) > RESIZE_SHARE:
            self.crop = UpscaledCrop((shape[1], shape[0]), self.height_px, self.config)
        self.crop.update(box)
        return box, self.crop

    def accept(self, points: np.ndarray, box: tuple[float, ...]) -> bool:
        """Whether the hips of the landmarks (frame pixels) lie near the player's box."""
        hips = points[_HIPS, :2].mean(axis=0)
        pad = HIP_REACH * self.height_px
        return bool(box[0] - pad <= hips[0] <= box[2] + pad and
                    box[1] - pad <= hips[1] <= box[3] + pad)

    def saw(self, points: np.ndarray) -> None:
        """Remember the frame's skeleton (NaN: none) and the player's height it gives."""
        self.skeleton_box = _skeleton_box(points)
        if self.skeleton_box is not None:
            self.heights = self.heights[-(HEIGHT_FRAMES - 1):] + [
                self.skeleton_box[3] - self.skeleton_box[1]]
            self.height_px = max(float(np.median(self.heights)), self.config.min_player_px)


def _near(a: tuple[float, ...], b: tuple[float, ...], height_px: float) -> bool:
    """Whether the centres of boxes a and b are within `height_px` of each other."""
    return bool(np.hypot((a[0] + a[2] - b[0] - b[2]) / 2, (a[1] + a[3] - b[1] - b[3]) / 2)
                <= height_px)


def _skeleton_box(points: np.ndarray, min_visibility: float = 0.5
                  ) -> tuple[float, float, float, float] | None:
    """The box of the visible landmarks, or None with fewer than three."""
    visible = points[points[:, 2] > min_visibility]
    if len(visible) < 3:
        return None
    return (float(visible[:, 0].min()), float(visible[:, 1].min()),
            float(visible[:, 0].max()), float(visible[:, 1].max()))
