"""Video -> foreground -> pose -> skeleton sequence, and the `pose` and `demo` commands.

`extract_skeleton(path)` is the Python entry point: it returns a `PoseRun` with the raw
`SkeletonSequence` (full-frame pixels), the player boxes and timings. `pose_outputs` turns a
skeleton (from video or from a keypoint file) into cleaned keypoints, angles and files.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from itertools import chain, islice
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tennis_coach import kinematics
from tennis_coach.config import build, load_toml, override
from tennis_coach.errors import InputError
from tennis_coach.foreground import ForegroundConfig, RegionGrower
from tennis_coach.files import write_atomic
from tennis_coach.pose.sequence import SkeletonSequence, load_keypoints
from tennis_coach.pose.skeleton import BLAZEPOSE_LANDMARKS
from tennis_coach.video import iter_frames, prefetch, probe

KEYPOINT_SUFFIXES = {".json", ".csv"}
PRIME_FRAMES = 15  # frames read ahead to start the background model
SEED_MIN_VISIBILITY = 0.5
VFR_TOLERANCE = 0.1  # frame spacing varying more than this (relative) = variable frame rate


@dataclass(frozen=True)
class PoseOptions:
    """Options of the video-to-angles stages (see `defaults.toml`)."""

    use_crop: bool = True
    crop_margin: float = 0.3
    min_crop_px: int = 96
    max_side_px: int = 1280
    min_detection_confidence: float = 0.5
    handedness: str = "auto"
    slow_motion: float = 1.0  # the clip plays this many times slower than real time
    start_frame: int = 0
    end_frame: int | None = None
    foreground: ForegroundConfig = field(default_factory=ForegroundConfig)
    kinematics: kinematics.KinematicsConfig = field(default_factory=kinematics.KinematicsConfig)

    @classmethod
    def from_config(cls, path: Path | None = None, *, cutoff_hz: float | None = None,
                    **changes: Any) -> "PoseOptions":
        """Packaged defaults, then the TOML file at `path`, then the given non-None options."""
        config = load_toml(path)
        base = build(cls, config["pose"], path)
        options = override(
            base, foreground=build(ForegroundConfig, config["foreground"], path),
            kinematics=override(build(kinematics.KinematicsConfig, config["kinematics"], path),
                                cutoff_hz=cutoff_hz))
        options = override(options, **changes)
        if options.handedness not in ("auto", "right", "left"):
            raise InputError(path, f"handedness must be auto, right or left, got "
                                   f"{options.handedness!r}")
        if not options.slow_motion > 0:
            raise InputError(path, f"slow_motion must be positive, got {options.slow_motion}")
        return options


@dataclass(frozen=True)
class PoseRun:
    """What `extract_skeleton` measured on a clip."""

    skeleton: SkeletonSequence
    boxes_px: np.ndarray  # (T, 4) player box x0, y0, x1, y1 (NaN when not found)
    used_crop: np.ndarray  # (T,) True where the pose came from the player crop
    foreground_ms: np.ndarray  # (T,) region-growing time per frame
    n_frames: int
    elapsed_s: float
    variable_frame_rate: bool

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

    def update(self, box: tuple[float, float, float, float] | None) -> tuple[int, int, int, int] | None:
        if box is None:
            self.crop = None
        elif self.crop is None or not self._still_fits(box):
            self.crop = self._crop_for(box)
        return self.crop

    def _still_fits(self, box: tuple[float, float, float, float]) -> bool:
        x0, y0, x1, y1 = self.crop
        side = max(x1 - x0, y1 - y0)
        inner = 0.05 * side
        inside = (box[0] >= x0 + inner or x0 == 0) and (box[1] >= y0 + inner or y0 == 0) and \
                 (box[2] <= x1 - inner or x1 == self.frame_size[0]) and \
                 (box[3] <= y1 - inner or y1 == self.frame_size[1])
        box_side = max(box[2] - box[0], box[3] - box[1])
        return inside and box_side > 0.45 * side

    def _crop_for(self, box: tuple[float, float, float, float]) -> tuple[int, int, int, int]:
        width, height = self.frame_size
        cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
        side = max(box[2] - box[0], box[3] - box[1]) * (1 + 2 * self.margin)
        side = min(max(side, self.min_side_px), max(width, height))
        x0 = int(np.clip(cx - side / 2, 0, max(width - side, 0)))
        y0 = int(np.clip(cy - side / 2, 0, max(height - side, 0)))
        return x0, y0, int(min(x0 + side, width)), int(min(y0 + side, height))


def extract_skeleton(path: str | Path, options: PoseOptions = PoseOptions(),
                     progress: bool = False) -> PoseRun:
    """Run foreground extraction and BlazePose over a clip; InputError if no person is found."""
    from tennis_coach.pose.mediapipe_backend import BlazePose

    info = probe(path)
    frames = prefetch(iter_frames(path, options.start_frame, options.end_frame,
                                  options.max_side_px))
    first = list(islice(frames, PRIME_FRAMES))  # the reader raises if there is no frame
    # (BlazePose is created after: its graph threads log on start-up until its first frame)
    with BlazePose(options.min_detection_confidence) as pose:
        total = (min(options.end_frame or info.n_frames, info.n_frames) - options.start_frame
                 if info.n_frames else None)
        bar = _progress_bar(total, progress, Path(path).name)
        scale = first[0].scale
        grower = RegionGrower(options.foreground)
        grower.prime([f.image for f in first])
        tracker = CropTracker((first[0].image.shape[1], first[0].image.shape[0]),
                              options.crop_margin, options.min_crop_px)
        landmarks, boxes, used_crop, fg_ms, times, indices = [], [], [], [], [], []
        joints = None
        started = time.perf_counter()
        for frame in chain(first, frames):
            crop = None
            if options.use_crop:
                t0 = time.perf_counter()
                fg = grower.process(frame.image, joints)
                fg_ms.append(1000 * (time.perf_counter() - t0))
                crop = tracker.update(fg.box)
                boxes.append(fg.box if fg.box else (np.nan,) * 4)
            found = pose.process(frame.image, crop)
            if found is None and crop is not None:
                found = pose.process(frame.image)
                tracker.update(None)
            used_crop.append(found is not None and crop is not None)
            points = found.points if found else np.full((33, 3), np.nan)
            joints = landmark_joints(points) if found else None
            landmarks.append(points)
            times.append(frame.time_s)
            indices.append(frame.index)
            bar.update(1)
    bar.close()
    elapsed = time.perf_counter() - started
    raw = np.array(landmarks)
    raw[..., :2] /= scale  # back to original pixels
    skeleton, vfr = _to_sequence(raw, np.array(times), np.array(indices), info, str(path))
    if not skeleton.detected().any():
        raise InputError(path, "no person detected in any frame")
    boxes_px = (np.array(boxes, float) / scale if boxes else np.full((len(raw), 4), np.nan))
    return PoseRun(skeleton, boxes_px, np.array(used_crop), np.array(fg_ms), len(raw),
                   elapsed, vfr)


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
                 source: str) -> tuple[SkeletonSequence, bool]:
    """Canonical sequence; a variable-frame-rate clip is resampled onto a uniform time grid."""
    conf = np.nan_to_num(raw[..., 2], nan=0.0)
    size = (info.width, info.height)
    steps = np.diff(times_s)
    vfr = bool(len(steps) > 2 and np.median(steps) > 0
               and np.abs(steps - np.median(steps)).max() > VFR_TOLERANCE * np.median(steps))
    if not vfr:
        seq = SkeletonSequence.from_joint_arrays(raw[..., :2], conf, BLAZEPOSE_LANDMARKS, info.fps,
                                                 image_size=size, frame_index=indices,
                                                 source=source)
        return seq, False
    fps = 1.0 / float(np.median(steps))
    grid = np.arange(times_s[0], times_s[-1] + 0.5 / fps, 1.0 / fps)
    flat = np.concatenate([raw[..., :2], conf[..., None]], axis=2).reshape(len(raw), -1)
    resampled = np.stack([_interp_nan(grid, times_s, col) for col in flat.T], axis=1)
    resampled = resampled.reshape(len(grid), len(BLAZEPOSE_LANDMARKS), 3)
    seq = SkeletonSequence.from_joint_arrays(
        resampled[..., :2], resampled[..., 2], BLAZEPOSE_LANDMARKS, fps, image_size=size,
        frame_index=np.round(grid * fps).astype(int), source=source)
    return seq, True


def _interp_nan(grid: np.ndarray, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    valid = np.isfinite(values)
    if valid.sum() < 2:
        return np.full(grid.shape, np.nan)
    out = np.interp(grid, times[valid], values[valid])
    nearest = np.clip(np.searchsorted(times, grid), 0, len(times) - 1)
    return np.where(valid[nearest], out, np.nan)  # keep gaps as gaps


# ----- the `pose` command ---------------------------------------------------------------------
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
        seq = load_keypoints(path)
        stop = options.end_frame if options.end_frame is not None else seq.n_frames
        seq = seq.slice_frames(options.start_frame, stop)
        if seq.n_frames == 0 or not seq.detected().any():
            raise InputError(path, "no frame with a skeleton in the keypoint file")
        run = None
    else:
        run = extract_skeleton(path, options, progress)
        seq = run.skeleton
    return seq.replace(fps=seq.fps * options.slow_motion), run


def angles_from_skeleton(raw: SkeletonSequence, options: PoseOptions = PoseOptions()) -> PoseResult:
    """Clean a raw skeleton, find the hitting side, compute angles and angular velocities."""
    cleaned, report = kinematics.clean(raw, options.kinematics)
    cleaned = cleaned.replace(cleaned=True)
    handedness = (kinematics.detect_handedness(cleaned) if options.handedness == "auto"
                  else options.handedness)
    angles = kinematics.joint_angles(cleaned)
    return PoseResult(raw, cleaned, angles, kinematics.angular_velocities(angles, cleaned.fps),
                      handedness, report)


def run_pose_command(clip: Path, outdir: Path, options: PoseOptions, write_video: bool = False,
                     progress: bool = True) -> dict[str, Any]:
    """`tennis-coach pose`: keypoints, angles, plot (and an annotated video) in `outdir`."""
    raw, run = load_skeleton(clip, options, progress)
    result = angles_from_skeleton(raw, options)
    files = write_pose_outputs(result, outdir, Path(clip).stem)
    if write_video:
        if run is None:
            raise InputError(clip, "--video needs a video input, not a keypoint file")
        from tennis_coach.report.annotated_video import write_annotated_video

        files["video"] = str(write_annotated_video(clip, result, run.boxes_px, options,
                                                   outdir / f"{Path(clip).stem}.annotated.mp4"))
    summary = _summary(clip, result, run, files)
    write_atomic(outdir / f"{Path(clip).stem}.summary.json", json.dumps(summary, indent=2))
    _print_summary(summary)
    return summary


def write_pose_outputs(result: PoseResult, outdir: Path, stem: str) -> dict[str, str]:
    """Keypoints (JSON, CSV), angles CSV with velocities, and the angle plot."""
    from tennis_coach.report.angles_plot import plot_angles

    outdir.mkdir(parents=True, exist_ok=True)
    files = {
        "keypoints_json": result.cleaned.save(outdir / f"{stem}.keypoints.json"),
        "keypoints_csv": result.cleaned.save(outdir / f"{stem}.keypoints.csv"),
        "raw_keypoints_json": result.raw.save(outdir / f"{stem}.raw_keypoints.json"),
    }
    table = result.angles.merge(result.velocities, on="time_s")
    angles_csv = outdir / f"{stem}.angles.csv"
    write_atomic(angles_csv, table.to_csv(index=False, float_format="%.3f"))
    files["angles_csv"] = angles_csv
    files["angles_png"] = plot_angles(result.angles, result.handedness,
                                      outdir / f"{stem}.angles.png", title=stem)
    return {k: str(v) for k, v in files.items()}


def _summary(clip: Path, result: PoseResult, run: PoseRun | None, files: dict) -> dict[str, Any]:
    summary: dict[str, Any] = {
        "input": str(clip), "frames": result.raw.n_frames, "fps": result.raw.fps,
        "frames_with_skeleton": int(result.raw.detected().sum()),
        "handedness": result.handedness, "cleaning": asdict(result.report),
        "cleaning_summary": result.report.summary(), "files": files,
    }
    if run is not None:
        summary.update({
            "elapsed_s": round(run.elapsed_s, 3),
            "frames_per_s": round(run.n_frames / run.elapsed_s, 2) if run.elapsed_s else None,
            "pose_on_crop_fraction": round(float(run.used_crop.mean()), 4),
            "foreground_ms_median": (round(float(np.median(run.foreground_ms)), 3)
                                     if run.foreground_ms.size else None),
            "variable_frame_rate": run.variable_frame_rate,
        })
    return summary


def _print_summary(summary: dict[str, Any]) -> None:
    print(f"{summary['input']}: {summary['frames_with_skeleton']}/{summary['frames']} frames with "
          f"a skeleton, {summary['handedness']}-handed; {summary['cleaning_summary']}")
    for name, path in summary["files"].items():
        print(f"  {name:>18}: {path}")


def run_demo(outdir: Path, progress: bool = True) -> dict[str, Any]:
    """Render a synthetic forehand, run `pose` on it, and compare with the known truth."""
    from tennis_coach.synth import StrokeParams, render_stroke, write_clip

    outdir.mkdir(parents=True, exist_ok=True)
    clip = render_stroke(StrokeParams())
    paths = write_clip(clip, outdir / "synthetic_forehand")
    summary = run_pose_command(Path(paths["video"]), outdir, PoseOptions.from_config(None),
                               write_video=True, progress=progress)
    measured = pd.read_csv(summary["files"]["angles_csv"])
    errors = {c: float(np.nanmedian(np.abs(measured[c] - clip.angles[c])))
              for c in ("right_elbow_deg", "right_shoulder_deg", "right_knee_deg")}
    print("median angle error against the rendered truth: " +
          ", ".join(f"{c} {e:.1f} deg" for c, e in errors.items()))
    return summary
