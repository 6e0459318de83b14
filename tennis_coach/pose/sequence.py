"""`SkeletonSequence`: the exchange type between stages, and readers for other tools' keypoints.

A sequence holds `points`, shape (T, J, 3): x and y in pixels (or normalised units when the source
gives no image size) and a confidence in [0, 1], for T frames and the J joints of
`tennis_coach.pose.skeleton.CANONICAL_JOINTS`. A joint a source does not have, or did not see in
a frame, is NaN in x and y and 0 in confidence. Every reader maps its source onto the canonical
joints, so later stages never depend on which pose tool produced the data.

`world_xyz`, shape (T, J, 3) or None, holds the pose model's 3D estimate of the same joints when it
gives one (BlazePose's world landmarks: metres, origin between the hips, x to the image's right,
y down, z away from the camera); sources without it leave it None, and every stage works without
it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tennis_coach.deprecation import moved_names
from tennis_coach.errors import InputError
from tennis_coach.files import write_atomic
from tennis_coach.pose.file_values import (DEFAULT_KEYPOINT_FPS, check_file, file_fps,
                                           fps_from_times, frame_number, frame_numbers_of,
                                           image_size_of, read_csv, read_json, reading, scaled,
                                           sanitised, sanitised_world)
from tennis_coach.pose.skeleton import (BLAZEPOSE_LANDMARKS, CANONICAL_JOINTS, COCO17_JOINTS,
                                        canonical_world, to_canonical)

# Moved to `pose.skeleton` and `pose.file_values` (tennis-coach 0.2).
__getattr__ = moved_names(__name__, {
    "add_derived_joints": "tennis_coach.pose.skeleton",
    **{name: "tennis_coach.pose.file_values" for name in (
        "MAX_FPS", "MAX_FRAME", "MAX_IMAGE_SIDE_PX", "MAX_ABS_COORDINATE", "MAX_WORLD_M",
        "PARSE_ERRORS", "frame_numbers_of", "file_fps", "image_size_of")}})
FILE_FORMAT = "tennis_coach.skeleton/1"
VFR_TOLERANCE = 0.1  # frame spacing varying more than this (relative) = variable frame rate
# What malformed content raises while a reader parses it (turned into one InputError).


@dataclass(frozen=True)
class SkeletonSequence:
    """T frames x J canonical joints x (x, y, confidence), with the frame rate and image size.

    `points` may come with any order or subset of joints named by `joint_names`: construction
    maps them onto `CANONICAL_JOINTS` (absent joints NaN with confidence 0, `neck` and `pelvis`
    derived when absent, unknown names dropped), so `JOINT_INDEX` always indexes `points`.
    `cleaned` records that the keypoints went through `kinematics.clean` already.
    `timestamps_s` holds each frame's container time for a variable-frame-rate clip (rows are
    still the decoded frames, `frame_index` their numbers); `uniform()` resamples such a
    sequence onto a regular grid for the stages that need one.
    """

    points: np.ndarray
    fps: float
    image_size: tuple[int, int] | None = None  # (width, height) in pixels; None = normalised
    frame_index: np.ndarray | None = None  # (T,) source frame numbers; None = 0..T-1
    source: str = ""
    joint_names: tuple[str, ...] = field(default=CANONICAL_JOINTS)
    cleaned: bool = False
    timestamps_s: np.ndarray | None = None  # (T,) container times; None = frame_index / fps
    world_xyz: np.ndarray | None = None  # (T, J, 3) metres, hip-centred; None = not estimated

    def __post_init__(self) -> None:
        points = np.asarray(self.points, dtype=float)
        if points.ndim != 3 or points.shape[2] != 3:
            raise ValueError(f"points must have shape (T, J, 3), got {points.shape}")
        names = tuple(self.joint_names)
        if points.shape[1] != len(names):
            raise ValueError(f"{points.shape[1]} joints in points, {len(names)} names")
        if len(set(names)) != len(names):
            raise ValueError("joint_names has duplicates")
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise ValueError(f"fps must be positive, got {self.fps}")
        frame_index = (np.arange(len(points)) if self.frame_index is None
                       else np.asarray(self.frame_index, dtype=int))
        if frame_index.shape != (len(points),):
            raise ValueError("frame_index must have one entry per frame")
        points = sanitised(points)  # before deriving neck and pelvis from absurd values
        world = None if self.world_xyz is None else np.asarray(self.world_xyz, dtype=float)
        if world is not None and world.shape != points.shape[:2] + (3,):
            raise ValueError(f"world_xyz must have shape {points.shape[:2] + (3,)}, "
                             f"got {world.shape}")
        world = None if world is None else sanitised_world(world)
        if names != CANONICAL_JOINTS:
            points = to_canonical(points, names)
            world = None if world is None else canonical_world(world, names)
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "world_xyz", world)
        object.__setattr__(self, "joint_names", CANONICAL_JOINTS)
        object.__setattr__(self, "frame_index", frame_index)
        object.__setattr__(self, "cleaned", bool(self.cleaned))
        if self.timestamps_s is not None:
            times = np.asarray(self.timestamps_s, dtype=float)
            if times.shape != (len(points),) or not np.isfinite(times).all() or (
                    np.diff(times) <= 0).any():
                raise ValueError("timestamps_s must be one increasing finite time per frame")
            object.__setattr__(self, "timestamps_s", times)

    # ----- views -------------------------------------------------------------------------------
    @property
    def n_frames(self) -> int:
        return int(self.points.shape[0])

    @property
    def xy(self) -> np.ndarray:
        """(T, J, 2) joint positions."""
        return self.points[..., :2]

    @property
    def confidence(self) -> np.ndarray:
        """(T, J) per-joint confidence in [0, 1]."""
        return self.points[..., 2]

    @property
    def time_s(self) -> np.ndarray:
        """(T,) time of each frame in seconds: the container's, else frame number / fps."""
        return self.frame_index / self.fps if self.timestamps_s is None else self.timestamps_s

    @property
    def variable_rate(self) -> bool:
        """True when the frames are not evenly spaced in time (beyond `VFR_TOLERANCE`)."""
        steps = np.diff(self.time_s)
        return bool(len(steps) > 1 and np.abs(steps - np.median(steps)).max()
                    > VFR_TOLERANCE * np.median(steps))

    def uniform(self) -> "SkeletonSequence":
        """This sequence on a regular grid at `fps` (itself when already regular); each grid
        sample keeps the number of the decoded frame nearest in time, so frame numbers found on
        it are the source video's."""
        if not self.variable_rate:
            return self
        times = self.time_s
        grid = np.arange(times[0], times[-1] + 0.5 / self.fps, 1.0 / self.fps)
        nearest = _nearest(times, grid)
        world = None if self.world_xyz is None else self.world_xyz[nearest]
        return self.replace(points=self.resampled_points(grid),
                            frame_index=self.frame_index[nearest], timestamps_s=grid,
                            world_xyz=world)

    def resampled_points(self, times_s: np.ndarray) -> np.ndarray:
        """(len(times_s), J, 3): positions interpolated linearly in time, confidences of the
        nearest frame; a time whose nearest frame lacks a joint lacks it too (gaps stay)."""
        nearest = _nearest(self.time_s, times_s)
        out = self.points[nearest].copy()
        for j in range(self.points.shape[1]):
            known = np.isfinite(self.points[:, j, :2]).all(axis=1)
            if known.sum() < 2:
                continue
            for axis in (0, 1):
                out[:, j, axis] = np.interp(times_s, self.time_s[known],
                                            self.points[known, j, axis])
        out[~np.isfinite(self.points[nearest, :, 0]), :2] = np.nan
        return out

    def joint_xy(self, name: str) -> np.ndarray:
        """(T, 2) positions of one joint."""
        return self.xy[:, self.joint_names.index(name)]

    def detected(self, min_confidence: float = 0.0) -> np.ndarray:
        """(T,) True where the frame has a skeleton (shoulders and hips present)."""
        core = [self.joint_names.index(n) for n in
                ("left_shoulder", "right_shoulder", "left_hip", "right_hip")]
        ok = np.isfinite(self.xy[:, core]).all(axis=(1, 2))
        return ok & (self.confidence[:, core].min(axis=1) > min_confidence)

    def torso_length(self) -> float:
        """Median neck-to-pelvis distance over the frames (the body-size unit)."""
        length = np.linalg.norm(self.joint_xy("neck") - self.joint_xy("pelvis"), axis=1)
        finite = length[np.isfinite(length)]
        return float(np.median(finite)) if finite.size else float("nan")

    def replace(self, **changes: Any) -> "SkeletonSequence":
        values = {name: getattr(self, name) for name in
                  ("points", "fps", "image_size", "frame_index", "source", "cleaned",
                   "timestamps_s", "world_xyz")}
        values.update(changes)
        return SkeletonSequence(**values)

    def slice_frames(self, start: int, stop: int) -> "SkeletonSequence":
        """Frames [start, stop) by position in this sequence."""
        times = None if self.timestamps_s is None else self.timestamps_s[start:stop]
        world = None if self.world_xyz is None else self.world_xyz[start:stop]
        return self.replace(points=self.points[start:stop],
                            frame_index=self.frame_index[start:stop], timestamps_s=times,
                            world_xyz=world)

    # ----- constructors --------------------------------------------------------------------------
    @classmethod
    def from_joint_arrays(cls, xy: np.ndarray, confidence: np.ndarray | None,
                          source_joints: tuple[str, ...], fps: float, **kwargs: Any
                          ) -> "SkeletonSequence":
        """Map (T, K, 2) positions of named source joints onto the canonical skeleton."""
        xy = np.asarray(xy, dtype=float)
        if confidence is None:
            confidence = np.isfinite(xy).all(axis=2).astype(float)
        points = np.concatenate([xy, np.asarray(confidence, dtype=float)[..., None]], axis=2)
        return cls(points=points, fps=fps, joint_names=tuple(source_joints), **kwargs)

    @classmethod
    def from_mediapipe_json(cls, path: str | Path, fps: float = DEFAULT_KEYPOINT_FPS,
                            image_size: tuple[int, int] | None = None) -> "SkeletonSequence":
        """MediaPipe Pose JSON: {"landmarks_data": [{"frame", "landmarks": [{x, y, visibility}]}]}.

        x and y are normalised to the image; they are scaled to pixels when `image_size` is given.
        """
        data = read_json(path)
        with reading(path, "not a MediaPipe landmarks JSON"):
            frames = data["landmarks_data"]
            if not isinstance(frames, list) or not frames:
                raise ValueError("'landmarks_data' is not a non-empty list of frames")
            frame_numbers = frame_numbers_of([f["frame"] for f in frames])
            xyv = np.full((len(frames), len(BLAZEPOSE_LANDMARKS), 3), np.nan)
            for i, frame in enumerate(frames):
                marks = frame["landmarks"] or []
                if not isinstance(marks, list):
                    raise ValueError(f"frame {i}: 'landmarks' is not a list")
                marks = marks[:len(BLAZEPOSE_LANDMARKS)]
                if marks:
                    xyv[i, :len(marks)] = [[m["x"], m["y"], m.get("visibility", 1.0)]
                                           for m in marks]
            return cls.from_joint_arrays(scaled(xyv[..., :2], image_size), xyv[..., 2],
                                         BLAZEPOSE_LANDMARKS, fps, image_size=image_size,
                                         frame_index=frame_numbers - frame_numbers.min(),
                                         source=str(path))

    @classmethod
    def from_coco_json(cls, path: str | Path, fps: float = DEFAULT_KEYPOINT_FPS,
                       image_size: tuple[int, int] | None = None) -> "SkeletonSequence":
        """COCO-style results as AlphaPose writes them: [{"image_id", "keypoints": [x, y, s]*17}].

        With several people in one image, the highest-scoring one is kept. A keypoint given as
        (0, 0, 0), COCO's "not labelled", is missing (NaN), not a point at the image's corner.
        """
        data = read_json(path)
        if not data:
            raise InputError(path, "no detections in the keypoint file")
        with reading(path, "not a COCO keypoint results JSON"):
            best: dict[int, tuple[float, list[float]]] = {}
            for det in data:
                frame = frame_number(det["image_id"])
                score = float(det.get("score", 1.0))
                if frame not in best or score > best[frame][0]:
                    best[frame] = (score, det["keypoints"])
            frames = sorted(best)
            kp = np.array([best[f][1] for f in frames], dtype=float)
            if kp.shape != (len(frames), 17 * 3):
                raise ValueError("every 'keypoints' must be a list of 17 x 3 numbers")
            kp = kp.reshape(len(frames), 17, 3)
            kp[(kp == 0).all(axis=2), :2] = np.nan
            return cls.from_joint_arrays(kp[..., :2], kp[..., 2], COCO17_JOINTS, fps,
                                         image_size=image_size, frame_index=np.array(frames),
                                         source=str(path))

    @classmethod
    def from_movenet_csv(cls, path: str | Path, fps: float = DEFAULT_KEYPOINT_FPS,
                         image_size: tuple[int, int] | None = None) -> "SkeletonSequence":
        """MoveNet CSV: one row per frame, columns `<joint>_y, <joint>_x, ...` (normalised)."""
        table = read_csv(path)
        names = [c[:-2] for c in table.columns if c.endswith("_x") and f"{c[:-2]}_y" in table]
        if not names:
            raise InputError(path, "no '<joint>_x' / '<joint>_y' columns: not a MoveNet CSV")
        with reading(path, "malformed MoveNet CSV"):
            xy = np.stack([table[[f"{n}_x", f"{n}_y"]].to_numpy(float) for n in names], axis=1)
            return cls.from_joint_arrays(scaled(xy, image_size), None, tuple(names), fps,
                                         image_size=image_size, source=str(path))

    # ----- our own files -------------------------------------------------------------------------
    def to_dataframe(self) -> pd.DataFrame:
        """One row per frame: frame, time_s, <joint>_x, <joint>_y, <joint>_conf, cleaned, then
        (with `world_xyz`) <joint>_world_x_m, _world_y_m, _world_z_m."""
        columns: dict[str, np.ndarray] = {"frame": self.frame_index, "time_s": self.time_s}
        for j, name in enumerate(self.joint_names):
            columns[f"{name}_x"] = self.points[:, j, 0]
            columns[f"{name}_y"] = self.points[:, j, 1]
            columns[f"{name}_conf"] = self.points[:, j, 2]
        columns["cleaned"] = np.full(self.n_frames, int(self.cleaned))
        if self.world_xyz is not None:
            for j, name in enumerate(self.joint_names):
                for axis, letter in enumerate("xyz"):
                    columns[f"{name}_world_{letter}_m"] = self.world_xyz[:, j, axis]
        return pd.DataFrame(columns)

    def to_json_dict(self) -> dict[str, Any]:
        pts = np.where(np.isfinite(self.points), np.round(self.points, 3), None)
        return {
            "format": FILE_FORMAT, "fps": self.fps, "source": self.source,
            "image_size": list(self.image_size) if self.image_size else None,
            "cleaned": self.cleaned,
            "joint_names": list(self.joint_names), "frame_index": self.frame_index.tolist(),
            **({} if self.timestamps_s is None
               else {"time_s": np.round(self.timestamps_s, 6).tolist()}),
            "points": pts.tolist(),
            **({} if self.world_xyz is None else {"world_xyz": np.where(
                np.isfinite(self.world_xyz), np.round(self.world_xyz, 4), None).tolist()}),
        }

    def save(self, path: str | Path) -> Path:
        """Write as our JSON (`.json`) or CSV (`.csv`), atomically."""
        path = Path(path)
        if path.suffix.lower() == ".csv":
            write_atomic(path, self.to_dataframe().to_csv(index=False, float_format="%.7g"))
        else:
            write_atomic(path, json.dumps(self.to_json_dict()))
        return path

    @classmethod
    def from_json_dict(cls, data: dict[str, Any], path: str | Path) -> "SkeletonSequence":
        with reading(path, "malformed tennis_coach skeleton file"):
            names = data["joint_names"]
            if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
                raise ValueError("'joint_names' is not a list of names")
            frames = frame_numbers_of(data["frame_index"])
            if len(frames) == 0:
                raise InputError(path, "the skeleton file holds no frame")
            points = np.array(data["points"], dtype=float)
            if points.shape != (len(frames), len(names), 3):
                raise ValueError(f"'points' must be frames x joints x 3 = "
                                 f"{len(frames)} x {len(names)} x 3")
            cleaned = data.get("cleaned", False)
            if not isinstance(cleaned, bool):
                raise ValueError("'cleaned' must be true or false")
            times = data.get("time_s")
            if times is not None:
                times = np.array(times, dtype=float)
            world = data.get("world_xyz")
            if world is not None:
                world = np.array(world, dtype=float)
                if world.shape != points.shape:
                    raise ValueError(f"'world_xyz' must be frames x joints x 3 = "
                                     f"{len(frames)} x {len(names)} x 3")
            return cls(points=points, fps=file_fps(data["fps"]),
                       image_size=image_size_of(data.get("image_size")), frame_index=frames,
                       source=str(data.get("source", path)), joint_names=tuple(names),
                       cleaned=cleaned, timestamps_s=times, world_xyz=world)

    @classmethod
    def from_csv(cls, path: str | Path, fps: float | None = None) -> "SkeletonSequence":
        """Our CSV (frame, time_s, <joint>_x/_y/_conf, optional <joint>_world_x_m/_y_m/_z_m); fps
        from the time column unless given."""
        table = read_csv(path)
        names = tuple(c[:-5] for c in table.columns if c.endswith("_conf"))
        with reading(path, "malformed tennis_coach keypoint CSV"):
            points = np.stack([table[[f"{n}_x", f"{n}_y", f"{n}_conf"]].to_numpy(float)
                               for n in names], axis=1)
            frames = frame_numbers_of(table["frame"].to_numpy(float))
            cleaned = set(table["cleaned"]) if "cleaned" in table else {0}
            if not cleaned <= {0, 1}:
                raise ValueError("column 'cleaned' must hold 0 or 1")
            times = table["time_s"].to_numpy(float)
            given = fps is not None  # a given rate replaces the file's times
            if not given:
                fps = fps_from_times(times, frames)
            regular = given or np.allclose(times, frames / fps, atol=1e-3)
            world = None
            if all(f"{n}_world_{a}_m" in table for n in names for a in "xyz"):
                world = np.stack([table[[f"{n}_world_{a}_m" for a in "xyz"]].to_numpy(float)
                                  for n in names], axis=1)
            return cls(points=points, fps=fps, frame_index=frames, source=str(path),
                       joint_names=names, cleaned=cleaned == {1},
                       timestamps_s=None if regular else times, world_xyz=world)


def load_keypoints(path: str | Path, fps: float | None = None,
                   image_size: tuple[int, int] | None = None) -> SkeletonSequence:
    """Read any supported keypoint file, recognising the format from its content."""
    path = Path(path)
    check_file(path)
    rate = fps or DEFAULT_KEYPOINT_FPS
    if path.suffix.lower() == ".csv":
        header = read_csv(path).columns
        if "time_s" in header:
            return SkeletonSequence.from_csv(path, fps)
        return SkeletonSequence.from_movenet_csv(path, rate, image_size)
    if path.suffix.lower() != ".json":
        raise InputError(path, "unknown keypoint file type (expected .json or .csv)")
    data = read_json(path)
    if isinstance(data, dict) and data.get("format") == FILE_FORMAT:
        seq = SkeletonSequence.from_json_dict(data, path)
        if not fps:
            return seq
        times = None if seq.timestamps_s is None else seq.timestamps_s * seq.fps / fps
        return seq.replace(fps=fps, timestamps_s=times)
    if isinstance(data, dict) and "landmarks_data" in data:
        return SkeletonSequence.from_mediapipe_json(path, rate, image_size)
    if isinstance(data, list):
        return SkeletonSequence.from_coco_json(path, rate, image_size)
    raise InputError(path, "JSON is neither tennis_coach, MediaPipe nor COCO keypoints")


def _nearest(times_s: np.ndarray, query_s: np.ndarray) -> np.ndarray:
    """Index of the time in increasing `times_s` nearest each of `query_s`."""
    right = np.clip(np.searchsorted(times_s, query_s), 1, len(times_s) - 1)
    left = right - 1
    return np.where(np.abs(times_s[left] - query_s) <= np.abs(times_s[right] - query_s), left,
                    right) if len(times_s) > 1 else np.zeros(len(query_s), dtype=int)
