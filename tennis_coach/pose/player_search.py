"""Find a small player among other people: moving blobs against a steady court, the person who
plays, and the upscaled crop BlazePose runs on.

Filmed from afar (a camera high behind the baseline, a phone on the back fence), the player is
80-110 px tall among line judges, ball kids and the far player. The search, on copies of the
frames `work_width_px` wide:

1. **Background.** The per-pixel median (CIE Lab) of frames sampled over the clip: the court,
   the stands, and everyone who stays still (line judges, a crouching ball kid).
2. **Blobs.** Per frame, the pixels farther than `diff_threshold` from the background, closed
   vertically (a body's parts join), as boxes; `heat` adds them up over the clip.
3. **The player.** The person who plays moves most over the clip, at one place: among the blobs
   on the chosen half of the picture (`near`: feet below its middle; `far`: above it), the
   start is the one whose box holds the most heat. From there the track goes forwards and
   backwards, each frame taking the blobs where the player was (within `reach` x the player's
   height); when none is there (the player stands still and melts into the background, or is
   hidden), the box stays where the player was, so the search starts there again rather than
   at the largest person in view.
4. **Crop.** A square around the box, kept while the player stays inside it (BlazePose
   tracks between frames), upscaled so that the player is `target_body_px` tall: BlazePose
   works best on a person about 256 px tall; the joints are mapped back to the frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

Box = tuple[float, float, float, float]  # x0, y0, x1, y1 in frame pixels
MAX_PERSON_SIZE = 1.4  # blobs joined into one person: at most this x the player's height
MAX_START_HEIGHT = 0.45  # the player's first blob: at most this share of the picture's height
MAX_MOVING_SHARE = 0.15  # more of the picture than this moved: a cut, a fade, the camera moved


@dataclass(frozen=True)
class SearchConfig:
    work_width_px: int = 320
    diff_threshold: float = 22.0  # Lab distance from the background: a moving person
    min_blob_px: int = 6  # smallest blob (work pixels) kept
    background_frames: int = 48  # frames sampled over the clip for the median background
    reach: float = 0.8  # a blob this far from the player's box (x their height) is someone else
    target_body_px: int = 256  # the player's height in the crop BlazePose sees
    min_player_px: float = 48.0  # the crop is made for a player at least this tall
    crop_margin: float = 0.35  # crop side = player height x (1 + 2 x margin)
    max_upscale: float = 6.0


@dataclass(frozen=True)
class PlayerTrack:
    """The player's box in every frame (frame pixels; NaN before the first sighting), which
    person it is and why."""

    boxes_px: np.ndarray  # (T, 4)
    seen: np.ndarray  # (T,) True where a moving blob was the player's
    height_px: float  # the player's typical height
    reason: str


def to_lab(image_bgr: np.ndarray, width_px: int) -> np.ndarray:
    """A blurred CIE Lab copy `width_px` wide (float32)."""
    height = max(1, round(image_bgr.shape[0] * width_px / image_bgr.shape[1]))
    small = cv2.resize(image_bgr, (width_px, height), interpolation=cv2.INTER_AREA)
    return cv2.cvtColor(cv2.GaussianBlur(small, (3, 3), 0), cv2.COLOR_BGR2LAB).astype(np.float32)


def moving_mask(image_bgr: np.ndarray, background: np.ndarray, config: SearchConfig
                ) -> np.ndarray:
    """Pixels (work resolution) that differ from the background: people who moved."""
    diff = np.linalg.norm(to_lab(image_bgr, config.work_width_px) - background, axis=2)
    mask = (diff > config.diff_threshold).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((2, 2), np.uint8))
    return cv2.morphologyEx(mask, cv2.MORPH_CLOSE, np.ones((5, 3), np.uint8)) > 0


def blobs_of(mask: np.ndarray, min_blob_px: int) -> np.ndarray:
    """(N, 5) boxes x0, y0, x1, y1 and area of the mask's blobs (work pixels); none when most of
    the picture moved."""
    if mask.mean() > MAX_MOVING_SHARE:  # no steady court to tell people from
        return np.zeros((0, 5))
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    rows = [(x, y, x + w, y + h, area) for x, y, w, h, area in stats[1:]
            if area >= min_blob_px]
    return np.array(rows, float).reshape(-1, 5)


def follow_player(blobs: list[np.ndarray], heat: np.ndarray, usable: np.ndarray, side: str,
                  frame_scale: float, config: SearchConfig = SearchConfig()) -> PlayerTrack:
    """The track of the person who plays on `side` ("near" or "far") from each frame's blobs
    (work pixels), the clip's `heat` and the frames that may be used; boxes in frame pixels
    (`frame_scale` frame pixels per work pixel)."""
    start = _start(blobs, heat, usable, side)
    n_frames = len(blobs)
    boxes = np.full((n_frames, 4), np.nan)
    seen = np.zeros(n_frames, bool)
    if start is None:
        return PlayerTrack(boxes, seen, np.nan, f"no moving person on the {side} half")
    frame, first = start
    height = first[3] - first[1]
    for order in (range(frame, n_frames), range(frame - 1, -1, -1)):
        box = first
        for k in order:
            found = _next_box(blobs[k], box, height, config.reach) if usable[k] else None
            if found is not None:
                box, seen[k] = found, True
                if 0.6 * height < found[3] - found[1] < MAX_PERSON_SIZE * height:
                    height = 0.95 * height + 0.05 * (found[3] - found[1])
            boxes[k] = box
    typical = float(np.median(boxes[seen, 3] - boxes[seen, 1])) * frame_scale
    share = seen[usable].mean() if usable.any() else 0.0
    reason = (f"the {side} player: the person on the {side} half of the picture who moves most "
              f"over the clip (seen moving in {share:.0%} of the frames, about "
              f"{typical:.0f} px tall)")
    return PlayerTrack(boxes * frame_scale, seen, typical, reason)


def _start(blobs: list[np.ndarray], heat: np.ndarray, usable: np.ndarray, side: str
           ) -> tuple[int, np.ndarray] | None:
    """(frame, box) of the blob on `side` whose box holds the most heat."""
    middle = heat.shape[0] / 2
    best, best_heat = None, 0.0
    integral = cv2.integral(heat.astype(np.float64))
    for k, frame_blobs in enumerate(blobs):
        if not usable[k]:
            continue
        for x0, y0, x1, y1, _ in frame_blobs:
            if (y1 > middle) != (side == "near") or not 3 <= y1 - y0 <= MAX_START_HEIGHT * \
                    heat.shape[0] or x1 - x0 > y1 - y0:  # a person: taller than wide
                continue
            i0, j0, i1, j1 = int(y0), int(x0), int(y1), int(x1)
            total = integral[i1, j1] - integral[i0, j1] - integral[i1, j0] + integral[i0, j0]
            if total > best_heat:
                best, best_heat = (k, np.array([x0, y0, x1, y1])), total
    return best


def _next_box(frame_blobs: np.ndarray, box: np.ndarray, height: float, reach: float
              ) -> np.ndarray | None:
    """The blobs near the player's last box joined (a body can fall into parts), from the one
    closest to it, while their union stays the size of one person; None when none is there."""
    if not len(frame_blobs):
        return None
    pad = reach * height
    near = ((frame_blobs[:, 2] >= box[0] - pad) & (frame_blobs[:, 0] <= box[2] + pad) &
            (frame_blobs[:, 3] >= box[1] - pad) & (frame_blobs[:, 1] <= box[3] + pad))
    if not near.any():
        return None
    parts = frame_blobs[near, :4]
    centre = np.array([box[0] + box[2], box[1] + box[3]]) / 2
    distance = np.linalg.norm((parts[:, :2] + parts[:, 2:]) / 2 - centre, axis=1)
    union = None
    for part in parts[np.argsort(distance)]:
        joined = part if union is None else np.r_[np.minimum(union[:2], part[:2]),
                                                  np.maximum(union[2:], part[2:])]
        if union is None or max(joined[3] - joined[1], joined[2] - joined[0]) <= \
                MAX_PERSON_SIZE * height:
            union = joined
    return union


class UpscaledCrop:
    """A square crop around the player's box that stays put while the player is inside it,
    and the factor that makes the player `target_body_px` tall in it."""

    def __init__(self, frame_size: tuple[int, int], height_px: float,
                 config: SearchConfig = SearchConfig()):
        self.frame_size = frame_size
        self.height_px = height_px
        self.side_px = height_px * (1 + 2 * config.crop_margin)
        self.upscale = float(np.clip(config.target_body_px / max(height_px, 1.0), 1.0,
                                     config.max_upscale))
        self.crop: tuple[int, int, int, int] | None = None

    def update(self, box: Box) -> tuple[int, int, int, int]:
        """The crop (x0, y0, x1, y1 frame pixels) for this frame's player box."""
        if self.crop is None or not _inside(box, self.crop, 0.06 * self.side_px):
            width, height = self.frame_size
            side = min(max(self.side_px, box[3] - box[1], box[2] - box[0]) * 1.0,
                       min(width, height))
            cx, cy = (box[0] + box[2]) / 2, (box[1] + box[3]) / 2
            x0 = int(np.clip(cx - side / 2, 0, width - side))
            y0 = int(np.clip(cy - side / 2, 0, height - side))
            self.crop = (x0, y0, int(x0 + side), int(y0 + side))
        return self.crop

    def image(self, frame: np.ndarray) -> np.ndarray:
        """The crop of `frame`, upscaled."""
        x0, y0, x1, y1 = self.crop
        part = frame[y0:y1, x0:x1]
        size = (round((x1 - x0) * self.upscale), round((y1 - y0) * self.upscale))
        return cv2.resize(part, size, interpolation=cv2.INTER_CUBIC)

    def to_frame(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) points in the upscaled crop's pixels -> frame pixels (the third column kept)."""
        out = points.copy()
        out[:, :2] = points[:, :2] / self.upscale + np.array(self.crop[:2], float)
        return out


def _inside(box: Box, crop: tuple[int, int, int, int], inner_px: float) -> bool:
    return (box[0] >= crop[0] + inner_px and box[1] >= crop[1] + inner_px and
            box[2] <= crop[2] - inner_px and box[3] <= crop[3] - inner_px)
