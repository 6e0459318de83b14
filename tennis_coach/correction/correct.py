"""One stroke through the correction: view, window, alignment, reachable target, deviation, scores.

The angles are the 3D ones when the skeleton has world landmarks and the library a 3D reference
of the class (`ReferenceLibrary.angle_source`), else the 2D ones; a 2D reference is the class's
reference of the stroke's camera view when the library has one (`ReferenceLibrary.for_view`),
else the pooled one. When the stroke model is unsure of the class
(`classify.confidence.is_uncertain`: the rule the terminal and the tables use too) and the caller
did not name the class, the stroke is aligned to each likely class's reference (those within
`UNCERTAIN_MARGIN` of the top, at least two) and scored against the one it matches best: the
smallest root mean square of (student - reference) / spread after dynamic time warping. Where
the 3D landmarks show clearly which side the hitting hand crossed the body from at contact
(`swing.swing_side`), the likely classes of the other side are dropped and the likeliest classes
of that side take their place (`swing.same_side`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from tennis_coach.classify.confidence import likely_classes
from tennis_coach.correction.chains import CHANNELS, StrokeAngles
from tennis_coach.correction.compare import Deviation, align_student, deviation
from tennis_coach.correction.key_positions import KeyPosition, key_positions, key_times_s
from tennis_coach.correction.reference import ReferenceLibrary, StrokeWindow
from tennis_coach.correction.warping import GRID_S, TIME_NORM
from tennis_coach.correction.scoring import Assessment, assess
from tennis_coach.correction.swing import same_side, swing_side
from tennis_coach.correction.target import CorrectionConfig, Targets, reachable_targets
from tennis_coach.correction.view import ViewEstimate, stroke_view
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.segment import Stroke

MIN_WINDOW_FRACTION = 0.5  # of the grid that must lie inside the clip with a skeleton


@dataclass(frozen=True)
class StrokeCorrection:
    """The correction of one stroke; `assessment` is None when it is not scored (`reason`)."""

    label: str
    mode: str
    reference: str
    assessment: Assessment | None
    reason: str = ""
    deviation: Deviation | None = None
    targets: Targets | None = None
    window: StrokeWindow | None = None
    view: ViewEstimate | None = None
    reference_view: str = ""  # which reference of the class, and why
    class_choice: dict[str, Any] | None = None  # the likely classes tried, when unsure
    key_positions: list[KeyPosition] = field(default_factory=list)

    @property
    def scored(self) -> bool:
        return self.assessment is not None


def correct_stroke(prepared: SkeletonSequence, stroke: Stroke, label: str, handedness: str,
                   library: ReferenceLibrary, config: CorrectionConfig = CorrectionConfig(),
                   reference_name: str = "", angles: StrokeAngles | None = None,
                   probabilities: dict[str, float] | None = None) -> StrokeCorrection:
    """Score one stroke of a cleaned, right-handed sequence against its class reference;
    with the stroke model's `probabilities`, against the likely class it matches best when the
    model is unsure (see the module docstring)."""
    candidates = likely_classes(probabilities, library.classes) if probabilities else []
    if len(candidates) < 2:
        return _correct_as(prepared, stroke, label, handedness, library, config,
                           reference_name, angles)
    angles = angles or StrokeAngles.from_skeleton(prepared, handedness)  # once for every try
    side = swing_side(prepared, stroke.contact)
    likely = candidates
    candidates = same_side(candidates, {k: v for k, v in probabilities.items()
                                        if k in library.classes}, side)
    tried = {name: _correct_as(prepared, stroke, name, handedness, library, config,
                               reference_name, angles) for name in candidates}
    distance = {name: _match_distance(result) for name, result in tried.items()}
    best = min(candidates, key=lambda name: (distance[name], -probabilities[name]))
    shares = ", ".join(f"{name} {probabilities[name]:.0%}" for name in likely)
    swing = (f"; the hitting hand crossed the body from the {side} side at contact, so "
             f"{' and '.join(candidates)} were tried" if candidates != likely else "")
    choice = {"candidates": {name: {"probability": round(float(probabilities[name]), 4),
                                    "distance": None if not np.isfinite(distance[name])
                                    else round(distance[name], 3)} for name in candidates},
              "swing_side": side or None, "chosen": best,
              "why": f"the stroke model is unsure ({shares}){swing}: scored as {best}, the "
                     f"reference it matches best after time warping"}
    return replace(tried[best], class_choice=choice)


def _match_distance(correction: StrokeCorrection) -> float:
    """RMS of (student - reference) / spread over the aligned stroke; inf when not aligned."""
    dev = correction.deviation
    if dev is None:
        return float("inf")
    z = (dev.student_deg - dev.reference_deg) / dev.spread_deg
    known = np.isfinite(z)
    return float(np.sqrt(np.mean(z[known] ** 2))) if known.any() else float("inf")


def _correct_as(prepared: SkeletonSequence, stroke: Stroke, label: str, handedness: str,
                library: ReferenceLibrary, config: CorrectionConfig, reference_name: str,
                angles: StrokeAngles | None) -> StrokeCorrection:
    """Score one stroke against the reference of `label` (of its view when there is one)."""
    view = stroke_view(prepared, stroke.contact)
    source = library.angle_source(label, prepared.world_xyz is not None)
    reference, reference_view = library.for_view(label, view.view, source)
    if reference is None:
        return StrokeCorrection(label, config.mode, reference_name, None,
                                f"no reference for class {label!r} in the library "
                                f"(it has {', '.join(library.classes)})", view=view)
    if angles is None or angles.source != source:
        angles = StrokeAngles.from_skeleton(prepared, handedness, source=source)
    window = StrokeWindow.around(angles, stroke, prepared.fps, prepared.source, view.view)
    inside = np.isfinite(window.angle_deg).any(axis=1).mean()
    if inside < MIN_WINDOW_FRACTION:
        span = GRID_S[-1] - GRID_S[0]
        return StrokeCorrection(label, config.mode, reference_name, None,
                                f"stroke too short to align: only {inside:.0%} of the "
                                f"{span:.1f} s around contact has a skeleton", window=window,
                                view=view, reference_view=reference_view)
    alignment = align_student(window, reference)
    targets = reachable_targets(alignment.reference_deg, window.angle_deg, prepared, config)
    dev = deviation(window, alignment, targets.target_deg[config.mode],
                    reference.offset_spread_deg, reference.cell_scale)
    assessment = assess(dev, handedness)
    if not np.isfinite(assessment.score):
        reasons = "; ".join(f"{joint}: {why}" for joint, why in assessment.not_scored.items())
        return StrokeCorrection(label, config.mode, reference_name, None,
                                f"no joint measured reliably ({reasons})", dev, targets, window,
                                view, reference_view)
    return StrokeCorrection(label, config.mode, reference_name, assessment, "", dev, targets,
                            window, view, reference_view, key_positions=key_positions(
                                window.angle_deg, window.phase_starts_s, GRID_S,
                                reference.key_ranges, handedness,
                                _key_frames(prepared, stroke, window)))


def _key_frames(prepared: SkeletonSequence, stroke: Stroke, window: StrokeWindow
                ) -> dict[str, int | None]:
    """The source frame of each key position (None outside the clip)."""
    frames: dict[str, int | None] = {}
    for name, t_s in key_times_s(window.phase_starts_s, GRID_S).items():
        row = int(round(stroke.contact + t_s * prepared.fps))
        frames[name] = (int(prepared.frame_index[row]) if 0 <= row < prepared.n_frames
                        else None)
    return frames


def correction_dict(correction: StrokeCorrection) -> dict[str, Any]:
    """JSON-ready: status, scores, advice, and each channel's curves on normalised time."""
    out: dict[str, Any] = {"status": "scored" if correction.scored else "not scored",
                           "reason": correction.reason, "label": correction.label,
                           "mode": correction.mode, "reference": correction.reference,
                           "view": None if correction.view is None else correction.view.to_dict(),
                           "reference_view": correction.reference_view,
                           "angles": None if correction.window is None
                           else correction.window.angle_source,
                           "class_choice": correction.class_choice}
    if correction.assessment is None:
        return out
    out.update(correction.assessment.to_dict())
    out["key_positions"] = [k.to_dict() for k in correction.key_positions]
    dev = correction.deviation
    out["phases"] = {name: [round(float(TIME_NORM[a]), 4),
                            round(float(TIME_NORM[min(b, len(GRID_S)) - 1]), 4)]
                     for name, (a, b) in dev.phases.items()}
    out["duration_ratio"] = dev.duration_ratio
    out["curves"] = {
        "time_norm": _json_values(TIME_NORM),
        **{channel: {"student_deg": _json_values(dev.student_deg[:, c]),
                     "target_deg": _json_values(dev.target_deg[:, c]),
                     "reference_deg": _json_values(dev.reference_deg[:, c]),
                     "spread_deg": _json_values(dev.spread_deg[:, c])}
           for c, channel in enumerate(CHANNELS)}}
    return out


def _json_values(values: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(v) else round(float(v), 2) for v in values]
