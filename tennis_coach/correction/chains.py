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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tennis_coach.features import facing_sign
from tennis_coach.kinematics import joint_angles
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
                      min_confidence: float = MIN_CONFIDENCE) -> "StrokeAngles":
        """From a cleaned skeleton already made right-handed (`kinematics.to_right_handed`)."""
        table = joint_angles(prepared)
        facing = facing_sign(prepared)
        angles, valid = [], []
        for channel in CHANNELS:
            column, sign, keypoints = _SOURCES[channel]
            values = table[column].to_numpy(float) * (sign if sign else facing)
            known = np.ones(prepared.n_frames, dtype=bool)
            for name in keypoints:
                index = prepared.joint_names.index(name)
                known &= np.isfinite(prepared.xy[:, index]).all(axis=1)
                known &= prepared.confidence[:, index] >= min_confidence
            angles.append(values)
            valid.append(known & np.isfinite(values))
        return cls(prepared.time_s, np.column_stack(angles), np.column_stack(valid), handedness)

    def channel(self, name: str) -> np.ndarray:
        return self.angle_deg[:, self.channels.index(name)]

    def chain_rad(self, chain: str) -> tuple[np.ndarray, np.ndarray]:
        """(T, 2) signed radians of a chain's (theta1, theta2) and their (T, 2) validity."""
        columns = [self.channels.index(name) for name in CHAINS[chain]]
        return np.radians(self.angle_deg[:, columns]), self.valid[:, columns]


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
