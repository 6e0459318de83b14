"""The rendered player of `tennis_coach.synth`: its body proportions, and its drawing on the
rendered court (anti-aliased limbs, trunk, head, shoes and racket, with the figure's coverage
mask)."""

from __future__ import annotations

import cv2
import numpy as np

from tennis_coach.pose.skeleton import JOINT_INDEX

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

# Widths of the drawn segments at their two ends, fractions of standing height.
WIDTHS: dict[str, tuple[float, float]] = {
    "thigh": (0.095, 0.062), "shank": (0.062, 0.038), "shorts": (0.115, 0.1),
    "upper_arm": (0.058, 0.046), "forearm": (0.046, 0.034), "sleeve": (0.072, 0.062),
    "neck": (0.05, 0.045),
}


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


def draw_figure(frame: np.ndarray, xy: np.ndarray, body: float, racket: bool) -> np.ndarray:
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
