"""Video -> foreground -> pose -> skeleton sequence. `extract_skeleton(path)` returns a `PoseRun`
with the raw `SkeletonSequence` (full-frame pixels), the player boxes and timings; a small player
(filmed from afar) is found by `tennis_coach.small_player`. `angles_from_skeleton` cleans a
skeleton (from video or from a keypoint file) and gives its angles."""

from __future__ import annotations

import importlib
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from itertools import chain, islice
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tennis_coach import kinematics
from tennis_coach.errors import InputError
from tennis_coach.foreground import RegionGrower
from tennis_coach.pose.chunked import effective_workers, run_chunks
from tennis_coach.pose.chunks import Chunk, ChunkCache, RawPose, plan_chunks
from tennis_coach.pose.file_values import check_file
from tennis_coach.pose.sequence import SkeletonSequence, load_keypoints
from tennis_coach.pose.skeleton import BLAZEPOSE_LANDMARKS
from tennis_coach.pose_options import PoseOptions, check_cutoff
from tennis_coach.small_player import run_if_small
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
    """Run foreground extraction and BlazePose over a clip; InputError if no person is found.

    A clip longer than a chunk (`options.chunks`) runs in chunks on worker processes
    (`tennis_coach.pose.chunked`); a shorter one in this process, as one run."""
    info = probe(path)
    check_cutoff(options, info.fps * options.slow_motion, path)
    if info.n_frames and options.start_frame >= info.n_frames:
        raise InputError(path, f"--start {options.start_frame} is past the clip's last frame "
                               f"({info.n_frames - 1})")
    chunks, workers = chunk_plan(info, options)
    if len(chunks) > 1:  # before any thread starts: the workers are forked
        raw = run_chunks(path, info, options, chunks, workers, read_raw_pose, progress,
                         FRAME_LISTENERS)
        return pose_run(raw, info, path)
    warm_imports()
    return pose_run(read_raw_pose(path, info, options, progress), info, path)


def chunk_plan(info: Any, options: PoseOptions) -> tuple[list[Chunk], int]:
    """The chunks of the frames `options` selects (one for a short clip, none for a clip whose
    length the header does not give), and the worker processes to run them on."""
    workers = effective_workers(options.chunks.workers)
    if not info.n_frames:
        return [], workers
    end = min(options.end_frame or info.n_frames, info.n_frames)
    return plan_chunks(options.start_frame, end, options.chunks,
                       to_end=end == info.n_frames), workers


def release_chunks(path: str | Path, options: PoseOptions) -> None:
    """Remove a long clip's finished chunks from the cache once the command that needed them
    is complete (unless `chunks.keep_cache`)."""
    if options.chunks.keep_cache or Path(path).suffix.lower() in KEYPOINT_SUFFIXES:
        return
    if len(chunk_plan(probe(path), options)[0]) > 1:
        ChunkCache(options.chunks.cache_root(), path, options).remove()


def read_raw_pose(path: str | Path, info: Any, options: PoseOptions, progress: bool = False,
                  listeners: list[Callable[[int, int | None], None]] | None = None) -> RawPose:
    """Foreground and BlazePose over frames [start_frame, end_frame) of a clip, with a fresh
    pose model (`pose_model`); `listeners` (default `FRAME_LISTENERS`) hear each frame read."""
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
            for listener in FRAME_LISTENERS if listeners is None else listeners:
                listener(n + 1, total)
    bar.close()
    far = run_if_small(path, options, np.array(landmarks), pose_model)  # a player filmed afar
    if far is not None:
        landmarks, world, boxes, used_crop, fg_ms, times, indices = far.lists()
    elapsed = time.perf_counter() - started
    raw = np.array(landmarks)
    raw[..., :2] /= scale  # back to original pixels
    boxes_px = (np.array(boxes, float) / scale if boxes else np.full((len(raw), 4), np.nan))
    return RawPose(raw, np.array(world), np.array(times), np.array(indices), boxes_px,
                   np.array(used_crop), np.array(fg_ms), elapsed, far.player if far else "")


def pose_run(raw: RawPose, info: Any, path: str | Path) -> PoseRun:
    """The `PoseRun` of a clip's raw pose; InputError if no person is found in any frame."""
    world_xyz = raw.world_xyz
    skeleton, vfr = _to_sequence(raw.landmarks, raw.times_s, raw.frame_index, info, str(path),
                                 world_xyz if np.isfinite(world_xyz).any() else None)
    if not skeleton.detected().any():
        raise InputError(path, "no person detected in any frame")
    return PoseRun(skeleton, raw.boxes_px, raw.used_crop, raw.foreground_ms,
                   len(raw.landmarks), raw.elapsed_s, vfr, raw.player)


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


def check_clip(path: str | Path) -> None:
    """InputError for a clip that is missing, a folder or not a video, before any work (a
    keypoint file's content is checked when it is read)."""
    if Path(path).suffix.lower() in KEYPOINT_SUFFIXES:
        check_file(Path(path))
    else:
        probe(path)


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
