"""Rendered test clips: a mannequin playing a forehand, with its exact ground truth.

Real footage cannot be committed, so the project renders its own. `render_stroke` draws a simple
figure seen from the front (head with a face, neck, shirt, shorts, tapered skin-coloured limbs,
shoes, optionally a racket) on a hard court, performing a forehand given by joint-angle
trajectories, and returns the frames with their truth: the 2D joints, the binary mask of the
figure and the joint angles. `write_clip` saves it all next to an MP4.

Geometry. The figure lies in the image plane, so its 2D joint angles are the parametric ones.
Segment lengths are fractions of the standing height (anthropometric proportions); the joints
follow by forward kinematics from the pelvis, placed so that the feet stay on the ground as the
knees bend. The trunk (hip) turn is approximated by foreshortening the shoulder (hip) line by
cos(turn). Joints are in continuous pixel coordinates, pixel (i, j) covering [i, i + 1) x
[j, j + 1) (MediaPipe's `x * width`); the figure has every canonical joint, all confidences are 1.
The mask is every pixel a shape of the figure (racket included) touches, anti-aliased edges too.

Parametric trajectories, in degrees (the `param_*` columns of `SynthClip.angles`), from a
keyframed stroke (ready, backswing, contact, follow-through, ready) repeating every `period_s`:
- `param_hitting_shoulder_deg`: upper arm from the trunk's downward axis; positive = abducted,
  negative = across the body. The hitting side's `<side>_shoulder_deg` is its absolute value.
- `param_hitting_elbow_deg`: forearm from the upper arm's direction; positive = turned further
  outwards, negative = towards the body. `<side>_elbow_deg` is its absolute value.
- `param_other_shoulder_deg`, `param_other_elbow_deg`: the same for the other arm.
- `param_knee_deg`: flexion of both knees (0 = straight), equal to `<side>_knee_deg`.
- `param_trunk_turn_deg`, `param_hip_turn_deg`: axial turn of shoulders and hips (+ = backswing).
- `param_trunk_lean_deg`: lateral lean towards the non-hitting side; `trunk_inclination_deg` of a
  right-hander, minus it for a left-hander.
A left-handed clip is the right-handed clip rendered at the mirrored position and flipped left to
right, so its truth is `kinematics.mirror` of that right-handed truth.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from scipy.interpolate import PchipInterpolator

from tennis_coach.kinematics import joint_angles, mirror
from tennis_coach.files import atomic_path, write_atomic
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.pose.skeleton import CANONICAL_JOINTS, JOINT_INDEX, add_derived_joints
from tennis_coach.synth_figure import (ANKLE_HEIGHT, EAR, EYE, FOREARM, HAND, HEAD_ABOVE_NECK,
                                       HEEL, HIP_TURN_RATIO, HIP_WIDTH, NOSE, SHANK,
                                       SHOULDER_WIDTH, STANCE_DEG, THIGH, TOE, TRUNK, UPPER_ARM,
                                       draw_figure, render_background)

# Keyframes of one stroke: ready, start of backswing, end of backswing, racket drop, contact,
# follow-through, finish, back to ready, ready. The figure is right-handed here.
PHASES = (0.0, 0.15, 0.45, 0.52, 0.58, 0.68, 0.78, 0.92, 1.0)
SWING_KEYFRAMES: dict[str, tuple[float, ...]] = {
    "trunk_turn_deg": (0, 0, 45, 35, 0, -30, -40, 0, 0),
    "trunk_lean_deg": (0, 0, 5, 4, 0, -4, -6, 0, 0),
    "hitting_shoulder_deg": (20, 20, 80, 70, 65, -20, -45, 20, 20),
    "hitting_elbow_deg": (-80, -80, 100, 60, 8, -100, -110, -80, -80),
    "other_shoulder_deg": (20, 20, 70, 60, 45, 25, 20, 20, 20),
    "other_elbow_deg": (-80, -80, -15, -30, -60, -100, -100, -80, -80),
}
KNEE_KEYFRAMES: tuple[float, ...] = (25, 25, 45, 40, 25, 15, 15, 25, 25)



@dataclass(frozen=True)
class StrokeParams:
    """What to render: clip length, frame size, figure placement and the stroke's amplitudes."""

    duration_s: float = 2.0
    fps: float = 30.0
    size: tuple[int, int] = (640, 480)  # (width, height); height > width for portrait
    figure_height: float = 0.7  # standing height as a fraction of the frame height
    position: tuple[float, float] = (0.5, 0.5)  # centre of the standing figure, frame fractions
    handedness: str = "right"
    swing_scale: float = 1.0  # scales the swing (trunk, arms) about the ready pose, <= 1.4
    knee_scale: float = 1.0  # scales the knee flexion
    period_s: float = 2.0  # the stroke repeats with this period
    racket: bool = True
    seed: int = 0  # background texture

    def __post_init__(self) -> None:
        if self.handedness not in ("right", "left"):
            raise ValueError(f"handedness must be 'right' or 'left', got {self.handedness!r}")
        if min(self.duration_s, self.fps, self.period_s, *self.size) <= 0:
            raise ValueError("duration_s, fps, period_s and size must be positive")
        if not 0 < self.figure_height <= 1:
            raise ValueError(f"figure_height must be in (0, 1], got {self.figure_height}")
        if not (0 <= self.swing_scale <= 1.4 and 0 <= self.knee_scale <= 2):
            raise ValueError("swing_scale must be in [0, 1.4] and knee_scale in [0, 2]")

    @property
    def n_frames(self) -> int:
        return max(1, round(self.duration_s * self.fps))


@dataclass(frozen=True)
class SynthClip:
    """Rendered frames (T, H, W, 3) BGR uint8 and their truth: joints, masks (T, H, W), angles."""

    frames: np.ndarray
    truth: SkeletonSequence
    masks: np.ndarray
    angles: pd.DataFrame
    background: np.ndarray  # (H, W, 3) the frame without the figure
    params: StrokeParams


def stroke_channels(params: StrokeParams, time_s: np.ndarray) -> dict[str, np.ndarray]:
    """Parametric angle trajectories (degrees) of a right-handed player at the given times."""
    phase = (np.asarray(time_s, dtype=float) / params.period_s) % 1.0
    channels = {}
    for name, values in SWING_KEYFRAMES.items():
        curve = PchipInterpolator(PHASES, values)(phase)
        channels[name] = values[0] + params.swing_scale * (curve - values[0])
    channels["hip_turn_deg"] = HIP_TURN_RATIO * channels["trunk_turn_deg"]
    channels["knee_deg"] = params.knee_scale * PchipInterpolator(PHASES, KNEE_KEYFRAMES)(phase)
    return channels


def render_stroke(params: StrokeParams = StrokeParams()) -> SynthClip:
    """Render the clip in memory."""
    width, height = params.size
    time_s = np.arange(params.n_frames) / params.fps
    channels = stroke_channels(params, time_s)
    body = params.figure_height * height
    left = params.handedness == "left"
    truth = _right_handed_truth(params, channels, mirrored_position=left)
    background = render_background(params.size, params.seed)
    stage = np.ascontiguousarray(background[:, ::-1]) if left else background
    frames = np.empty((params.n_frames, height, width, 3), dtype=np.uint8)
    masks = np.empty((params.n_frames, height, width), dtype=bool)
    for t in range(params.n_frames):
        frames[t] = stage
        masks[t] = draw_figure(frames[t], truth.xy[t], body, params.racket)
    if left:
        frames = np.ascontiguousarray(frames[:, :, ::-1])
        masks = np.ascontiguousarray(masks[:, :, ::-1])
        truth = mirror(truth)
    angles = joint_angles(truth)
    for name, values in channels.items():
        angles[f"param_{name}"] = values
    return SynthClip(frames, truth, masks, angles, background, params)


def stroke_truth(params: StrokeParams = StrokeParams()) -> SkeletonSequence:
    """The joints `render_stroke` draws, without drawing a frame (a keypoint-file clip)."""
    channels = stroke_channels(params, np.arange(params.n_frames) / params.fps)
    left = params.handedness == "left"
    truth = _right_handed_truth(params, channels, mirrored_position=left)
    return mirror(truth) if left else truth


def _right_handed_truth(params: StrokeParams, channels: dict[str, np.ndarray],
                        mirrored_position: bool) -> SkeletonSequence:
    """The right-handed figure's joints in the image, at `position` or its mirror image."""
    width, height = params.size
    body = params.figure_height * height
    centre_x = params.position[0] * width
    origin = np.array([width - centre_x if mirrored_position else centre_x,
                       params.position[1] * height + body / 2])  # on the ground below the pelvis
    xy = origin + _body_joints(channels, body) * np.array([1.0, -1.0])
    points = np.concatenate([xy, np.ones(xy.shape[:2] + (1,))], axis=2)
    return SkeletonSequence(points=add_derived_joints(points), fps=params.fps,
                            image_size=(width, height), source="tennis_coach.synth")


def write_clip(clip: SynthClip, path: str | Path) -> dict[str, Path]:
    """Write `<stem>.mp4`, `.truth.json`, `.mask.npz` and `.angles.csv`, each atomically."""
    path = Path(path)
    stem = path.with_suffix("") if path.suffix.lower() == ".mp4" else path
    paths = {kind: stem.with_name(stem.name + suffix) for kind, suffix in
             (("video", ".mp4"), ("truth", ".truth.json"), ("mask", ".mask.npz"),
              ("angles", ".angles.csv"))}
    _write_video(clip.frames, clip.truth.fps, paths["video"])
    clip.truth.save(paths["truth"])
    buffer = io.BytesIO()
    np.savez_compressed(buffer, mask=clip.masks)
    write_atomic(paths["mask"], buffer.getvalue())
    write_atomic(paths["angles"], clip.angles.to_csv(index=False, float_format="%.6g"))
    return paths


def _dir(theta_deg: np.ndarray) -> np.ndarray:
    """(T, 2) unit vectors at theta counter-clockwise from straight down (y up)."""
    theta = np.radians(theta_deg)
    return np.stack([np.sin(theta), -np.cos(theta)], axis=-1)


def _body_joints(ch: dict[str, np.ndarray], body: float) -> np.ndarray:
    """(T, J, 2) joints of the right-handed figure, y up, origin on the ground below the pelvis.

    The player faces the camera, so its right side is on the image's left (negative x). `neck`
    and `pelvis` are left NaN for `add_derived_joints`.
    """
    knee = ch["knee_deg"]
    thigh_tilt, shank_tilt = STANCE_DEG + knee / 2, STANCE_DEG - knee / 2
    pelvis_height = body * (ANKLE_HEIGHT + THIGH * np.cos(np.radians(thigh_tilt))
                            + SHANK * np.cos(np.radians(shank_tilt)))
    pelvis = np.stack([np.zeros_like(knee), pelvis_height], axis=-1)
    lean = ch["trunk_lean_deg"]
    up, across = -_dir(-lean), _dir(90 - lean)  # trunk axis, and towards the player's left
    neck = pelvis + TRUNK * body * up
    head = neck + HEAD_ABOVE_NECK * body * up
    shoulder_half = SHOULDER_WIDTH * body / 2 * np.cos(np.radians(ch["trunk_turn_deg"]))
    hip_half = HIP_WIDTH * body / 2 * np.cos(np.radians(ch["hip_turn_deg"]))
    joints: dict[str, np.ndarray] = {"nose": head + body * np.array(NOSE)}
    for side, out in (("right", -1.0), ("left", 1.0)):
        arm = "hitting" if side == "right" else "other"
        upper = ch[f"{arm}_shoulder_deg"]
        forearm = upper + ch[f"{arm}_elbow_deg"]
        shoulder = neck + out * shoulder_half[:, None] * across
        elbow = shoulder + UPPER_ARM * body * _dir(-lean + out * upper)
        wrist = elbow + FOREARM * body * _dir(-lean + out * forearm)
        hip = pelvis + out * hip_half[:, None] * np.array([1.0, 0.0])
        knee_xy = hip + THIGH * body * _dir(out * thigh_tilt)
        ankle = knee_xy + SHANK * body * _dir(out * shank_tilt)
        joints |= {
            f"{side}_shoulder": shoulder, f"{side}_elbow": elbow, f"{side}_wrist": wrist,
            f"{side}_index": wrist + HAND * body * _dir(-lean + out * forearm),
            f"{side}_hip": hip, f"{side}_knee": knee_xy, f"{side}_ankle": ankle,
            f"{side}_heel": ankle + body * np.array([out * HEEL[0], HEEL[1]]),
            f"{side}_foot_index": ankle + body * np.array([out * TOE[0], TOE[1]]),
            f"{side}_eye": head + body * np.array([out * EYE[0], EYE[1]]),
            f"{side}_ear": head + body * np.array([out * EAR[0], EAR[1]]),
        }
    xy = np.full((len(knee), len(CANONICAL_JOINTS), 2), np.nan)
    for name, track in joints.items():
        xy[:, JOINT_INDEX[name]] = track
    return xy


def _write_video(frames: np.ndarray, fps: float, path: Path) -> None:
    """MP4 (mp4v), written atomically."""
    with atomic_path(path) as tmp:
        height, width = frames.shape[1:3]
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
        if not writer.isOpened():
            raise OSError(f"OpenCV cannot write an mp4v video to {path}")
        for frame in frames:
            writer.write(frame)
        writer.release()
