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
from tennis_coach.pose.sequence import SkeletonSequence, add_derived_joints
from tennis_coach.pose.skeleton import CANONICAL_JOINTS, JOINT_INDEX

# Segment lengths as fractions of standing height H (Winter, Biomechanics and Motor Control of
# Human Movement, fig. 4.1). The shoulder and hip joint centres sit a little inside the body's
# breadths (biacromial 0.259 H, hips 0.191 H), where pose models put them.
ANKLE_HEIGHT = 0.039
SHANK = 0.246
THIGH = 0.245
TRUNK = 0.288  # hip joints (0.530 H) to shoulder joints (0.818 H)
SHOULDER_WIDTH = 0.245
HIP_WIDTH = 0.125
UPPER_ARM = 0.186
FOREARM = 0.146
HAND = 0.07  # wrist to the front of the fist
HEAD_ABOVE_NECK = 0.117
STANCE_DEG = 10.0  # thighs abducted outwards when the knees are straight
HIP_TURN_RATIO = 0.6  # hip turn as a fraction of the trunk turn
# The player's left face landmarks from the head centre (x towards the player's left, y up).
EYE = (0.019, 0.004)
EAR = (0.047, -0.002)
NOSE = (0.0, -0.011)
# Heel and toe tip from the ankle (x outwards, y up); the feet point outwards and, seen from the
# front, the toes come down towards the camera.
HEEL = (-0.008, -0.027)
TOE = (0.06, -0.05)

# Widths of the drawn segments at their two ends, fractions of standing height.
WIDTHS: dict[str, tuple[float, float]] = {
    "thigh": (0.095, 0.062), "shank": (0.062, 0.038), "shorts": (0.115, 0.1),
    "upper_arm": (0.058, 0.046), "forearm": (0.046, 0.034), "sleeve": (0.072, 0.062),
    "neck": (0.05, 0.045),
}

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

# Colours (BGR).
Color = tuple[int, int, int]
SKIN = (135, 170, 222)
SKIN_SHADE = (105, 135, 190)
HAIR = (30, 40, 60)
SHIRT = (50, 55, 210)
SHORTS = (45, 30, 25)
SHOE = (235, 235, 235)
EYE_WHITE = (245, 245, 245)
IRIS = (50, 35, 25)
LIPS = (70, 60, 170)
RACKET = (40, 40, 40)
COURT = (150, 95, 45)
SURROUND = (85, 125, 70)
BACKDROP = (55, 80, 40)
LINE = (240, 240, 240)

_SHIFT = 4  # cv2 sub-pixel bits
_SCALE = 1 << _SHIFT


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
        masks[t] = _draw_figure(frames[t], truth.xy[t], body, params.racket)
    if left:
        frames = np.ascontiguousarray(frames[:, :, ::-1])
        masks = np.ascontiguousarray(masks[:, :, ::-1])
        truth = mirror(truth)
    angles = joint_angles(truth)
    for name, values in channels.items():
        angles[f"param_{name}"] = values
    return SynthClip(frames, truth, masks, angles, background, params)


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


def render_background(size: tuple[int, int], seed: int = 0) -> np.ndarray:
    """A hard court seen from across the net: backdrop, court with white lines, light texture."""
    width, height = size
    image = np.empty((height, width, 3), dtype=np.uint8)
    horizon = int(0.3 * height)
    image[:horizon] = BACKDROP
    image[horizon:] = SURROUND
    base, far, service = 0.8 * height, horizon + 0.05 * height, horizon + 0.17 * height
    _fill(image, np.array([[0.04 * width, base], [0.96 * width, base], [0.72 * width, far],
                           [0.28 * width, far]]), COURT)
    lines = (((0.04, base), (0.96, base)), ((0.04, base), (0.28, far)), ((0.96, base), (0.72, far)),
             ((0.13, base), (0.34, far)), ((0.87, base), (0.66, far)),
             ((0.3, service), (0.7, service)))
    thickness = max(1, round(0.006 * height))
    for (x0, y0), (x1, y1) in lines:
        cv2.line(image, _pt((x0 * width, y0)), _pt((x1 * width, y1)), LINE, thickness,
                 cv2.LINE_AA, _SHIFT)
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.normal(0, 6, (height, width)).astype(np.float32), (0, 0), 1.5)
    noise += rng.normal(0, 1.5, (height, width)).astype(np.float32)
    return np.clip(image + noise[..., None], 0, 255).astype(np.uint8)


# ----- forward kinematics ----------------------------------------------------------------------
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


# ----- drawing ---------------------------------------------------------------------------------
def _pt(xy: np.ndarray | tuple[float, float]) -> tuple[int, int]:
    """Continuous image coordinates to cv2's fixed-point pixel-centre coordinates."""
    return (round((xy[0] - 0.5) * _SCALE), round((xy[1] - 0.5) * _SCALE))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / max(float(np.linalg.norm(v)), 1e-9)


def _angle_deg(v: np.ndarray) -> float:
    """Direction of an image vector, clockwise from +x as cv2 rotates ellipses."""
    return float(np.degrees(np.arctan2(v[1], v[0])))


def _fill(image: np.ndarray, polygon: np.ndarray, color: Color | int) -> None:
    pts = np.array([_pt(p) for p in polygon], dtype=np.int32)
    cv2.fillPoly(image, [pts], color, cv2.LINE_AA, _SHIFT)


class _Painter:
    """Draws each shape, anti-aliased, on the frame and on the figure's coverage layer.

    Sizes are in standing heights (`body` pixels).
    """

    def __init__(self, frame: np.ndarray, body: float):
        self.frame = frame
        self.layer = np.zeros(frame.shape[:2], dtype=np.uint8)
        self.body = body

    def polygon(self, points: list[np.ndarray], color: Color) -> None:
        for image, c in ((self.frame, color), (self.layer, 255)):
            _fill(image, np.array(points), c)

    def ellipse(self, centre: np.ndarray, axes: tuple[float, float], angle_deg: float,
                color: Color, thickness: float = -1) -> None:
        """A filled ellipse, or its outline when `thickness` > 0."""
        size = (round(axes[0] * self.body * _SCALE), round(axes[1] * self.body * _SCALE))
        width = -1 if thickness < 0 else max(1, round(thickness * self.body))
        for image, c in ((self.frame, color), (self.layer, 255)):
            cv2.ellipse(image, _pt(centre), size, angle_deg, 0, 360, c, width, cv2.LINE_AA,
                        _SHIFT)

    def disc(self, centre: np.ndarray, diameter: float, color: Color) -> None:
        self.ellipse(centre, (diameter / 2, diameter / 2), 0, color)

    def limb(self, start: np.ndarray, end: np.ndarray, widths: tuple[float, float],
             color: Color) -> None:
        """A segment tapering from widths[0] to widths[1], with rounded ends."""
        axis = _unit(end - start)
        normal = np.array([-axis[1], axis[0]]) * self.body / 2
        self.polygon([start + widths[0] * normal, end + widths[1] * normal,
                      end - widths[1] * normal, start - widths[0] * normal], color)
        self.disc(start, widths[0], color)
        self.disc(end, widths[1], color)

    def line(self, start: np.ndarray, end: np.ndarray, thickness: float, color: Color) -> None:
        width = max(1, round(thickness * self.body))
        for image, c in ((self.frame, color), (self.layer, 255)):
            cv2.line(image, _pt(start), _pt(end), c, width, cv2.LINE_AA, _SHIFT)


def _draw_figure(frame: np.ndarray, xy: np.ndarray, body: float, racket: bool) -> np.ndarray:
    """Draw the right-handed figure at joints `xy` (J, 2) on `frame`; returns its mask."""
    paint = _Painter(frame, body)
    p = {name: xy[i] for name, i in JOINT_INDEX.items()}
    up = _unit(p["neck"] - p["pelvis"])
    for side in ("right", "left"):
        hip, knee, ankle = p[f"{side}_hip"], p[f"{side}_knee"], p[f"{side}_ankle"]
        paint.limb(hip, knee, WIDTHS["thigh"], SKIN)
        paint.limb(knee, ankle, WIDTHS["shank"], SKIN)
        paint.polygon(_shoe(ankle, p[f"{side}_heel"], p[f"{side}_foot_index"], body), SHOE)
        paint.limb(hip, hip + 0.45 * (knee - hip), WIDTHS["shorts"], SHORTS)
    _draw_trunk(paint, p, up)
    paint.limb(p["neck"], p["neck"] + 0.08 * body * up, WIDTHS["neck"], SKIN)
    _draw_head(paint, p)
    for side in ("left", "right"):
        shoulder, elbow, wrist = p[f"{side}_shoulder"], p[f"{side}_elbow"], p[f"{side}_wrist"]
        paint.limb(shoulder, elbow, WIDTHS["upper_arm"], SKIN)
        paint.limb(elbow, wrist, WIDTHS["forearm"], SKIN)
        # The point of the elbow sticks out behind the joint as the arm bends.
        inward = _unit(shoulder - elbow) + _unit(wrist - elbow)
        paint.disc(elbow - 0.012 * body * inward, WIDTHS["forearm"][0] - 0.004, SKIN)
        paint.limb(shoulder, shoulder + 0.45 * (elbow - shoulder), WIDTHS["sleeve"], SHIRT)
        hand = p[f"{side}_index"] - wrist
        paint.ellipse(wrist + 0.55 * hand, (0.55 * HAND, 0.024), _angle_deg(hand), SKIN)
    if racket:
        along = _unit(p["right_index"] - p["right_wrist"])
        throat = p["right_index"] + 0.12 * body * along
        paint.line(p["right_index"], throat, 0.012, RACKET)
        paint.ellipse(throat + 0.1 * body * along, (0.11, 0.075), _angle_deg(along), RACKET,
                      thickness=0.01)
    return paint.layer > 0


def _shoe(ankle: np.ndarray, heel: np.ndarray, toe: np.ndarray, body: float) -> list[np.ndarray]:
    """Convex outline of a low shoe below the ankle, around the heel and the toe."""
    out = np.sign(toe[0] - heel[0])
    points = np.array([ankle + body * np.array([-out * 0.018, 0.006]),
                       ankle + body * np.array([out * 0.018, 0.006]),
                       heel + body * np.array([0.0, 0.012]), toe + body * np.array([0.0, 0.008]),
                       toe + body * np.array([-out * 0.01, -0.016]),
                       (ankle + toe) / 2 + body * np.array([0.0, -0.012])])
    return list(cv2.convexHull(points.astype(np.float32)).reshape(-1, 2).astype(float))


def _draw_trunk(paint: _Painter, p: dict[str, np.ndarray], up: np.ndarray) -> None:
    """Shorts (waist to hips) and the shirt around the shoulder and hip joints."""
    b = paint.body
    to_left = _unit(p["left_shoulder"] - p["right_shoulder"])
    hip_half = float(np.linalg.norm(p["left_hip"] - p["right_hip"])) / 2
    pelvis, neck = p["pelvis"], p["neck"]

    def at(origin: np.ndarray, rise: float, side: float) -> np.ndarray:
        return origin + rise * b * up + side * to_left

    paint.polygon([at(pelvis, 0.08, -hip_half - 0.04 * b), at(pelvis, 0.08, hip_half + 0.04 * b),
                   at(pelvis, 0.0, hip_half + 0.05 * b), at(pelvis, -0.04, 0.0),
                   at(pelvis, 0.0, -hip_half - 0.05 * b)], SHORTS)
    outline = []
    for s, shoulder in ((-1, p["right_shoulder"]), (1, p["left_shoulder"])):
        side = [at(neck, 0.03, s * 0.035 * b), at(shoulder, 0.028, s * 0.019 * b),
                at(shoulder, -0.03, s * 0.037 * b), at(shoulder, -0.1, s * 0.025 * b),
                at(pelvis, 0.05, s * (hip_half + 0.045 * b))]
        outline += side if s > 0 else side[::-1]
    paint.polygon(outline, SHIRT)


def _draw_head(paint: _Painter, p: dict[str, np.ndarray]) -> None:
    """Hair, ears, face, eyes, eyebrows, nose and mouth, upright, around the face landmarks."""
    b = paint.body
    centre = (p["right_ear"] + p["left_ear"]) / 2 + b * np.array([0.0, EAR[1]])

    def at(dx: float, dy: float) -> np.ndarray:
        return centre + b * np.array([dx, dy])

    paint.ellipse(at(0.0, -0.012), (0.052, 0.057), 0, HAIR)
    for side in ("right", "left"):
        paint.ellipse(p[f"{side}_ear"], (0.011, 0.017), 0, SKIN_SHADE)
    paint.ellipse(at(0.0, 0.006), (0.046, 0.058), 0, SKIN)
    for side in ("right", "left"):
        eye = p[f"{side}_eye"]
        paint.ellipse(eye, (0.011, 0.006), 0, EYE_WHITE)
        paint.disc(eye, 0.009, IRIS)
        paint.line(eye + b * np.array([-0.011, -0.012]), eye + b * np.array([0.011, -0.012]),
                   0.005, HAIR)
    nose = p["nose"]
    paint.polygon([at(0.0, -0.004), nose + [0.008 * b, 0.0], nose - [0.008 * b, 0.0]], SKIN_SHADE)
    paint.ellipse(at(0.0, 0.033), (0.014, 0.005), 0, LIPS)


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
