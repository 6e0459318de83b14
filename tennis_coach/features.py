"""Features: a fixed-length vector per stroke from a skeleton sequence, for any pose source.

Steps, each making the vector invariant to something a stroke label does not depend on:
1. `kinematics.clean` (outliers, gaps, low-pass), then `to_right_handed`: a left-handed player is
   mirrored, so `right_*` is always the hitting side (`handedness` = the coach's flag, or "auto").
2. Body frame: every joint relative to the pelvis of its frame, divided by the median torso
   length (invariant to the player's position and size in the image), y pointing up.
3. Facing: seen from the front, the player's right side is on the image's left; seen from behind,
   on its right. Flipping x (labels unchanged) turns one view into the other, so x is multiplied
   by the sign of the median right-minus-left shoulder and hip x offsets: every stroke is then
   described as if filmed from behind. A forehand from behind and a backhand from the front, alike
   in raw image x, differ again.
4. Time: the contact frame is the peak of the hitting wrist's speed (not searched in the first
   and last `edge_margin_s`, where pose and filters are least reliable). Channels are resampled
   at `n_samples` instants from `before_contact_s` before to `after_contact_s` after contact,
   holding the edge values when the clip is shorter than the window. Seconds are those of the
   sequence's frame rate: give a slow-motion clip at its real-time rate (`pipeline.load_skeleton`
   with `slow_motion`), so windows and speeds refer to the real motion.
Per-instant channels: body-frame x, y of the arm, head, knee and ankle joints (the hitting wrist
and elbow are the racket-side path), joint angles / 180 deg, both wrist speeds (torso lengths per
second), the distance between the wrists (small in two-handed strokes), each wrist relative
to its shoulder and its height above the nose, and the signed shoulder and hip widths (body turn).
The vector holds the resampled channels, their mean, std, min and max over the window, then
shape descriptors of each wrist's path within `context_s` of contact that do not depend on the
exact contact frame: where the wrist was (a 6 x 5 occupancy grid in the body frame), where it
moved (a speed-weighted histogram of 8 directions), its peak and mean speed and its x and y
ranges, its position and direction of motion at peak speed; and the 10/50/90 % quantiles of the
wrist distance. Only the nose and the 12 body joints are used, which COCO, MoveNet and BlazePose
all provide. Values that stay unknown (a joint never seen) are 0, the pelvis.
With `FeatureConfig(world=True)` the vector also holds 3D channels from the pose model's world
landmarks (`world_channels`, in the hips' frame, so independent of the camera's place), sampled and
summarised the same way; the shipped models do not use them (docs/classify.md).

`mirror_pair` gives the features of a stroke and of its mirror image, both read as right-handed;
the classifier is trained on both and averages its probabilities over both
(`classify.ensemble.MirrorAveragedClassifier`), so its answer does not depend on handedness.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.ndimage import gaussian_filter1d
from tqdm import tqdm

from tennis_coach.errors import InputError
from tennis_coach.kinematics import (
    MIN_GRADIENT_FRAMES, KinematicsConfig, butterworth, clean, joint_angles, lowpass_min_frames,
    mirror, to_right_handed)
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.pose.skeleton import JOINT_INDEX

POSITION_JOINTS: tuple[str, ...] = (
    "right_wrist", "right_elbow", "right_shoulder", "left_wrist", "left_elbow", "nose", "neck",
    "right_hip", "right_knee", "left_knee", "right_ankle", "left_ankle",
)
ANGLE_COLUMNS: tuple[str, ...] = (
    "right_elbow_deg", "left_elbow_deg", "right_shoulder_deg", "left_shoulder_deg",
    "right_hip_deg", "left_hip_deg", "right_knee_deg", "left_knee_deg",
)
SIDES = ("right", "left")
SUMMARY_STATS: tuple[str, ...] = ("mean", "std", "min", "max")
WINDOW_MARGIN_S = 0.5  # real seconds `stroke_window` keeps beyond the features' reach
# Occupancy grid of a wrist in the body frame (torso lengths): x across, y up from the pelvis.
GRID_X = np.array([-np.inf, -1.0, -0.4, 0.0, 0.4, 1.0, np.inf])
GRID_Y = np.array([-np.inf, -0.5, 0.3, 1.0, 1.5, np.inf])
N_DIRECTIONS = 8
DISTANCE_QUANTILES = (10, 50, 90)
SPEED_SMOOTH_S = 0.05  # Gaussian sigma (s) of the speed used to find contact
WORLD_JOINTS: tuple[str, ...] = (
    "right_wrist", "right_elbow", "right_shoulder", "left_wrist", "left_elbow", "left_shoulder",
    "nose", "right_knee", "left_knee", "right_ankle", "left_ankle",
)
HIP_AXES = ("across", "up", "forward")


@dataclass(frozen=True)
class FeatureConfig:
    """Windows and resolution of the features."""

    n_samples: int = 16
    before_contact_s: float = 0.8
    after_contact_s: float = 0.5
    context_s: float = 1.0
    edge_margin_s: float = 0.15
    kinematics: KinematicsConfig = field(default_factory=KinematicsConfig)
    world: bool = False  # add the 3D channels of `world_channels` (needs `world_xyz`)


# ----- names -----------------------------------------------------------------------------------
def channel_names() -> list[str]:
    """Names of the per-instant channels, in column order."""
    names = [f"{joint}_{axis}" for joint in POSITION_JOINTS for axis in ("x", "y")]
    names += [c.replace("_deg", "_angle") for c in ANGLE_COLUMNS]
    names += [f"{side}_wrist_speed" for side in SIDES] + ["wrist_distance"]
    names += [f"{side}_wrist_from_shoulder_{axis}" for side in SIDES for axis in ("x", "y")]
    names += [f"{side}_wrist_above_nose" for side in SIDES]
    return names + ["shoulder_width", "hip_width"]


def shape_names() -> list[str]:
    """Names of the shape descriptors, in order."""
    names = []
    for side in SIDES:
        names += [f"{side}_wrist_at_x{i}_y{j}" for i in range(len(GRID_X) - 1)
                  for j in range(len(GRID_Y) - 1)]
        names += [f"{side}_wrist_moves_{-180 + k * 360 // N_DIRECTIONS}deg"
                  for k in range(N_DIRECTIONS)]
        names += [f"{side}_wrist_{n}" for n in ("peak_speed", "mean_speed", "x_range", "y_range",
                                                 "x_at_peak", "y_at_peak", "dx_at_peak",
                                                 "dy_at_peak")]
    return names + [f"wrist_distance_q{q}" for q in DISTANCE_QUANTILES]


def world_channel_names() -> list[str]:
    """Names of the per-instant 3D channels (`world_channels`), in column order."""
    names = [f"{joint}_3d_{axis}" for joint in WORLD_JOINTS for axis in HIP_AXES]
    names += ["trunk_twist_3d", "trunk_lean_forward_3d", "trunk_lean_side_3d"]
    names += [f"{side}_{joint}_3d_angle" for side in SIDES for joint in ("elbow", "knee")]
    names += [f"{side}_arm_elevation_3d" for side in SIDES]
    return names + [f"{side}_wrist_speed_3d" for side in SIDES] + ["wrist_distance_3d"]


def feature_names(config: FeatureConfig = FeatureConfig()) -> list[str]:
    """Names of the `stroke_features` vector entries."""
    names = _sampled_names(channel_names(), config) + shape_names()
    return names + (_sampled_names(world_channel_names(), config) if config.world else [])


def _sampled_names(channels: list[str], config: FeatureConfig) -> list[str]:
    samples = [f"{c}@{k}" for k in range(config.n_samples) for c in channels]
    return samples + [f"{c}_{stat}" for stat in SUMMARY_STATS for c in channels]


# ----- body frame --------------------------------------------------------------------------------
def prepare(sequence: SkeletonSequence, handedness: str = "auto",
            config: FeatureConfig = FeatureConfig()) -> SkeletonSequence:
    """Cleaned sequence with the hitting arm on the `right_*` joints."""
    cleaned, _ = clean(sequence, config.kinematics)
    return to_right_handed(cleaned, handedness)[0]


def facing_sign(sequence: SkeletonSequence) -> float:
    """+1 if the player's right side is on the image's right (filmed from behind), else -1."""
    xy = sequence.xy
    offset = sum(xy[:, JOINT_INDEX[f"right_{j}"], 0] - xy[:, JOINT_INDEX[f"left_{j}"], 0]
                 for j in ("shoulder", "hip"))
    median = np.nanmedian(offset) if np.isfinite(offset).any() else 0.0
    return -1.0 if median < 0 else 1.0


def body_frame(sequence: SkeletonSequence) -> np.ndarray:
    """(T, J, 2) joints relative to the pelvis, in torso lengths, y up, facing-normalised."""
    xy = sequence.xy - sequence.xy[:, [JOINT_INDEX["pelvis"]]]
    scale = sequence.torso_length()
    if not (np.isfinite(scale) and scale > 0):
        scale = 1.0
    return xy / scale * np.array([facing_sign(sequence), -1.0])


def hitting_wrist_speed(sequence: SkeletonSequence) -> np.ndarray:
    """(T,) speed of the right (hitting) wrist relative to the pelvis, torso lengths per s."""
    return _wrist_velocities(body_frame(sequence), sequence.fps)[1][0]


def contact_frame(sequence: SkeletonSequence, config: FeatureConfig = FeatureConfig()) -> int:
    """Frame position of the hitting wrist's peak (smoothed) speed, away from the clip's ends."""
    speed = pd.Series(hitting_wrist_speed(sequence)).interpolate(limit_direction="both")
    speed = gaussian_filter1d(speed.fillna(0.0).to_numpy(),
                              max(SPEED_SMOOTH_S * sequence.fps, 1e-3), mode="nearest")
    margin = int(config.edge_margin_s * sequence.fps)
    if len(speed) > 2 * margin:
        speed[:margin] = speed[len(speed) - margin:] = -np.inf
    return int(np.argmax(speed)) if len(speed) else 0


# ----- channels and descriptors ----------------------------------------------------------------
def frame_channels(sequence: SkeletonSequence) -> pd.DataFrame:
    """(T, C) per-frame channels of a prepared (cleaned, right-handed) sequence, gaps filled."""
    body = body_frame(sequence)
    joint = {name: body[:, JOINT_INDEX[name]] for name in JOINT_INDEX}
    positions = [joint[j][:, axis] for j in POSITION_JOINTS for axis in (0, 1)]
    angles = joint_angles(sequence)[list(ANGLE_COLUMNS)].to_numpy(float).T / 180.0
    _, speeds = _wrist_velocities(body, sequence.fps)
    wrists = [joint[f"{side}_wrist"] for side in SIDES]
    from_shoulder = [(joint[f"{side}_wrist"] - joint[f"{side}_shoulder"])[:, axis]
                     for side in SIDES for axis in (0, 1)]
    above_nose = [joint[f"{side}_wrist"][:, 1] - joint["nose"][:, 1] for side in SIDES]
    widths = [joint[f"right_{j}"][:, 0] - joint[f"left_{j}"][:, 0] for j in ("shoulder", "hip")]
    columns = [*positions, *angles, *speeds,
               np.linalg.norm(wrists[0] - wrists[1], axis=1), *from_shoulder, *above_nose,
               *widths]
    table = pd.DataFrame(np.column_stack(columns), columns=channel_names())
    return table.interpolate(limit_direction="both").fillna(0.0)


def world_channels(sequence: SkeletonSequence, config: FeatureConfig = FeatureConfig()
                   ) -> pd.DataFrame:
    """(T, C) per-frame 3D channels of a prepared sequence with `world_xyz`, gaps filled.

    The 3D joints are low-passed as `kinematics.clean` does the 2D ones, then put in the hips'
    frame (`hip_frame`), so they do not depend on where the camera stands: positions in torso
    lengths, the shoulder line's turn against the hip line and the trunk's lean (/ 180 deg),
    elbow and knee angles and each upper arm's elevation from the trunk (/ 180 deg), wrist
    speeds (torso lengths per s) and the distance between the wrists.
    """
    if sequence.world_xyz is None:
        raise InputError(sequence.source or None, "these features need the pose model's 3D "
                         "world landmarks, and this skeleton has none")
    world = smoothed_world(sequence.world_xyz, sequence.fps, config.kinematics)
    body = hip_frame(world)
    joint = {name: body[:, JOINT_INDEX[name]] for name in JOINT_INDEX}
    positions = [joint[j][:, axis] for j in WORLD_JOINTS for axis in range(3)]
    shoulders = joint["right_shoulder"] - joint["left_shoulder"]
    trunk = joint["neck"] - joint["pelvis"]
    turn = [np.arctan2(-shoulders[:, 2], shoulders[:, 0]) / np.pi,
            np.arctan2(trunk[:, 2], trunk[:, 1]) / np.pi,
            np.arctan2(trunk[:, 0], trunk[:, 1]) / np.pi]
    angles = [_angle_3d(joint[f"{side}_{a}"] - joint[f"{side}_{b}"],
                        joint[f"{side}_{c}"] - joint[f"{side}_{b}"]) / 180.0
              for side in SIDES for a, b, c in (("shoulder", "elbow", "wrist"),
                                                ("hip", "knee", "ankle"))]
    elevation = [_angle_3d(joint[f"{side}_elbow"] - joint[f"{side}_shoulder"], -trunk) / 180.0
                 for side in SIDES]
    wrists = [joint[f"{side}_wrist"] for side in SIDES]
    speeds = [np.linalg.norm(np.gradient(w, 1.0 / sequence.fps, axis=0), axis=1)
              if len(w) >= MIN_GRADIENT_FRAMES else np.zeros(len(w)) for w in wrists]
    columns = [*positions, *turn, *angles, *elevation, *speeds,
               np.linalg.norm(wrists[0] - wrists[1], axis=1)]
    table = pd.DataFrame(np.column_stack(columns), columns=world_channel_names())
    return table.interpolate(limit_direction="both").fillna(0.0)


def hip_frame(world_xyz: np.ndarray) -> np.ndarray:
    """(T, J, 3) 3D joints relative to the pelvis in the hips' frame (across: towards the right
    hip, horizontal; up; forward: the way the hips face), in torso lengths."""
    relative = world_xyz - world_xyz[:, [JOINT_INDEX["pelvis"]]]
    up = np.array([0.0, -1.0, 0.0])  # BlazePose's world y points down
    across = world_xyz[:, JOINT_INDEX["right_hip"]] - world_xyz[:, JOINT_INDEX["left_hip"]]
    across = across - np.outer(across @ up, up)
    across /= np.maximum(np.linalg.norm(across, axis=1, keepdims=True), 1e-9)
    forward = np.cross(across, up)
    axes = np.stack([across, np.broadcast_to(up, across.shape), forward], axis=1)  # (T, 3, 3)
    body = np.einsum("tjk,tak->tja", relative, axes)
    torso = np.linalg.norm(body[:, JOINT_INDEX["neck"]], axis=1)
    scale = float(np.nanmedian(torso)) if np.isfinite(torso).any() else 1.0
    return body / (scale if np.isfinite(scale) and scale > 0 else 1.0)


def smoothed_world(world_xyz: np.ndarray, fps: float, config: KinematicsConfig) -> np.ndarray:
    """Gaps filled over time, then the Butterworth low-pass of `kinematics.clean`."""
    flat = pd.DataFrame(world_xyz.reshape(len(world_xyz), -1))
    flat = flat.interpolate(limit_direction="both").to_numpy()  # columns all known or all NaN
    known = np.isfinite(flat).all(axis=0)
    out = flat.copy()
    if known.any() and len(flat) >= lowpass_min_frames(config.filter_order) and (
            0 < config.cutoff_hz < fps / 2):
        from scipy.signal import filtfilt  # as `kinematics.lowpass` does, on every column at once

        b, a = butterworth(config.filter_order, config.cutoff_hz / (fps / 2))
        out[:, known] = filtfilt(b, a, flat[:, known], axis=0)
    return out.reshape(world_xyz.shape)


def _angle_3d(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Unsigned angle between two (T, 3) vector series, 0..180 deg."""
    cross = np.linalg.norm(np.cross(u, v), axis=1)
    return np.degrees(np.arctan2(cross, (u * v).sum(axis=1)))


def shape_descriptors(channels: pd.DataFrame) -> np.ndarray:
    """The contact-independent descriptors of `shape_names` over the given frames (a wrist
    seen in fewer than `MIN_GRADIENT_FRAMES` of them has not moved)."""
    out = []
    for side in SIDES:
        x = channels[f"{side}_wrist_x"].to_numpy()
        y = channels[f"{side}_wrist_y"].to_numpy()
        occupancy, _, _ = np.histogram2d(x, y, bins=[GRID_X, GRID_Y])
        dx, dy = _steps(x), _steps(y)
        step = np.hypot(dx, dy)
        directions, _ = np.histogram(np.arctan2(dy, dx), bins=N_DIRECTIONS,
                                     range=(-np.pi, np.pi), weights=step)
        speed = channels[f"{side}_wrist_speed"].to_numpy()
        peak = int(np.argmax(gaussian_filter1d(speed, 1.5)))
        unit = max(step[peak], 1e-9)
        out += [occupancy.ravel() / len(x), directions / max(step.sum(), 1e-9),
                [speed.max(), speed.mean(), np.ptp(x), np.ptp(y),
                 x[peak], y[peak], dx[peak] / unit, dy[peak] / unit]]
    out.append(np.percentile(channels["wrist_distance"], DISTANCE_QUANTILES))
    return np.concatenate([np.ravel(part) for part in out])


def stroke_features(sequence: SkeletonSequence, handedness: str = "auto",
                    contact: int | None = None, config: FeatureConfig = FeatureConfig()
                    ) -> np.ndarray:
    """The fixed-length feature vector of one stroke (see the module docstring).

    `contact` is a frame position in `sequence` (default: the hitting wrist's peak speed).
    """
    prepared = prepare(sequence, handedness, config)
    return _features(prepared, contact, config)


def mirror_pair(sequence: SkeletonSequence, contact: int | None = None,
                config: FeatureConfig = FeatureConfig()) -> np.ndarray:
    """(2, F) features of the stroke and of its mirror image, both read as right-handed."""
    return np.stack([stroke_features(seq, "right", contact, config)
                     for seq in (sequence, mirror(sequence))])


def stroke_window(sequence: SkeletonSequence, contact: int,
                  config: FeatureConfig = FeatureConfig()) -> tuple[SkeletonSequence, int]:
    """The frames the features of the stroke at `contact` read, with `WINDOW_MARGIN_S` more on
    each side (the filters' edges fall outside), and the contact's position in them."""
    reach_s = max(config.before_contact_s, config.after_contact_s, config.context_s)
    reach = int((reach_s + WINDOW_MARGIN_S) * sequence.fps)
    first = max(0, contact - reach)
    return (sequence.slice_frames(first, min(contact + reach + 1, sequence.n_frames)),
            contact - first)


def stroke_channels(sequence: SkeletonSequence, handedness: str = "auto",
                    contact: int | None = None, config: FeatureConfig = FeatureConfig()
                    ) -> pd.DataFrame:
    """(n_samples, C) time-normalised channels around contact; index = s from contact."""
    prepared = prepare(sequence, handedness, config)
    contact = contact_frame(prepared, config) if contact is None else contact
    return _resampled(frame_channels(prepared), contact, prepared.fps, config)


def pair_matrix(sequences: Iterable[SkeletonSequence], config: FeatureConfig = FeatureConfig(),
                progress: bool = False, contacts: Sequence[int | None] | None = None
                ) -> np.ndarray:
    """(n, 2, F) `mirror_pair` features of many strokes (contacts: frame positions, default
    the wrist's peak speed)."""
    sequences = list(sequences)
    contacts = [None] * len(sequences) if contacts is None else list(contacts)
    rows = [mirror_pair(seq, contact, config=config)
            for seq, contact in tqdm(list(zip(sequences, contacts)), desc="features",
                                     disable=not progress)]
    return np.stack(rows) if rows else np.empty((0, 2, len(feature_names(config))))


# ----- internals -------------------------------------------------------------------------------
def _features(prepared: SkeletonSequence, contact: int | None, config: FeatureConfig
              ) -> np.ndarray:
    contact = contact_frame(prepared, config) if contact is None else contact
    channels = frame_channels(prepared)
    window = _resampled(channels, contact, prepared.fps, config)
    half = int(round(config.context_s * prepared.fps))
    context = channels.iloc[max(0, contact - half):contact + half + 1]
    parts = [window.to_numpy().ravel(), window.agg(list(SUMMARY_STATS)).to_numpy().ravel(),
             shape_descriptors(context)]
    if config.world:
        world = _resampled(world_channels(prepared, config), contact, prepared.fps, config)
        parts += [world.to_numpy().ravel(), world.agg(list(SUMMARY_STATS)).to_numpy().ravel()]
    return np.concatenate(parts)


def _resampled(channels: pd.DataFrame, contact: int, fps: float, config: FeatureConfig
               ) -> pd.DataFrame:
    """Channels linearly interpolated at `n_samples` instants around contact (edges held)."""
    offsets_s = np.linspace(-config.before_contact_s, config.after_contact_s, config.n_samples)
    positions = np.clip(contact + offsets_s * fps, 0, len(channels) - 1)
    frames = np.arange(len(channels))
    resampled = {name: np.interp(positions, frames, channels[name].to_numpy())
                 for name in channels.columns}
    return pd.DataFrame(resampled, index=pd.Index(offsets_s, name="time_from_contact_s"))


def _steps(values: np.ndarray) -> np.ndarray:
    """Per-frame change of a channel (central differences); 0 with too few frames for them."""
    return np.gradient(values) if len(values) >= MIN_GRADIENT_FRAMES else np.zeros_like(values)


def _wrist_velocities(body: np.ndarray, fps: float) -> tuple[np.ndarray, np.ndarray]:
    """(2, T, 2) right and left wrist velocities and (2, T) speeds, torso lengths per clip s
    (0 with fewer than `MIN_GRADIENT_FRAMES` frames)."""
    wrists = np.stack([body[:, JOINT_INDEX[f"{side}_wrist"]] for side in SIDES])
    if body.shape[0] < MIN_GRADIENT_FRAMES:
        return np.zeros_like(wrists), np.zeros(wrists.shape[:2])
    velocity = np.gradient(wrists, 1.0 / fps, axis=1)
    return velocity, np.linalg.norm(velocity, axis=2)
