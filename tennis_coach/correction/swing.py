"""Which way the hitting hand crosses the body at contact, from the pose model's 3D landmarks.

A forehand (and a forehand volley, a serve, a smash) swings the hitting hand from its own side
towards the other (right to left for a right-hander); a backhand (and a slice, a backhand volley)
from the other side towards the hitting side. In the hips' frame (`features.hip_frame`: across
towards the right hip, in torso lengths) the hitting wrist's across velocity, averaged over
`HALF_WINDOW_S` either side of contact, tells them apart: `forehand` below
-`MIN_SPEED_TORSO_PER_S`, `backhand` above it, "" between or without 3D landmarks. On the strokes7
tuning clips (n = 1..20, 140 strokes) the sign alone is right for 84 % of strokes (95 % of
forehands and backhands, 70-80 % of slices and volleys); beyond 1.5 torso lengths per s (81 of
the 140) for 97.5 %, which set the threshold. The class fallback of `correct` uses it to drop the
likely classes of the other side (`same_side`).
"""

from __future__ import annotations

import numpy as np

from tennis_coach.features import hip_frame, smoothed_world
from tennis_coach.kinematics import KinematicsConfig
from tennis_coach.pose.sequence import SkeletonSequence

HALF_WINDOW_S = 0.1  # 3 frames at 30 fps
MIN_SPEED_TORSO_PER_S = 1.5
# the strokes7 classes by the side their swing crosses from (other classes: unknown)
SWING_SIDE = {"forehand": "forehand", "f_volley": "forehand", "serve": "forehand",
              "smash": "forehand", "backhand": "backhand", "b_slice": "backhand",
              "b_volley": "backhand"}


def across_speed(prepared: SkeletonSequence, contact_frame: float) -> float:
    """The hitting wrist's across velocity at contact, torso lengths per s (NaN without 3D)."""
    if prepared.world_xyz is None or prepared.n_frames < 2:
        return float("nan")
    body = hip_frame(smoothed_world(prepared.world_xyz, prepared.fps, KinematicsConfig()))
    across = body[:, prepared.joint_names.index("right_wrist"), 0]
    velocity = np.gradient(across) * prepared.fps
    centre, half = int(round(contact_frame)), max(int(round(HALF_WINDOW_S * prepared.fps)), 1)
    part = velocity[max(centre - half, 0):centre + half + 1]
    part = part[np.isfinite(part)]
    return float(np.mean(part)) if part.size else float("nan")


def swing_side(prepared: SkeletonSequence, contact_frame: float) -> str:
    """`forehand`, `backhand`, or "" (too slow across, or no 3D landmarks): see the docstring."""
    speed = across_speed(prepared, contact_frame)
    if not np.isfinite(speed) or abs(speed) < MIN_SPEED_TORSO_PER_S:
        return ""
    return "backhand" if speed > 0 else "forehand"


def same_side(candidates: list[str], probabilities: dict[str, float], side: str) -> list[str]:
    """The likely classes whose swing crosses from `side`, topped up to two with the likeliest
    other classes of that side; the candidates unchanged when the side is unknown or none of
    them is of it (the stroke model then outweighs the cue)."""
    if not side or not any(SWING_SIDE.get(name) == side for name in candidates):
        return candidates
    keep = [name for name in candidates if SWING_SIDE.get(name, side) == side]
    others = sorted((name for name in probabilities if name not in keep
                     and SWING_SIDE.get(name) == side), key=lambda n: (-probabilities[n], n))
    return keep + others[:max(0, 2 - len(keep))]
