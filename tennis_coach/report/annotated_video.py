"""Annotated MP4: skeleton, player box and the hitting arm's angle values on every frame."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from tennis_coach.files import atomic_path
from tennis_coach.pose.skeleton import DRAWING_EDGES
from tennis_coach.video import iter_frames, probe

if TYPE_CHECKING:
    from tennis_coach.pipeline import PoseOptions, PoseResult

LABELLED_ANGLES = ("shoulder", "elbow", "knee")


def write_annotated_video(clip: Path, result: "PoseResult", boxes_px: np.ndarray,
                          options: "PoseOptions", path: Path) -> Path:
    """Re-read `clip` and draw the cleaned skeleton, box and angle labels; written atomically."""
    info = probe(clip)
    by_frame = {int(f): i for i, f in enumerate(result.cleaned.frame_index)}
    with atomic_path(path) as tmp:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), info.fps,
                                 (info.width, info.height))
        try:
            for frame in iter_frames(clip, options.start_frame, options.end_frame,
                                     max_side_px=10**6):
                i = by_frame.get(frame.index)
                if i is not None:
                    _draw(frame.image, result, i, boxes_px[i] if i < len(boxes_px) else None)
                writer.write(frame.image)
        finally:
            writer.release()
    return path


def _draw(image: np.ndarray, result: "PoseResult", i: int, box: np.ndarray | None) -> None:
    names = result.cleaned.joint_names
    xy = result.cleaned.xy[i]
    thickness = max(1, image.shape[0] // 240)
    for a, b in DRAWING_EDGES:
        p, q = xy[names.index(a)], xy[names.index(b)]
        if np.isfinite(p).all() and np.isfinite(q).all():
            colour = (0, 200, 255) if a.startswith(result.handedness) else (255, 200, 0)
            cv2.line(image, tuple(p.astype(int)), tuple(q.astype(int)), colour, thickness,
                     cv2.LINE_AA)
    if box is not None and np.isfinite(box).all():
        cv2.rectangle(image, tuple(box[:2].astype(int)), tuple(box[2:].astype(int)),
                      (0, 255, 0), thickness)
    row = result.angles.iloc[i]
    for k, joint in enumerate(LABELLED_ANGLES):
        value = row[f"{result.handedness}_{joint}_deg"]
        text = f"{joint} {value:5.0f} deg" if np.isfinite(value) else f"{joint}   -"
        cv2.putText(image, text, (10, 25 + 22 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                    (255, 255, 255), 2, cv2.LINE_AA)
