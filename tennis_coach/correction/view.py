"""The camera's view of the player in one stroke, from the pose model's 3D world landmarks.

BlazePose's world landmarks (`SkeletonSequence.world_xyz`: metres, x to the image's right, y down,
z away from the camera) give the way the hips face: forward = up x (right hip - left hip), kept
horizontal. Its azimuth is 0 deg when the player faces the camera and +90 deg when the hitting
side (`right_*` of a right-handed sequence) is turned to the camera. The stroke's azimuth is the
circular mean over the frames from `BEFORE_S` before to `AFTER_S` after contact, and its view the
quarter it falls in (`VIEWS`): `front`, `side_hitting` (the hitting side towards the camera),
`behind`, `side_away`. Without world landmarks (keypoint files from other tools) the view is
`unknown`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tennis_coach.correction.warping import AFTER_S, BEFORE_S
from tennis_coach.pose.skeleton import JOINT_INDEX
from tennis_coach.pose.sequence import SkeletonSequence

VIEWS = ("front", "side_hitting", "behind", "side_away")
UNKNOWN = "unknown"
MIN_FRAMES = 3  # frames with both hips in 3D needed for an estimate
UP = np.array([0.0, -1.0, 0.0])  # BlazePose's world y points down


@dataclass(frozen=True)
class ViewEstimate:
    """The view's name, the hips' azimuth to the camera (deg) and the frames it is read from."""

    view: str
    azimuth_deg: float
    frames: int

    def to_dict(self) -> dict[str, object]:
        return {"view": self.view, "azimuth_deg": None if not np.isfinite(self.azimuth_deg)
                else round(self.azimuth_deg, 1), "frames": self.frames}


def hip_azimuth_deg(world_xyz: np.ndarray) -> np.ndarray:
    """(T,) azimuth of the way the hips face: 0 = facing the camera, +90 = right side to it."""
    across = world_xyz[:, JOINT_INDEX["right_hip"]] - world_xyz[:, JOINT_INDEX["left_hip"]]
    forward = np.cross(UP, across)
    return np.degrees(np.arctan2(forward[:, 0], -forward[:, 2]))


def view_of(azimuth_deg: float) -> str:
    """The quarter an azimuth falls in (`VIEWS`), `unknown` for NaN."""
    if not np.isfinite(azimuth_deg):
        return UNKNOWN
    quarter = int(np.floor(((azimuth_deg + 45.0) % 360.0) / 90.0))
    return VIEWS[quarter]


def stroke_view(prepared: SkeletonSequence, contact_frame: float) -> ViewEstimate:
    """The view of the stroke whose contact is at `contact_frame` of a right-handed sequence."""
    if prepared.world_xyz is None:
        return ViewEstimate(UNKNOWN, float("nan"), 0)
    lo = max(int(np.floor(contact_frame - BEFORE_S * prepared.fps)), 0)
    hi = min(int(np.ceil(contact_frame + AFTER_S * prepared.fps)) + 1, prepared.n_frames)
    azimuth = hip_azimuth_deg(prepared.world_xyz[lo:hi])
    known = azimuth[np.isfinite(azimuth)]
    if len(known) < MIN_FRAMES:
        return ViewEstimate(UNKNOWN, float("nan"), int(len(known)))
    angle = np.radians(known)
    mean_deg = float(np.degrees(np.arctan2(np.sin(angle).mean(), np.cos(angle).mean())))
    return ViewEstimate(view_of(mean_deg), mean_deg, int(len(known)))
