"""Annotated MP4s: the pose command's skeleton, box and angle values on every frame, and the
correction video of `analyze --video`.

Correction video: the student's cleaned skeleton on every frame and, during each scored stroke's
window (contact + `GRID_S`, in real seconds), a ghost of the target posture on the limbs its
advice names: the target angle theta_e drawn on the student's own segment lengths, by rotating
the distal segment(s) about the joint (`GHOST_LIMBS`), with the stroke's label, phase and score.
When the stroke was scored in 3D angles, the image shows their projection: the ghost is the 3D
correction (target minus student, in the joint's unsigned angle) applied to the 2D limb
(`ghost_goals_deg`).
Lean and tilt advice is shown as text only. Channels are those of the right-handed skeleton, so a
left-hander's `right_knee` is his image `left_knee` (`limb_joints`).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from tennis_coach.correction.chains import CHANNELS, body_side
from tennis_coach.correction.warping import CONTACT_INDEX, GRID_S, RATE_HZ
from tennis_coach.correction.scoring import PHASE_WORDS
from tennis_coach.errors import InputError
from tennis_coach.files import atomic_path
from tennis_coach.pose.skeleton import DRAWING_EDGES, MIRROR_PAIRS
from tennis_coach.video import iter_frames, probe

if TYPE_CHECKING:
    from tennis_coach.analysis import AnalysisResult, StrokeResult
    from tennis_coach.pipeline import PoseOptions, PoseResult

LABELLED_ANGLES = ("shoulder", "elbow", "knee")
HITTING_BGR, OTHER_BGR, BOX_COLOUR_BGR = (0, 200, 255), (255, 200, 0), (0, 255, 0)
GHOST_BGR = (255, 0, 255)
TEXT_BGR, TEXT_BOX_BGR = (255, 255, 255), (32, 32, 32)
# channel -> (joint rotated about, reference direction (from, to), moved joints): the channel's
# unsigned angle is the one between the reference direction and pivot -> first moved joint
GHOST_LIMBS: dict[str, tuple[str, tuple[str, str], tuple[str, ...]]] = {
    "right_hip": ("right_hip", ("neck", "pelvis"), ("right_knee", "right_ankle")),
    "right_knee": ("right_knee", ("right_hip", "right_knee"), ("right_ankle",)),
    "left_hip": ("left_hip", ("neck", "pelvis"), ("left_knee", "left_ankle")),
    "left_knee": ("left_knee", ("left_hip", "left_knee"), ("left_ankle",)),
    "shoulder": ("right_shoulder", ("neck", "pelvis"), ("right_elbow", "right_wrist")),
    "elbow": ("right_elbow", ("right_shoulder", "right_elbow"), ("right_wrist",)),
}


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
    draw_skeleton(image, result.cleaned.xy[i], result.cleaned.joint_names, result.handedness)
    if box is not None and np.isfinite(box).all():
        cv2.rectangle(image, tuple(box[:2].astype(int)), tuple(box[2:].astype(int)),
                      BOX_COLOUR_BGR, line_thickness(image))
    row = result.angles.iloc[i]
    for k, joint in enumerate(LABELLED_ANGLES):
        value = row[f"{result.handedness}_{joint}_deg"]
        text = f"{joint} {value:5.0f} deg" if np.isfinite(value) else f"{joint}   -"
        cv2.putText(image, text, (10, 25 + 22 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.6,
                    TEXT_BGR, 2, cv2.LINE_AA)


def line_thickness(image: np.ndarray) -> int:
    return max(1, image.shape[0] // 240)


def draw_skeleton(image: np.ndarray, xy: np.ndarray, names: tuple[str, ...],
                  handedness: str) -> None:
    """One frame's skeleton (J, 2) in pixels: the hitting side orange, the other side blue."""
    thickness = line_thickness(image)
    for a, b in DRAWING_EDGES:
        p, q = xy[names.index(a)], xy[names.index(b)]
        if np.isfinite(p).all() and np.isfinite(q).all():
            colour = HITTING_BGR if a.startswith(handedness) else OTHER_BGR
            cv2.line(image, _px(p), _px(q), colour, thickness, cv2.LINE_AA)


# ----- correction video ------------------------------------------------------------------------
@dataclass(frozen=True)
class StrokeOverlay:
    """What one stroke adds to the frames of its window (source frame numbers, inclusive)."""

    first_frame: int
    last_frame: int
    contact_frame: int
    fps: float  # real-time frames per second of the clip
    title: str
    ghost_channels: tuple[str, ...]  # advised limbs, by priority
    target_deg: np.ndarray | None  # (N, C) on GRID_S; None when the stroke is not scored
    phases: dict[str, tuple[int, int]]  # [start, stop) grid samples
    advice: tuple[tuple[str, str], ...]  # (phase, message)
    status: str  # the score, or why the stroke is not scored
    student_deg: np.ndarray | None = None  # (N, C) on GRID_S, the angles scored
    angle_source: str = "image"  # `chains.SOURCES` of those angles

    @classmethod
    def of(cls, stroke: "StrokeResult", fps: float) -> "StrokeOverlay":
        correction = stroke.correction
        title = f"#{stroke.index + 1} {stroke.label} {stroke.probability:.0%}"
        if correction is None or not correction.scored:
            why = "correction not run" if correction is None else correction.reason
            return cls(stroke.start_frame, stroke.end_frame, stroke.contact_frame, fps, title,
                       (), None, {}, (), f"not scored: {why}")
        advice = correction.assessment.advice
        channels = tuple(dict.fromkeys(a.channel for a in advice if a.channel in GHOST_LIMBS))
        score = correction.assessment.score
        first, last = stroke.contact_frame + GRID_S[[0, -1]] * fps
        return cls(int(np.ceil(first)), int(np.floor(last)), stroke.contact_frame, fps, title,
                   channels, correction.deviation.target_deg, correction.deviation.phases,
                   tuple((a.phase, a.message) for a in advice),
                   f"score {score:.0f}/100" if np.isfinite(score) else "no score",
                   correction.deviation.student_deg, correction.window.angle_source)

    def target_deg_at(self, frame: int, channel: str) -> float:
        """theta_e of a channel at a source frame (NaN where unknown)."""
        return at_time(self.target_deg, (frame - self.contact_frame) / self.fps, channel)

    def student_deg_at(self, frame: int, channel: str) -> float:
        """The student's scored angle of a channel at a source frame (NaN where unknown)."""
        return at_time(self.student_deg, (frame - self.contact_frame) / self.fps, channel)

    def phase_at(self, frame: int) -> str:
        sample = CONTACT_INDEX + round((frame - self.contact_frame) / self.fps * RATE_HZ)
        return next((name for name, (a, b) in self.phases.items() if a <= sample < b), "")

    def lines(self, frame: int, handedness: str) -> list[tuple[str, tuple[int, int, int]]]:
        """Caption lines (text, colour) at a frame."""
        phase = self.phase_at(frame)
        out = [(f"{self.title}   {self.status}", TEXT_BGR)]
        if self.target_deg is None:
            return out
        out.append((f"phase: {PHASE_WORDS.get(phase, phase) or '-'}", TEXT_BGR))
        out += [(message, TEXT_BGR) for p, message in self.advice
                if p == phase or p not in self.phases]  # e.g. whole-stroke advice
        if self.ghost_channels:
            joints = ", ".join(body_side(ch, handedness) for ch in self.ghost_channels)
            out.append((f"magenta: target posture of the {joints}", GHOST_BGR))
        return out


def write_correction_video(clip: str | Path, result: "AnalysisResult", path: str | Path,
                           progress: bool = False) -> Path:
    """The clip with the student's skeleton and the target posture of the advised limbs during
    each scored stroke (see the module docstring); written atomically."""
    from tqdm import tqdm

    if result.skeleton is None:
        raise InputError(clip, "the analysis has no skeleton to draw (run analyze on the clip)")
    info = probe(clip)
    with atomic_path(path) as tmp, tqdm(total=info.n_frames, disable=not progress,
                                        unit="frame", desc="video") as bar:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), info.fps,
                                 (info.width, info.height))
        try:
            for image in correction_frames(clip, result):
                writer.write(image)
                bar.update()
        finally:
            writer.release()
    return Path(path)


def write_browser_video(clip: str | Path, result: "AnalysisResult", path: str | Path) -> Path:
    """The correction video as H.264 (yuv420p, even frame size, fast start) in MP4, which
    browsers play (OpenCV's mp4v does not); one frame per source frame at the clip's rate,
    written atomically with PyAV."""
    import av
    from fractions import Fraction

    if result.skeleton is None:
        raise InputError(clip, "the analysis has no skeleton to draw (run analyze on the clip)")
    info = probe(clip)
    width, height = info.width // 2 * 2, info.height // 2 * 2
    with atomic_path(path) as tmp, av.open(str(tmp), "w", format="mp4",
                                           options={"movflags": "+faststart"}) as container:
        stream = container.add_stream("libx264", rate=Fraction(info.fps).limit_denominator(1001))
        stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
        stream.options = {"preset": "veryfast", "crf": "23"}
        for image in correction_frames(clip, result):
            frame = av.VideoFrame.from_ndarray(image[:height, :width], format="bgr24")
            container.mux(stream.encode(frame))
        container.mux(stream.encode())
    return Path(path)


def correction_frames(clip: str | Path, result: "AnalysisResult") -> Iterator[np.ndarray]:
    """The clip's frames (BGR, full size) with skeleton, ghost limbs and caption drawn."""
    overlays = stroke_overlays(result)
    for frame in iter_frames(clip, max_side_px=10**6):
        draw_correction_frame(frame.image, result, frame.index, overlays)
        yield frame.image


def stroke_overlays(result: "AnalysisResult") -> list[StrokeOverlay]:
    return [StrokeOverlay.of(stroke, result.fps) for stroke in result.strokes]


def draw_correction_frame(image: np.ndarray, result: "AnalysisResult", frame: int,
                          overlays: list[StrokeOverlay]) -> None:
    """Skeleton, ghost limbs and caption of one source frame, drawn in place."""
    skeleton = result.skeleton
    row = int(np.searchsorted(skeleton.frame_index, frame))
    xy = (skeleton.xy[row] if row < skeleton.n_frames and skeleton.frame_index[row] == frame
          else None)
    if xy is not None:
        draw_skeleton(image, xy, skeleton.joint_names, result.handedness)
    inside = [o for o in overlays if o.first_frame <= frame <= o.last_frame]
    if not inside:
        return
    overlay = min(inside, key=lambda o: abs(frame - o.contact_frame))
    if xy is not None:
        goals = ghost_goals_deg(xy, skeleton.joint_names, result.handedness,
                                {ch: overlay.target_deg_at(frame, ch)
                                 for ch in overlay.ghost_channels},
                                {ch: overlay.student_deg_at(frame, ch)
                                 for ch in overlay.ghost_channels}, overlay.angle_source)
        ghost, limbs = ghost_pose(xy, skeleton.joint_names, result.handedness, goals)
        for limb in limbs:
            draw_ghost(image, ghost[limb])
    draw_caption(image, overlay.lines(frame, result.handedness), xy)


def at_time(values_deg: np.ndarray, t_s: float, channel: str) -> float:
    """A channel of (N, C) values on `GRID_S` at `t_s` from contact (NaN where unknown)."""
    return float(np.interp(t_s, GRID_S, values_deg[:, CHANNELS.index(channel)]))


def ghost_goals_deg(xy: np.ndarray, names: tuple[str, ...], handedness: str,
                    targets_deg: dict[str, float], students_deg: dict[str, float],
                    angle_source: str) -> dict[str, float]:
    """Channel -> the unsigned 2D angle its ghost limb is drawn at: the target itself for 2D
    angles; for 3D ones, the limb's 2D angle now plus the 3D correction (|target| - |student|),
    within 0-180 deg."""
    if angle_source != "world":
        return targets_deg
    goals = {}
    for channel, target_deg in targets_deg.items():
        pivot, (a, b), moved = limb_joints(channel, handedness)
        points = xy[[names.index(name) for name in (pivot, a, b, moved[0])]]
        now_deg = _unsigned_deg(points[2] - points[1], points[3] - points[0])
        change_deg = abs(target_deg) - abs(students_deg[channel])
        goals[channel] = float(np.clip(now_deg + change_deg, 0.0, 180.0))
    return goals


def ghost_pose(xy: np.ndarray, names: tuple[str, ...], handedness: str,
               targets_deg: dict[str, float]) -> tuple[np.ndarray, list[list[int]]]:
    """(J, 2) the pose with every channel's limb at its target (each limb turned from the pose
    the previous ones left, so a shoulder and its elbow make one arm), and the joint indices of
    each moved limb (pivot first) to draw."""
    ghost, limbs = xy.copy(), []
    for channel, target_deg in targets_deg.items():
        limb = target_limb_xy(ghost, names, channel, handedness, target_deg)
        if limb is not None:
            pivot, _, moved = limb_joints(channel, handedness)
            index = [names.index(name) for name in (pivot, *moved)]
            ghost[index] = limb
            limbs.append(index)
    return ghost, limbs


def limb_joints(channel: str, handedness: str) -> tuple[str, tuple[str, str], tuple[str, ...]]:
    """The image joints of a channel's ghost: a left-hander's are mirrored (`GHOST_LIMBS`)."""
    pivot, (a, b), moved = GHOST_LIMBS[channel]
    if handedness != "left":
        return pivot, (a, b), moved
    swap = MIRROR_PAIRS.__getitem__
    return swap(pivot), (swap(a), swap(b)), tuple(map(swap, moved))


def target_limb_xy(xy: np.ndarray, names: tuple[str, ...], channel: str, handedness: str,
                   target_deg: float) -> np.ndarray | None:
    """(1 + moved, 2) pivot then moved joints, rotated about the pivot so that the channel's
    unsigned angle is |target_deg|; None where a joint or the target is unknown."""
    pivot, (a, b), moved = limb_joints(channel, handedness)
    points = xy[[names.index(name) for name in (pivot, a, b, *moved)]]
    if not (np.isfinite(points).all() and np.isfinite(target_deg)):
        return None
    centre, axis, limb = points[0], points[2] - points[1], points[3:] - points[0]
    goal_deg = min(abs(target_deg), 180.0)
    now_deg = _unsigned_deg(axis, limb[0])
    if not np.isfinite(now_deg):
        return None
    turns = [_rotated(limb, sign * np.radians(goal_deg - now_deg)) for sign in (1.0, -1.0)]
    best = min(turns, key=lambda turned: abs(_unsigned_deg(axis, turned[0]) - goal_deg))
    return np.vstack([centre, centre + best])


def draw_caption(image: np.ndarray, lines: list[tuple[str, tuple[int, int, int]]],
                 avoid_xy: np.ndarray | None = None) -> None:
    """Light text lines on a dark box, shrunk to fit the frame width, in the corner that covers
    the fewest of the points `avoid_xy` (N, 2) (the skeleton)."""
    height, width = image.shape[:2]
    font, thickness = cv2.FONT_HERSHEY_SIMPLEX, max(1, height // 480)
    scale = max(0.4, height / 900)
    scale *= min(1.0, (width - 24) / _text_width_px(lines, scale, thickness))
    line_px = int(cv2.getTextSize("Ag", font, scale, thickness)[0][1] * 1.9)
    size = (min(width - 9, 16 + _text_width_px(lines, scale, thickness)),
            min(height - 9, 4 + line_px * len(lines)))
    x0, y0 = _free_corner(image.shape, size, avoid_xy)
    cv2.rectangle(image, (x0, y0), (x0 + size[0], y0 + size[1]), TEXT_BOX_BGR, -1)
    for k, (text, colour) in enumerate(lines):
        cv2.putText(image, text, (x0 + 8, y0 + line_px * (k + 1) - line_px // 4), font, scale,
                    colour, thickness, cv2.LINE_AA)


def _free_corner(shape: tuple[int, ...], size: tuple[int, int], avoid_xy: np.ndarray | None
                 ) -> tuple[int, int]:
    """Top-left corner of a box of `size` (w, h) 4 px inside a frame corner: top-left unless
    another corner covers fewer points."""
    height, width = shape[:2]
    corners = [(4, 4), (4, height - 4 - size[1]), (width - 4 - size[0], 4),
               (width - 4 - size[0], height - 4 - size[1])]
    if avoid_xy is None:
        return corners[0]
    points = avoid_xy[np.isfinite(avoid_xy).all(axis=1)]

    def covered(corner: tuple[int, int]) -> int:
        inside = ((points >= corner) & (points <= np.add(corner, size))).all(axis=1)
        return int(inside.sum())

    return min(corners, key=covered)


def _text_width_px(lines: list[tuple[str, tuple[int, int, int]]], scale: float,
                   thickness: int) -> int:
    return max(cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)[0][0]
               for text, _ in lines)


def draw_ghost(image: np.ndarray, limb: np.ndarray) -> None:
    thickness = line_thickness(image) + 1
    for p, q in zip(limb[:-1], limb[1:]):
        cv2.line(image, _px(p), _px(q), GHOST_BGR, thickness, cv2.LINE_AA)
    for p in limb[1:]:
        cv2.circle(image, _px(p), thickness + 1, GHOST_BGR, -1, cv2.LINE_AA)


def _unsigned_deg(u: np.ndarray, v: np.ndarray) -> float:
    norms = float(np.linalg.norm(u) * np.linalg.norm(v))
    if norms == 0:
        return float("nan")
    return float(np.degrees(np.arccos(np.clip(np.dot(u, v) / norms, -1.0, 1.0))))


def _rotated(points: np.ndarray, angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return points @ np.array([[c, s], [-s, c]])


def _px(point: np.ndarray) -> tuple[int, int]:
    return int(round(point[0])), int(round(point[1]))
