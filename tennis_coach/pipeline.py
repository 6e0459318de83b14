"""Video -> foreground -> pose -> skeleton sequence. `extract_skeleton(path)` returns a `PoseRun`
with the raw `SkeletonSequence` (full-frame pixels), the player boxes and timings; a small player
(filmed from afar) is found by `tennis_coach.small_player`. `angles_from_skeleton` cleans a
skeleton (from video or from a keypoint file) and gives its angles."""

from __future__ import annotations

import importlib
import math
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from itertools import chain, islice
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tennis_coach import kinematics
from tennis_coach.config import build, load_toml, override
from tennis_coach.errors import InputError
from tennis_coach.foreground import ForegroundConfig, RegionGrower
from tennis_coach.pose.sequence import SkeletonSequence, load_keypoints
from tennis_coach.pose.skeleton import BLAZEPOSE_LANDMARKS
from tennis_coach.small_player import PLAYERS, run_if_small
from tennis_coach.video import iter_frames, prefetch, probe

KEYPOINT_SUFFIXES = {".json", ".csv"}
CROP_HIP_TOLERANCE = 0.25  # hips this far outside the crop (x its side): not the player's pose
PRIME_FRAMES = 15  # frames read ahead to start the background model
# Called with (frames read, total or None) as the pose model reads a clip: the web app's progress
# bars listen here (tennis_coach/web/task.py); the terminal has its tqdm bar.
FRAME_LISTENERS: list[Callable[[int, int | None], None]] = []
SEED_MIN_VISIBILITY = 0.5
ALREADY_CLEANED = "input already cleaned (its file says so): not cleaned again"
MIN_DETECTION_FRACTION = 0.5  # skeleton in fewer frames than this share: warn


@dataclass(frozen=True)
class PoseOptions:
    """Options of the video-to-angles stages (see `defaults.toml`)."""

    use_crop: bool = True
    foreground_every: int = 5  # region growing on every n-th frame; the skeleton moves the crop
    crop_margin: float = 0.3
    min_crop_px: int = 96
    max_side_px: int = 1280
    min_detection_confidence: float = 0.5
    handedness: str = "auto"
    slow_motion: float = 1.0  # the clip plays this many times slower than real time
    start_frame: int = 0
    end_frame: int | None = None
    player: str = "auto"  # near|far: follow that player on an upscaled crop (not in the cache key)
    foreground: ForegroundConfig = field(default_factory=ForegroundConfig)
    kinematics: kinematics.KinematicsConfig = field(default_factory=kinematics.KinematicsConfig)

    @classmethod
    def from_config(cls, path: Path | None = None, *, cutoff_hz: float | None = None,
                    **changes: Any) -> "PoseOptions":
        """Packaged defaults, then the TOML file at `path`, then the given non-None options.

        Values from the file are checked naming the file, options naming the option
        (`--cutoff-hz`, `--slow-motion`, `--start`, `--end`); InputError on the first problem.
        """
        config = load_toml(path)
        options = override(
            build(cls, config["pose"]), foreground=build(ForegroundConfig, config["foreground"]),
            kinematics=build(kinematics.KinematicsConfig, config["kinematics"]))
        _check_values(options, path)
        given = {k: v for k, v in changes.items() if v is not None}
        options = override(options, **given)
        if cutoff_hz is not None:
            options = replace(options, kinematics=replace(options.kinematics, cutoff_hz=cutoff_hz))
            given["cutoff_hz"] = cutoff_hz
        _check_values(options, None, given)
        return options


# Option checks: field -> (command-line option, test, what the value must be).
OPTION_CHECKS: dict[str, tuple[str, Any, str]] = {
    "cutoff_hz": ("--cutoff-hz", lambda v: math.isfinite(v) and v > 0,
                  "positive and finite (Hz)"),
    "slow_motion": ("--slow-motion", lambda v: math.isfinite(v) and v > 0,
                    "positive and finite"),
    "handedness": ("--left-handed/--right-handed", lambda v: v in ("auto", "right", "left"),
                   '"auto", "right" or "left"'),
    "start_frame": ("--start", lambda v: v >= 0, "a frame number >= 0"),
    "player": ("--player", lambda v: v in PLAYERS, '"auto", "near" or "far"'),
    "min_detection_confidence": ("", lambda v: 0 <= v <= 1, "in [0, 1]"),
    "min_confidence": ("", lambda v: 0 <= v <= 1, "in [0, 1]"),
    "crop_margin": ("", lambda v: v >= 0, ">= 0"),
    "foreground_every": ("", lambda v: v >= 1, ">= 1"),
    "min_crop_px": ("", lambda v: v > 0, "> 0"),
    "max_side_px": ("", lambda v: v >= 64, ">= 64"),
    "hampel_window": ("", lambda v: v >= 1, ">= 1"),
    "max_gap_frames": ("", lambda v: v >= 0, ">= 0"),
    "filter_order": ("", lambda v: 1 <= v <= 8, "in [1, 8]"),
}


def _check_values(options: PoseOptions, path: Path | None,
                  given: dict[str, Any] | None = None) -> None:
    """InputError naming the file (`given` None) or the option of the first bad value."""
    values = {**asdict(options.kinematics), **asdict(options)}
    for name, (option, test, must_be) in OPTION_CHECKS.items():
        if given is None and not test(values[name]):
            raise InputError(path, f"{name} must be {must_be}, got {values[name]!r}")
        if given is not None and name in given and not test(values[name]):
            raise InputError(option, f"must be {must_be}, got {values[name]!r}")
    end = options.end_frame
    if given is not None and end is not None and end <= options.start_frame:
        raise InputError("--end", f"must be after --start ({options.start_frame}), got {end}")


def check_cutoff(options: PoseOptions, fps: float, path: str | Path) -> None:
    """InputError unless the low-pass cutoff is below the Nyquist frequency of `fps`."""
    nyquist_hz = fps / 2
    if options.kinematics.cutoff_hz >= nyquist_hz:
        real = " in real time" if options.slow_motion != 1 else ""
        raise InputError(path, f"cutoff_hz {options.kinematics.cutoff_hz:g} Hz is at or above "
                               f"the Nyquist frequency {nyquist_hz:g} Hz of this clip "
                               f"({fps:g} fps{real}): give a lower --cutoff-hz or "
                               f"[kinematics] cutoff_hz")


@dataclass(frozen=True)
class PoseRun:
    """What `extract_skeleton` measured on a clip."""

    skeleton: SkeletonSequence
    boxes_px: np.ndarray  # (T, 4) player box x0, y0, x1, y1 (NaN when not found)
    used_crop: np.ndarray  # (T,) True where the pose came from the player crop
    foreground_ms: np.ndarray  # time of each region-growing call (every `foreground_every`-th frame)
    n_frames: int
    elapsed_s: float
    variable_frame_rate: bool
    player: str = ""  # the small player followed and why ("": the full-size path)

    @property
    def detection_rate(self) -> float:
        return float(self.skeleton.detected().mean()) if self.skeleton.n_frames else 0.0


class CropTracker:
    """A square crop around the player box that moves only when the player nears its edge,
    so that BlazePose's tracking between frames stays valid."""

    def __init__(self, frame_size: tuple[int, int], margin: float, min_side_px: int):
        self.frame_size = frame_size
        self.margin = margin
        self.min_side_px = min_side_px
        self.crop: tuple[int, int, int, int] | None = None

    def update(self, box: tuple[float, float, float, float] | None, resize: bool = True
               ) -> tuple[int, int, int, int] | None:
        """The crop for the player's `box`; with `resize` False (a box from the skeleton alone,
        smaller than the foreground's), a crop the box still lies in is kept whatever its size."""
        if box is None:
            self.crop = None
        elif self.crop is None or not self._still_fits(box, resize):
            self.crop = self._crop_for(box)
        return self.crop

    def _still_fits(self, box: tuple[float, float, float, float], resize: bool = True) -> bool:
        x0, y0, x1, y1 = self.crop
        side = max(x1 - x0, y1 - y0)
        inner = 0.05 * side
        inside = (box[0] >= x0 + inner or x0 == 0) and (box[1] >= y0 + inner or y0 == 0) and \
                 (box[2] <= x1 - inner or x1 == self.frame_size[0]) and \
                 (box[3] <= y1 - inner or y1 == self.frame_size[1])
        box_side = max(box[2] - box[0], box[3] - box[1])
        return inside and (box_side > 0.45 * side or not resize)

    def _crop_for(self, box: tuple[float, float, float, float]) -> tuple[int, int, int, int]:
        width, height = self.frame_size
        cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
        side = max(box[2] - box[0], box[3] - box[1]) * (1 + 2 * self.margin)
        side = min(max(side, self.min_side_px), max(width, height))
        x0 = int(np.clip(cx - side / 2, 0, max(width - side, 0)))
        y0 = int(np.clip(cy - side / 2, 0, max(height - side, 0)))
        return x0, y0, int(min(x0 + side, width)), int(min(y0 + side, height))


def new_pose_model(min_detection_confidence: float) -> Any:
    """A freshly loaded BlazePose (a context manager that closes it)."""
    from tennis_coach.pose.mediapipe_backend import BlazePose

    return BlazePose(min_detection_confidence)


# What `extract_skeleton` takes its pose model from: a callable of the detection confidence
# giving a context manager. A batch worker sets it to reuse the model it loaded once
# (`tennis_coach.evaluation.worker`).
pose_model = new_pose_model


def warm_imports(modules: tuple[str, ...] = ("scipy.signal",)) -> threading.Thread:
    """Import the modules cleaning needs (slow to import) in a background thread, while the
    pose model runs; a later import of them waits for it and finds them loaded."""
    thread = threading.Thread(target=lambda: [importlib.import_module(m) for m in modules],
                              name="tennis_coach-imports", daemon=True)
    thread.start()
    return thread


def extract_skeleton(path: str | Path, options: PoseOptions = PoseOptions(),
                     progress: bool = False) -> PoseRun:
    """Run foreground extraction and BlazePose over a clip; InputError if no person is found."""
    warm_imports()
    info = probe(path)
    check_cutoff(options, info.fps * options.slow_motion, path)
    if info.n_frames and options.start_frame >= info.n_frames:
        raise InputError(path, f"--start {options.start_frame} is past the clip's last frame "
                               f"({info.n_frames - 1})")
    frames = prefetch(iter_frames(path, options.start_frame, options.end_frame,
                                  options.max_side_px))
    first = list(islice(frames, PRIME_FRAMES))  # the reader raises if there is no frame
    # (BlazePose is created after: its graph threads log on start-up until its first frame)
    with pose_model(options.min_detection_confidence) as pose:
        total = (min(options.end_frame or info.n_frames, info.n_frames) - options.start_frame
                 if info.n_frames else None)
        bar = _progress_bar(total, progress, Path(path).name)
        scale = first[0].scale
        grower = RegionGrower(options.foreground)
        grower.prime([f.image for f in first])
        tracker = CropTracker((first[0].image.shape[1], first[0].image.shape[0]),
                              options.crop_margin, options.min_crop_px)
        landmarks, world, boxes, used_crop, fg_ms, times, indices = [], [], [], [], [], [], []
        joints = None
        started = time.perf_counter()
        for n, frame in enumerate(chain(first, frames)):
            crop = None
            if options.use_crop:
                if joints is None or n % options.foreground_every == 0:
                    t0 = time.perf_counter()
                    box = grower.process(frame.image, joints).box
                    fg_ms.append(1000 * (time.perf_counter() - t0))
                    crop = tracker.update(box)
                else:  # the last skeleton's joints move the crop (region growing costs ~1.4 ms)
                    box = joints_box(joints)
                    crop = tracker.update(box, resize=False)
                boxes.append(box if box else (np.nan,) * 4)
            whole = (0, 0, frame.image.shape[1], frame.image.shape[0])
            found = pose.process(frame.image, crop)
            if found is not None and not hips_in_crop(found.points, crop or whole):
                found = None  # a body larger than the crop, made up around part of the player
            used_crop.append(found is not None and crop is not None)
            if found is None and crop is not None:  # the whole frame (not counted as the crop's)
                found = pose.process(frame.image)
                tracker.update(None)
                if found is not None and not hips_in_crop(found.points, whole):
                    found = None
            points = found.points if found else np.full((33, 3), np.nan)
            joints = landmark_joints(points) if found else None
            landmarks.append(points)
            world.append(found.world_xyz if found and found.world_xyz is not None
                         else np.full((33, 3), np.nan))
            times.append(frame.time_s)
            indices.append(frame.index)
            bar.update(1)
            for listener in FRAME_LISTENERS:
                listener(n + 1, total)
    bar.close()
    far = run_if_small(path, options, np.array(landmarks), pose_model)  # a player filmed afar
    if far is not None:
        landmarks, world, boxes, used_crop, fg_ms, times, indices = far.lists()
    elapsed = time.perf_counter() - started
    raw = np.array(landmarks)
    raw[..., :2] /= scale  # back to original pixels
    world_xyz = np.array(world)
    skeleton, vfr = _to_sequence(raw, np.array(times), np.array(indices), info, str(path),
                                 world_xyz if np.isfinite(world_xyz).any() else None)
    if not skeleton.detected().any():
        raise InputError(path, "no person detected in any frame")
    boxes_px = (np.array(boxes, float) / scale if boxes else np.full((len(raw), 4), np.nan))
    return PoseRun(skeleton, boxes_px, np.array(used_crop), np.array(fg_ms), len(raw),
                   elapsed, vfr, far.player if far else "")


def hips_in_crop(landmarks: np.ndarray, crop: tuple[int, int, int, int],
                 tolerance: float = CROP_HIP_TOLERANCE) -> bool:
    """Whether BlazePose's hips (33 landmarks, full-frame pixels) lie in the crop it ran on,
    widened by `tolerance` x its side: on a crop showing part of the player it can return a
    whole body around that part, far larger than the crop."""
    hips = landmarks[[BLAZEPOSE_LANDMARKS.index("left_hip"),
                      BLAZEPOSE_LANDMARKS.index("right_hip")], :2].mean(axis=0)
    x0, y0, x1, y1 = crop
    pad = tolerance * max(x1 - x0, y1 - y0)
    return bool(x0 - pad <= hips[0] <= x1 + pad and y0 - pad <= hips[1] <= y1 + pad)


def joints_box(joints: dict[str, np.ndarray]) -> tuple[float, float, float, float] | None:
    """(x0, y0, x1, y1) of a frame's visible joints, or None with fewer than three."""
    if len(joints) < 3:
        return None
    xy = np.array(list(joints.values()))
    return (float(xy[:, 0].min()), float(xy[:, 1].min()), float(xy[:, 0].max()),
            float(xy[:, 1].max()))


def landmark_joints(landmarks: np.ndarray) -> dict[str, np.ndarray]:
    """Named positions of one frame's (33, 3) BlazePose landmarks that are visible enough."""
    return {name: landmarks[i, :2] for i, name in enumerate(BLAZEPOSE_LANDMARKS)
            if landmarks[i, 2] > SEED_MIN_VISIBILITY}


def _progress_bar(total: int | None, enabled: bool, name: str):
    from tqdm import tqdm

    # disable=None: a bar on a terminal, none in logs or CI
    return tqdm(total=total, disable=None if enabled else True, unit="frame", desc=name,
                leave=False)


def _to_sequence(raw: np.ndarray, times_s: np.ndarray, indices: np.ndarray, info: Any,
                 source: str, world_xyz: np.ndarray | None = None
                 ) -> tuple[SkeletonSequence, bool]:
    """Canonical sequence of the decoded frames (with the 3D world landmarks when given); a
    variable-frame-rate clip keeps its container times (`SkeletonSequence.timestamps_s`) and
    the median frame spacing as its fps."""
    conf = np.nan_to_num(raw[..., 2], nan=0.0)
    seq = SkeletonSequence.from_joint_arrays(raw[..., :2], conf, BLAZEPOSE_LANDMARKS, info.fps,
                                             image_size=(info.width, info.height),
                                             frame_index=indices, source=source,
                                             world_xyz=world_xyz)
    timed = seq.replace(timestamps_s=times_s) if len(times_s) > 2 and (
        np.diff(times_s) > 0).all() else seq
    if not timed.variable_rate:
        return seq, False
    return timed.replace(fps=1.0 / float(np.median(np.diff(times_s)))), True


@dataclass(frozen=True)
class PoseResult:
    """Cleaned skeleton and angles of one clip, with the hitting side."""

    raw: SkeletonSequence
    cleaned: SkeletonSequence
    angles: pd.DataFrame
    velocities: pd.DataFrame
    handedness: str
    report: kinematics.CleaningReport


def load_skeleton(path: str | Path, options: PoseOptions = PoseOptions(),
                  progress: bool = False) -> tuple[SkeletonSequence, PoseRun | None]:
    """A skeleton from a keypoint file, or extracted from a video, at real-time fps.

    With `options.slow_motion` = k, the clip's frame rate is multiplied by k, so time, the
    low-pass cutoff and velocities refer to the real motion.
    """
    path = Path(path)
    if path.suffix.lower() in KEYPOINT_SUFFIXES:
        seq = frame_range(load_keypoints(path), options.start_frame, options.end_frame, path)
        check_cutoff(options, seq.fps * options.slow_motion, path)
        if not seq.detected().any():
            raise InputError(path, "no frame with a skeleton in the keypoint file")
        run = None
    else:
        run = extract_skeleton(path, options, progress)
        seq = run.skeleton
    if not seq.torso_length() > 0:
        raise InputError(path, "the skeleton has no size (neck and pelvis at the same point)")
    return at_real_time(seq, options.slow_motion), run


def at_real_time(sequence: SkeletonSequence, slow_motion: float) -> SkeletonSequence:
    """A clip that plays `slow_motion` times slower than real time, on real time: its frame
    rate multiplied and its frame times (a variable-frame-rate clip's) divided by the factor."""
    times = None if sequence.timestamps_s is None else sequence.timestamps_s / slow_motion
    return sequence.replace(fps=sequence.fps * slow_motion, timestamps_s=times)


def frame_range(seq: SkeletonSequence, start_frame: int, end_frame: int | None,
                path: str | Path) -> SkeletonSequence:
    """The frames numbered [start_frame, end_frame) of a keypoint file; InputError if none."""
    keep = (seq.frame_index >= start_frame) & (
        seq.frame_index < (end_frame if end_frame is not None else np.inf))
    if not seq.n_frames:
        raise InputError(path, "the keypoint file has no frame")
    if not keep.any():
        raise InputError(path, f"no frame numbered in [{start_frame}, {end_frame or 'end'}) "
                               f"(the file has frames {seq.frame_index[0]}-"
                               f"{seq.frame_index[-1]})")
    first, last = np.flatnonzero(keep)[[0, -1]]
    return seq.slice_frames(int(first), int(last) + 1)


def angles_from_skeleton(raw: SkeletonSequence, options: PoseOptions = PoseOptions()) -> PoseResult:
    """Clean a raw skeleton (not again if it records that it is cleaned), find the hitting
    side, compute angles and angular velocities."""
    if raw.cleaned:
        cleaned, report = raw, kinematics.CleaningReport(filtered=True)
    else:
        cleaned, report = kinematics.clean(raw, options.kinematics)
        cleaned = cleaned.replace(cleaned=True)
    handedness = (kinematics.detect_handedness(cleaned) if options.handedness == "auto"
                  else options.handedness)
    angles = kinematics.joint_angles(cleaned)
    return PoseResult(raw, cleaned, angles, kinematics.angular_velocities(angles),
                      handedness, report)


def detection_warning(n_detected: int, n_frames: int,
                      min_fraction: float = MIN_DETECTION_FRACTION) -> str | None:
    """The warning for a clip whose skeleton was found in under `min_fraction` of its frames."""
    if n_frames and n_detected < min_fraction * n_frames:
        return (f"skeleton found in {n_detected} of {n_frames} frames: "
                "player too small or out of view")
    return None


def short_clip_warning(n_frames: int) -> str | None:
    """The warning for a clip too short for velocities and curves over time (one frame)."""
    if n_frames >= kinematics.MIN_GRADIENT_FRAMES:
        return None
    return (f"{n_frames} frame: too short for angular velocities and the angle plot (at least "
            f"{kinematics.MIN_GRADIENT_FRAMES} frames): keypoints and angles only")
