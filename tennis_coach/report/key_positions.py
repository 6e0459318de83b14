"""The report's key positions: the student at ready, end of backswing, contact and finish.

For each key position of a scored stroke (`correction.key_positions`): a thumbnail of the
student's frame read from the clip (a keypoint file: a white canvas), cropped to the player,
with the skeleton and, in magenta, the target posture (theta_e) of the legs and the hitting arm
drawn on the student's own segments (for 3D angles: the 3D correction applied to the 2D
limb); under it the metrics with the student's value, the experts' 10th-90th percentile range
(same class, and same view where the library has it) and a green / amber / red mark.
"""

from __future__ import annotations

import base64
from html import escape
from typing import TYPE_CHECKING

import cv2
import numpy as np

from tennis_coach.errors import InputError
from tennis_coach.report.annotated_video import (GHOST_LIMBS, at_time, draw_ghost, draw_skeleton,
                                                 ghost_goals_deg, ghost_pose)
from tennis_coach.video import iter_frames, probe

if TYPE_CHECKING:
    from tennis_coach.analysis import AnalysisResult, StrokeResult

THUMB_HEIGHT_PX = 220
CROP_MARGIN = 0.2  # of the player's box, each side
MARK_COLOURS = {"green": "#2e9d4a", "amber": "#e0a100", "red": "#d0342c", "unknown": "#9aa5b1"}
POSITION_WORDS = {"ready": "ready", "end_of_backswing": "end of backswing",
                  "contact": "contact", "finish": "finish"}


def key_positions_html(result: "AnalysisResult", stroke: "StrokeResult") -> str:
    """The key-position section of one scored stroke (empty without key positions)."""
    correction = stroke.correction
    if correction is None or not correction.key_positions:
        return ""
    thumbnails = key_position_thumbnails(result, stroke)
    cards = []
    for key in correction.key_positions:
        png = thumbnails.get(key.position)
        image = (f'<img alt="{escape(key.position)}" src="data:image/png;base64,'
                 f'{base64.b64encode(png).decode()}">' if png else
                 '<p class="muted">outside the clip</p>')
        rows = "".join(
            f'<tr><td><span class="swatch" style="background:{MARK_COLOURS[m.mark]}" '
            f'title="{escape(m.mark)}"></span>{escape(m.label)}</td>'
            f'<td class="num">{_deg(m.value_deg)}</td>'
            f'<td class="num">{_range(m.expert_p10_deg, m.expert_p90_deg)}</td></tr>'
            for m in key.metrics)
        cards.append(f'<div class="keypos"><h4>{escape(POSITION_WORDS[key.position])} '
                     f'<span class="muted">({key.time_s:+.2f} s)</span></h4>{image}'
                     f'<table><tr><th>metric</th><th>you</th><th>experts 10-90 %</th></tr>'
                     f'{rows}</table></div>')
    return ("<h3>Key positions</h3>\n<p class=\"muted\">magenta: the target posture; "
            "green: inside the experts' range, amber: near it, red: far outside</p>\n"
            '<div class="keypositions">' + "".join(cards) + "</div>")


def key_position_thumbnails(result: "AnalysisResult", stroke: "StrokeResult"
                            ) -> dict[str, bytes]:
    """Position -> PNG of the student's frame there, cropped, with skeleton and target."""
    skeleton = result.skeleton
    correction = stroke.correction
    if skeleton is None or correction is None or correction.deviation is None:
        return {}
    wanted = {k.frame for k in correction.key_positions if k.frame is not None}
    images = _frames(result.source, wanted)
    out = {}
    for key in correction.key_positions:
        if key.frame is None:
            continue
        row = int(np.searchsorted(skeleton.frame_index, key.frame))
        if row >= skeleton.n_frames or skeleton.frame_index[row] != key.frame:
            continue
        xy = skeleton.xy[row]
        if not np.isfinite(xy).any():
            continue
        image = images.get(key.frame)
        if image is None:
            image = _canvas(xy)
        dev = correction.deviation
        goals = ghost_goals_deg(
            xy, skeleton.joint_names, result.handedness,
            {ch: at_time(dev.target_deg, key.time_s, ch) for ch in GHOST_LIMBS},
            {ch: at_time(dev.student_deg, key.time_s, ch) for ch in GHOST_LIMBS},
            correction.window.angle_source)
        draw_skeleton(image, xy, skeleton.joint_names, result.handedness)
        ghost, limbs = ghost_pose(xy, skeleton.joint_names, result.handedness, goals)
        for limb in limbs:
            draw_ghost(image, ghost[limb])
        out[key.position] = _png(_crop(image, np.vstack([xy, ghost])))
    return out


def _frames(source: str, wanted: set[int]) -> dict[int, np.ndarray]:
    """The decoded frames of `wanted` numbers of a video ({} for a keypoint file)."""
    if not wanted:
        return {}
    try:
        probe(source)
    except InputError:  # a keypoint file, or a video no longer there: draw on a canvas
        return {}
    found = {}
    for frame in iter_frames(source, min(wanted), max(wanted) + 1, max_side_px=10**6):
        if frame.index in wanted:
            found[frame.index] = frame.image.copy()
    return found


def _canvas(xy: np.ndarray) -> np.ndarray:
    """A white image that holds every known point."""
    known = xy[np.isfinite(xy).all(axis=1)]
    width, height = (np.max(known, axis=0) * 1.2 + 20).astype(int)
    return np.full((max(height, 50), max(width, 50), 3), 255, np.uint8)


def _crop(image: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """The player's box with `CROP_MARGIN`, scaled to `THUMB_HEIGHT_PX` high."""
    known = xy[np.isfinite(xy).all(axis=1)]
    low, high = known.min(axis=0), known.max(axis=0)
    margin = CROP_MARGIN * (high - low).max()
    x0, y0 = np.maximum(low - margin, 0).astype(int)
    x1, y1 = np.minimum(high + margin, (image.shape[1], image.shape[0])).astype(int)
    crop = image[y0:max(y1, y0 + 2), x0:max(x1, x0 + 2)]
    scale = THUMB_HEIGHT_PX / crop.shape[0]
    return cv2.resize(crop, (max(1, round(crop.shape[1] * scale)), THUMB_HEIGHT_PX),
                      interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)


def _png(image: np.ndarray) -> bytes:
    ok, data = cv2.imencode(".png", image)
    return data.tobytes() if ok else b""


def _deg(value: float | None) -> str:
    return "-" if value is None else f"{value:.0f}"


def _range(low: float | None, high: float | None) -> str:
    return "-" if low is None or high is None else f"{low:.0f} to {high:.0f}"
