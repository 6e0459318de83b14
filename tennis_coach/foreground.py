"""Foreground stage: seeded region growing that separates the player from the background.

Paper section 4 (Figure 12a, "athlete-centred background colour removal"). Per frame, on a copy
downscaled to `work_width_px` (about 160 px wide, so one frame costs a few milliseconds):

1. **Features.** The frame is blurred and converted to CIE Lab. A background model gives each
   pixel's colour distance to the background, `diff`: it starts as the per-pixel median of the
   first frames and then follows a running median (each frame moves every pixel outside the
   player's envelope by at most `background_step` towards its new colour), which costs far less
   than a median over a buffer and converges to the same value on a static scene.
2. **Seeds and envelope.** Once a skeleton exists, points inside the previous frame's body
   are the seeds (`body_seed_points`: a grid over the torso, points along every limb, the head):
   they lie on the player's clothes and skin. The region may only grow inside the *body
   envelope*, the previous skeleton drawn with limbs about a third of a torso length thick and
   widened for the motion between frames, so it cannot leak into a court of similar colour.
   Seeds whose colour is common in the ring just outside the envelope (the background) are
   dropped: they fell beside a moving limb. At
   the start, or after the player was lost, the seeds are the pixels of the largest blob whose
   `diff` (or, without a trusted background, frame-to-frame motion) exceeds `seed_threshold`,
   and the envelope is that blob's box enlarged by `search_margin`.
3. **Growing.** From each seed, the region takes in 8-connected neighbours, as OpenCV's flood
   fill does, while a pixel's colour stays within `colour_tolerance` of its seed's colour (fixed
   range). With a trusted background, envelope pixels that differ from the background by more
   than `grow_threshold` and touch the region join it too (region growing on `diff`). The
   background is not trusted when most pixels away from the player changed (camera motion) or
   when fewer than half the seeds differ from it (the player stood still while it was built).
4. **Mask and box.** Small holes are closed, blobs without a seed dropped; the player's box is
   the box of the mask and of the previous skeleton's joints, in full-frame pixels.

Its job in the pipeline is to crop the player so that the pose model sees a large person.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

Box = tuple[float, float, float, float]  # x0, y0, x1, y1 in full-frame pixels

LIMBS = (("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
         ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"),
         ("left_hip", "left_knee"), ("left_knee", "left_ankle"),
         ("right_hip", "right_knee"), ("right_knee", "right_ankle"))
TORSO = ("left_shoulder", "right_shoulder", "right_hip", "left_hip")
FEET = (("left_ankle", "left_foot_index"), ("left_ankle", "left_heel"),
        ("right_ankle", "right_foot_index"), ("right_ankle", "right_heel"))
RING_SAMPLE_EVERY = 3  # background ring pixels compared with each seed: every third


@dataclass(frozen=True)
class ForegroundConfig:
    work_width_px: int = 160
    colour_tolerance: float = 18.0  # Lab units, per channel, from the seed's colour
    grow_threshold: float = 20.0  # Lab distance from the background that lets a pixel join
    seed_threshold: float = 30.0  # Lab distance (or motion) that makes a pixel a start seed
    background_step: float = 1.0  # running-median step per frame, Lab units
    trust_fraction: float = 0.15  # background distrusted when more changed pixels than this
    search_margin: float = 0.25  # start window around the seed blob, x its size
    limb_width: float = 0.3  # envelope limb thickness, x torso length
    motion_margin: float = 0.08  # envelope widening for motion between frames, x torso length
    min_region_px: int = 30  # smallest region (work pixels) taken as a player


@dataclass(frozen=True)
class ForegroundResult:
    """One frame's result: mask at work resolution, box in full-frame pixels (None if lost)."""

    mask: np.ndarray
    box: Box | None
    scale: float  # full-frame pixels per work pixel
    used_background: bool

    def full_mask(self, width: int, height: int) -> np.ndarray:
        """The mask resized to the full frame."""
        return cv2.resize(self.mask.astype(np.uint8), (width, height),
                          interpolation=cv2.INTER_NEAREST).astype(bool)


class RegionGrower:
    """Stateful per clip: keeps the background buffer and the previous box between frames."""

    def __init__(self, config: ForegroundConfig = ForegroundConfig()):
        self.config = config
        self._background: np.ndarray | None = None
        self._previous_lab: np.ndarray | None = None
        self._previous_box: Box | None = None

    def prime(self, frames: list[np.ndarray]) -> None:
        """Start the background model from a few frames (e.g. the first half second)."""
        if frames:
            self._background = np.median(np.stack([self._to_lab(f)[0] for f in frames]), axis=0)

    def process(self, image: np.ndarray, joints_px: dict[str, np.ndarray] | None = None
                ) -> ForegroundResult:
        """Mask and box of the player in one BGR frame, seeded by the last skeleton's joints
        (canonical names -> (x, y) full-frame pixels) when there is one."""
        lab, scale = self._to_lab(image)
        diff = _distance(lab, self._background) if self._background is not None else None
        trusted = diff is not None and self._background_trusted(diff, scale)
        joints = {k: v / scale for k, v in (joints_px or {}).items()
                  if v[0] == v[0] and v[1] == v[1]}  # skip NaN
        seeds = _inside(body_seed_points(joints), lab.shape)
        if len(seeds) >= 3:
            envelope = body_envelope(joints, lab.shape[:2], self.config.limb_width,
                                     self.config.motion_margin)
            seeds = drop_background_seeds(lab, seeds, envelope, self.config.colour_tolerance)
        else:
            change = diff if trusted else self._motion(lab)
            seeds = (_largest_blob_points(change > self.config.seed_threshold,
                                          self.config.min_region_px)
                     if change is not None else np.zeros((0, 2), int))
            envelope = self._window(seeds, lab.shape[:2])
        if trusted and len(seeds):
            trusted = bool((diff[seeds[:, 1], seeds[:, 0]] > self.config.grow_threshold).mean()
                           >= 0.5)
        mask = grow_region(lab, seeds, self.config.colour_tolerance, allowed=envelope)
        if trusted:
            mask = _hysteresis(mask, (diff > self.config.grow_threshold) & envelope)
        mask = _tidy(mask, seeds, self.config.min_region_px)
        extent = np.array(list(joints.values())).reshape(-1, 2)
        box = _box(mask, seeds, extent, scale) if mask.any() else None
        self._update_state(lab, mask | envelope, box)
        return ForegroundResult(mask, box, scale, trusted)

    # ----- steps ---------------------------------------------------------------------------
    def _to_lab(self, image: np.ndarray) -> tuple[np.ndarray, float]:
        scale = image.shape[1] / self.config.work_width_px
        height = max(1, round(image.shape[0] / scale))
        small = cv2.resize(image, (self.config.work_width_px, height),
                           interpolation=cv2.INTER_LINEAR)
        small = cv2.GaussianBlur(small, (3, 3), 0)
        return cv2.cvtColor(small, cv2.COLOR_BGR2LAB).astype(np.float32), scale

    def _background_trusted(self, diff: np.ndarray, scale: float) -> bool:
        away = np.ones(diff.shape, bool)
        if self._previous_box is not None:
            x0, y0, x1, y1 = (np.array(self._previous_box) / scale).astype(int)
            away[max(y0, 0):y1 + 1, max(x0, 0):x1 + 1] = False
        if not away.any():  # the player fills the frame: nothing to judge the model by
            return False
        return bool((diff[away] > self.config.grow_threshold).mean() < self.config.trust_fraction)

    def _motion(self, lab: np.ndarray) -> np.ndarray | None:
        return None if self._previous_lab is None else _distance(lab, self._previous_lab)

    def _window(self, seeds: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
        """The seeds' box enlarged by `search_margin` times its size."""
        allowed = np.zeros(shape, bool)
        if len(seeds) == 0:
            return allowed
        (x0, y0), (x1, y1) = seeds.min(axis=0), seeds.max(axis=0)
        margin = self.config.search_margin * max(x1 - x0, y1 - y0, 4)
        allowed[max(int(y0 - margin), 0):int(y1 + margin) + 1,
                max(int(x0 - margin), 0):int(x1 + margin) + 1] = True
        return allowed

    def _update_state(self, lab: np.ndarray, player: np.ndarray, box: Box | None) -> None:
        """Remember this frame and move the background towards it, player excluded."""
        self._previous_lab = lab
        self._previous_box = box
        if self._background is None:
            self._background = lab.copy()
            return
        step = np.clip(lab - self._background, -self.config.background_step,
                       self.config.background_step)
        step[cv2.dilate(player.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0] = 0
        self._background += step


def body_seed_points(joints: dict[str, np.ndarray]) -> np.ndarray:
    """(N, 2) points inside the body from named joint positions (x, y).

    A 3 x 3 grid over the torso quadrilateral, points at 1/4, 1/2 and 3/4 of every limb, the
    shoes (ankle to toe and heel), the face and the top of the head: places that stay on clothes,
    skin or hair.
    """
    points = []
    if all(n in joints for n in TORSO):
        ls, rs, rh, lh = (joints[n] for n in TORSO)
        for u in (0.2, 0.5, 0.8):
            top, bottom = ls + u * (rs - ls), lh + u * (rh - lh)
            points += [top + v * (bottom - top) for v in (0.15, 0.5, 0.85)]
    for a, b in LIMBS:
        if a in joints and b in joints:
            points += [joints[a] + u * (joints[b] - joints[a]) for u in (0.25, 0.5, 0.75)]
    for a, b in FEET:
        if a in joints and b in joints:
            points.append((joints[a] + joints[b]) / 2)
    if "nose" in joints:
        points.append(joints["nose"])
        if "left_shoulder" in joints and "right_shoulder" in joints:
            neck = (joints["left_shoulder"] + joints["right_shoulder"]) / 2
            points.append(joints["nose"] + 0.35 * (joints["nose"] - neck))  # hair or cap
    return np.array(points, float).reshape(-1, 2)


def drop_background_seeds(lab: np.ndarray, seeds: np.ndarray, envelope: np.ndarray,
                          tolerance: float, max_share: float = 0.2) -> np.ndarray:
    """Seeds whose colour is not common in the ring just outside the envelope.

    A seed from the previous frame can land on the court beside a moving limb; the ring
    around the envelope is background, so a seed matching many ring pixels is dropped.
    """
    ring = cv2.dilate(envelope.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    ring_colours = lab[ring & ~envelope][::RING_SAMPLE_EVERY]
    if len(seeds) == 0 or len(ring_colours) == 0:
        return seeds
    seed_colours = lab[seeds[:, 1], seeds[:, 0]]
    close = (np.abs(seed_colours[:, None, :] - ring_colours[None, :, :]) <= tolerance).all(axis=2)
    return seeds[close.mean(axis=1) <= max_share]


def body_envelope(joints: dict[str, np.ndarray], shape: tuple[int, int],
                  limb_width: float = 0.3, motion_margin: float = 0.08) -> np.ndarray:
    """Where the body can be: the skeleton drawn thick, widened for motion (work pixels)."""
    envelope = np.zeros(shape, np.uint8)
    torso = _torso_length(joints)
    width = max(2, int(round(limb_width * torso)))
    if all(n in joints for n in TORSO):
        polygon = np.array([joints[n] for n in TORSO]).round().astype(np.int32)
        cv2.fillConvexPoly(envelope, polygon, 1)
    for a, b in LIMBS + FEET + (("left_shoulder", "left_hip"), ("right_shoulder", "right_hip")):
        if a in joints and b in joints:
            cv2.line(envelope, _pixel(joints[a]), _pixel(joints[b]), 1, width)
    if "nose" in joints:
        cv2.circle(envelope, _pixel(joints["nose"]), max(2, int(0.4 * torso)), 1, -1)
    grow = max(1, int(round(motion_margin * torso)))
    return cv2.dilate(envelope, np.ones((2 * grow + 1, 2 * grow + 1), np.uint8)) > 0


def grow_region(lab: np.ndarray, seeds: np.ndarray, tolerance: float,
                allowed: np.ndarray | None = None) -> np.ndarray:
    """Union of flood fills from each seed: 8-connected pixels within `tolerance` of the seed's
    colour (per channel), never entering pixels where `allowed` is False."""
    h, w = lab.shape[:2]
    if len(seeds) == 0:
        return np.zeros((h, w), bool)
    image = lab.astype(np.uint8)  # Lab from an 8-bit image: already within 0..255
    flood = np.zeros((h + 2, w + 2), np.uint8)
    if allowed is not None:
        flood[1:-1, 1:-1] = np.where(allowed, 0, 2)
    flags = 8 | cv2.FLOODFILL_FIXED_RANGE | cv2.FLOODFILL_MASK_ONLY | (1 << 8)
    tol = (tolerance,) * 3
    for x, y in seeds:
        if flood[y + 1, x + 1] == 0:
            cv2.floodFill(image, flood, (int(x), int(y)), 0, tol, tol, flags)
    return flood[1:-1, 1:-1] == 1


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two boolean masks (1.0 when both are empty)."""
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 1.0


def _distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per-pixel Euclidean distance between two Lab images."""
    d = a - b
    return np.sqrt(np.einsum("ijk,ijk->ij", d, d))


def _pixel(point: np.ndarray) -> tuple[int, int]:
    return int(round(point[0])), int(round(point[1]))


def _torso_length(joints: dict[str, np.ndarray]) -> float:
    if all(n in joints for n in TORSO):
        neck = (joints["left_shoulder"] + joints["right_shoulder"]) / 2
        pelvis = (joints["left_hip"] + joints["right_hip"]) / 2
        return float(np.linalg.norm(neck - pelvis))
    pts = np.array(list(joints.values())).reshape(-1, 2)
    return float(np.ptp(pts[:, 1]) / 3) if len(pts) else 0.0


def _inside(points: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Integer pixels of the points that fall inside the image."""
    pts = points.round().astype(int)
    ok = (pts[:, 0] >= 0) & (pts[:, 0] < shape[1]) & (pts[:, 1] >= 0) & (pts[:, 1] < shape[0])
    return pts[ok]


def _hysteresis(mask: np.ndarray, weak: np.ndarray) -> np.ndarray:
    """Add the blobs of `weak` that touch the grown region."""
    n, labels = cv2.connectedComponents((mask | weak).astype(np.uint8), connectivity=8)
    keep = np.zeros(n, bool)
    keep[labels[mask]] = True
    keep[0] = False
    return keep[labels]


def _tidy(mask: np.ndarray, seeds: np.ndarray, min_region_px: int) -> np.ndarray:
    """Close small holes and keep only blobs that contain a seed."""
    if not mask.any():
        return mask
    closed = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(closed, connectivity=8)
    keep = np.zeros(n, bool)
    if len(seeds):
        keep[labels[seeds[:, 1], seeds[:, 0]]] = True
    keep &= stats[:, cv2.CC_STAT_AREA] >= min_region_px
    keep[0] = False
    return keep[labels]


def _box(mask: np.ndarray, seeds: np.ndarray, extent: np.ndarray, scale: float) -> Box:
    """Box of the mask, the seeds and the extent points (work pixels), in full-frame pixels."""
    ys, xs = np.nonzero(mask)
    points = np.concatenate([np.stack([xs, ys], axis=1), seeds, extent]) * scale
    (x0, y0), (x1, y1) = points.min(axis=0), points.max(axis=0) + scale
    height, width = mask.shape[0] * scale, mask.shape[1] * scale
    return float(max(x0, 0)), float(max(y0, 0)), float(min(x1, width)), float(min(y1, height))


def _largest_blob_points(binary: np.ndarray, min_region_px: int, max_points: int = 40
                         ) -> np.ndarray:
    """Up to `max_points` pixels (x, y) spread over the largest blob of a binary image."""
    opened = cv2.morphologyEx(binary.astype(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(opened, connectivity=8)
    if n <= 1:
        return np.zeros((0, 2), int)
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[largest, cv2.CC_STAT_AREA] < min_region_px:
        return np.zeros((0, 2), int)
    ys, xs = np.nonzero(labels == largest)
    pick = np.linspace(0, xs.size - 1, min(max_points, xs.size)).astype(int)
    return np.stack([xs[pick], ys[pick]], axis=1)
