"""The one bridge between the kinematics angles and the tracking model's signed convention.

`kinematics.joint_angles` gives Sports2D's unsigned degrees (0 = straight). The tracking model
(`tennis_coach.control`) works on two-link chains in signed radians: theta1 is the proximal
segment's angle from the downward axis, theta2 the distal segment's angle relative to the
proximal one. `StrokeAngles.from_skeleton` converts a cleaned, right-handed skeleton once; the
reference library and the correction both read it, and nothing else converts.

Channels (the control convention, in the order of `CHANNELS`):
- `right_hip`, `left_hip`: theta1 of each leg, the thigh from the trunk's downward axis (neck ->
  pelvis), positive. A 2D image angle has no front/back sign, so hip flexion and abduction read
  alike; the chain is strapped to the trunk, so the axis is the trunk's, not the vertical.
- `right_knee`, `left_knee`: theta2 of each leg, the shank relative to the thigh: minus the
  knee flexion (the paper's sign: knee flexion negative).
- `shoulder`: theta1 of the hitting arm, the upper arm from the trunk's downward axis, positive
  (0 = arm along the body, 90 deg = horizontal).
- `elbow`: theta2 of the hitting arm, plus the elbow flexion (the forearm bends forwards).
- `trunk_lean`: the trunk's lean from the vertical towards the hitting side (not a chain joint).
- `shoulder_tilt`: the shoulder line's inclination, positive = hitting shoulder higher.
Side rule: the skeleton is made right-handed first (`kinematics.to_right_handed`), so the hitting
arm is `right_*`; `handedness` remembers the player's real side, and `body_side` names the
real joint for advice ("left knee" of a left-hander is his `right_knee` channel). Facing rule:
lean and tilt are multiplied by `features.facing_sign`, so a stroke filmed from the front and from
behind read alike.
A sample is valid where every keypoint of its angle is known after cleaning with confidence at
least `min_confidence`, and the angle exists (a side-on shoulder line has none).

Two sources of the same channels (`StrokeAngles.source`):
- `world` (the default when the skeleton has the pose model's 3D world landmarks): angles between
  the 3D segments, so they do not depend on where the camera stood (the joints low-passed as
  `kinematics.clean` does the 2D ones, `features.smoothed_world`). Hip and shoulder: the thigh or
  upper arm from the trunk's downward axis (neck -> pelvis); knee and elbow: the flexion between
  the segments; trunk lean: the trunk's lean in the hips' frontal plane (towards the hitting hip
  positive); shoulder tilt: the shoulder line against the horizontal (hitting shoulder higher
  positive). Signs as above, no facing sign needed.
- `image`: the 2D image angles above, for keypoint files without world landmarks.
A reference is built from one source and a stroke is scored against a reference of its own
source (`ReferenceLibrary.for_view`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tennis_coach.features import facing_sign, smoothed_world
from tennis_coach.kinematics import KinematicsConfig, joint_angles
from tennis_coach.pose.sequence import SkeletonSequence

CHAINS: dict[str, tuple[str, str]] = {
    "right_leg": ("right_hip", "right_knee"),
    "left_leg": ("left_hip", "left_knee"),
    "arm": ("shoulder", "elbow"),
}
CHAIN_KIND = {"right_leg": "leg", "left_leg": "leg", "arm": "arm"}
CHANNELS: tuple[str, ...] = ("right_hip", "right_knee", "left_hip", "left_knee", "shoulder",
                             "elbow", "trunk_lean", "shoulder_tilt")
# channel -> (kinematics column, sign into the control convention, keypoints it needs)
_SOURCES: dict[str, tuple[str, float, tuple[str, ...]]] = {
    "right_hip": ("right_hip_deg", 1.0, ("right_hip", "right_knee", "neck", "pelvis")),
    "right_knee": ("right_knee_deg", -1.0, ("right_hip", "right_knee", "right_ankle")),
    "left_hip": ("left_hip_deg", 1.0, ("left_hip", "left_knee", "neck", "pelvis")),
    "left_knee": ("left_knee_deg", -1.0, ("left_hip", "left_knee", "left_ankle")),
    "shoulder": ("right_shoulder_deg", 1.0, ("right_shoulder", "right_elbow", "neck", "pelvis")),
    "elbow": ("right_elbow_deg", 1.0, ("right_shoulder", "right_elbow", "right_wrist")),
    "trunk_lean": ("trunk_inclination_deg", 0.0, ("neck", "pelvis")),
    "shoulder_tilt": ("shoulder_line_deg", 0.0, ("left_shoulder", "right_shoulder")),
}
# (proximal, distal) segments of each chain kind, as keypoint pairs
SEGMENTS = {"leg": (("right_hip", "right_knee"), ("right_knee", "right_ankle")),
            "arm": (("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"))}
LEFT_SEGMENTS = (("left_hip", "left_knee"), ("left_knee", "left_ankle"))
MIN_CONFIDENCE = 0.3
SOURCES = ("world", "image")  # 3D world-landmark angles, 2D image angles
UP = np.array([0.0, -1.0, 0.0])  # BlazePose's world y points down
# Winter's proportions of the standing height H (as in `synth`): trunk (hip to shoulder joints)
# 0.288 H; thigh 0.245, shank 0.246, upper arm 0.186, forearm 0.146 H, here over the trunk.
TRUNK_HEIGHT_FRACTION = 0.288
NOMINAL_SEGMENTS_TORSO = {"leg": (0.245 / 0.288, 0.246 / 0.288),
                          "arm": (0.186 / 0.288, 0.146 / 0.288)}


def body_side(channel: str, handedness: str) -> str:
    """The player's own name of a channel: `right_knee` of a mirrored left-hander is his left."""
    if channel in ("shoulder", "elbow"):
        return f"{handedness} {channel}"
    if channel.startswith(("right_", "left_")):
        side, joint = channel.split("_", 1)
        if handedness == "left":
            side = "left" if side == "right" else "right"
        return f"{side} {joint}"
    return channel.replace("_", " ")


@dataclass(frozen=True)
class StrokeAngles:
    """Signed angles of every channel over time: `angle_deg` (T, C) and `valid` (T, C)."""

    time_s: np.ndarray  # (T,)
    angle_deg: np.ndarray  # (T, C), control convention, degrees
    valid: np.ndarray  # (T, C) bool
    handedness: str  # the player's real hitting side
    source: str = "image"
    channels: tuple[str, ...] = CHANNELS

    def __post_init__(self) -> None:
        shape = (len(self.time_s), len(self.channels))
        if self.angle_deg.shape != shape or self.valid.shape != shape:
            raise ValueError(f"angle_deg and valid must have shape {shape}")

    @classmethod
    def from_skeleton(cls, prepared: SkeletonSequence, handedness: str,
                      min_confidence: float = MIN_CONFIDENCE, source: str = "auto"
                      ) -> "StrokeAngles":
        """From a cleaned skeleton already made right-handed (`kinematics.to_right_handed`);
        `source` "auto": `world` when it has 3D world landmarks, else `image`."""
        if source == "auto":
            source = "image" if prepared.world_xyz is None else "world"
        if source == "world" and prepared.world_xyz is None:
            raise ValueError("3D angles need the skeleton's world landmarks")
        angles = world_angles_deg(prepared) if source == "world" else image_angles_deg(prepared)
        known = _keypoints_known(prepared, min_confidence)
        if source == "world":
            known &= np.isfinite(prepared.world_xyz).all(axis=(1, 2))[:, None]
        return cls(prepared.time_s, angles, known & np.isfinite(angles), handedness, source)

    def channel(self, name: str) -> np.ndarray:
        return self.angle_deg[:, self.channels.index(name)]

    def chain_rad(self, chain: str) -> tuple[np.ndarray, np.ndarray]:
        """(T, 2) signed radians of a chain's (theta1, theta2) and their (T, 2) validity."""
        columns = [self.channels.index(name) for name in CHAINS[chain]]
        return np.radians(self.angle_deg[:, columns]), self.valid[:, columns]


def image_angles_deg(prepared: SkeletonSequence) -> np.ndarray:
    """(T, C) the channels from the 2D image angles, in the control convention."""
    table = joint_angles(prepared)
    facing = facing_sign(prepared)
    return np.column_stack([table[column].to_numpy(float) * (sign if sign else facing)
                            for column, sign, _ in (_SOURCES[c] for c in CHANNELS)])


def world_angles_deg(prepared: SkeletonSequence,
                     kinematics: KinematicsConfig = KinematicsConfig()) -> np.ndarray:
    """(T, C) the channels from the 3D world landmarks, in the body's own planes (see the
    module docstring), in the control convention."""
    world = smoothed_world(prepared.world_xyz, prepared.fps, kinematics)
    names = prepared.joint_names

    def at(name: str) -> np.ndarray:
        return world[:, names.index(name)]

    down = at("pelvis") - at("neck")
    across = at("right_hip") - at("left_hip")
    across = across - np.outer(across @ UP, UP)
    across /= np.maximum(np.linalg.norm(across, axis=1, keepdims=True), 1e-9)
    shoulders = at("right_shoulder") - at("left_shoulder")
    level = np.linalg.norm(shoulders - np.outer(shoulders @ UP, UP), axis=1)
    channels = {
        "right_hip": angle_between_deg(at("right_knee") - at("right_hip"), down),
        "right_knee": -angle_between_deg(at("right_knee") - at("right_hip"),
                                         at("right_ankle") - at("right_knee")),
        "left_hip": angle_between_deg(at("left_knee") - at("left_hip"), down),
        "left_knee": -angle_between_deg(at("left_knee") - at("left_hip"),
                                        at("left_ankle") - at("left_knee")),
        "shoulder": angle_between_deg(at("right_elbow") - at("right_shoulder"), down),
        "elbow": angle_between_deg(at("right_elbow") - at("right_shoulder"),
                                   at("right_wrist") - at("right_elbow")),
        "trunk_lean": np.degrees(np.arctan2((-down * across).sum(axis=1), -down @ UP)),
        "shoulder_tilt": np.degrees(np.arctan2(shoulders @ UP, level)),
    }
    return np.column_stack([channels[c] for c in CHANNELS])


def angle_between_deg(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(T,) unsigned angle between rows of u and v (NaN where one has no length)."""
    norms = np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.where(norms > 0, (u * v).sum(axis=-1) / norms, np.nan)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _keypoints_known(prepared: SkeletonSequence, min_confidence: float) -> np.ndarray:
    """(T, C) every keypoint of each channel known with at least `min_confidence`."""
    columns = []
    for channel in CHANNELS:
        known = np.ones(prepared.n_frames, dtype=bool)
        for name in _SOURCES[channel][2]:
            index = prepared.joint_names.index(name)
            known &= np.isfinite(prepared.xy[:, index]).all(axis=1)
            known &= prepared.confidence[:, index] >= min_confidence
        columns.append(known)
    return np.column_stack(columns)


def segment_lengths_m(prepared: SkeletonSequence, kind: str, left: bool = False,
                      body_height_m: float = 1.75) -> tuple[float, float]:
    """Proximal and distal segment lengths of a chain in metres, scaled from the skeleton.

    Projected lengths shrink when a segment points at the camera, so each is its 90th
    percentile over the frames, in torso lengths (neck to pelvis, 90th percentile), times
    the trunk's length in metres (`TRUNK_HEIGHT_FRACTION` of the standing height); each is kept
    within 0.6-1.4 times its proportion of that height, so a badly seen limb stays plausible.
    """
    pairs = LEFT_SEGMENTS if (left and kind == "leg") else SEGMENTS[kind]
    torso = _p90_length(prepared, "neck", "pelvis")
    torso_m = TRUNK_HEIGHT_FRACTION * body_height_m
    nominal = NOMINAL_SEGMENTS_TORSO[kind]
    lengths = []
    for (a, b), expected in zip(pairs, nominal):
        ratio = _p90_length(prepared, a, b) / torso if torso > 0 else np.nan
        ratio = expected if not np.isfinite(ratio) else float(np.clip(ratio, 0.6 * expected,
                                                                        1.4 * expected))
        lengths.append(ratio * torso_m)
    return lengths[0], lengths[1]


def _p90_length(prepared: SkeletonSequence, a: str, b: str) -> float:
    length = np.linalg.norm(prepared.joint_xy(a) - prepared.joint_xy(b), axis=1)
    finite = length[np.isfinite(length)]
    return float(np.percentile(finite, 90)) if finite.size else float("nan")
