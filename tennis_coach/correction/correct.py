"""One stroke through the correction: window, alignment, reachable target, deviation, scores."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tennis_coach.correction.chains import CHANNELS, StrokeAngles
from tennis_coach.correction.compare import Deviation, align_student, deviation
from tennis_coach.correction.reference import GRID_S, TIME_NORM, ReferenceLibrary, StrokeWindow
from tennis_coach.correction.scoring import Assessment, assess
from tennis_coach.correction.target import CorrectionConfig, Targets, reachable_targets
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

    @property
    def scored(self) -> bool:
        return self.assessment is not None


def correct_stroke(prepared: SkeletonSequence, stroke: Stroke, label: str, handedness: str,
                   library: ReferenceLibrary, config: CorrectionConfig = CorrectionConfig(),
                   reference_name: str = "", angles: StrokeAngles | None = None
                   ) -> StrokeCorrection:
    """Score one stroke of a cleaned, right-handed sequence against its class reference."""
    reference = library.get(label)
    if reference is None:
        return StrokeCorrection(label, config.mode, reference_name, None,
                                f"no reference for class {label!r} in the library "
                                f"(it has {', '.join(library.classes)})")
    angles = angles or StrokeAngles.from_skeleton(prepared, handedness)
    window = StrokeWindow.around(angles, stroke, prepared.fps, prepared.source)
    inside = np.isfinite(window.angle_deg).any(axis=1).mean()
    if inside < MIN_WINDOW_FRACTION:
        span = GRID_S[-1] - GRID_S[0]
        return StrokeCorrection(label, config.mode, reference_name, None,
                                f"stroke too short to align: only {inside:.0%} of the "
                                f"{span:.1f} s around contact has a skeleton", window=window)
    alignment = align_student(window, reference)
    targets = reachable_targets(alignment.reference_deg, window.angle_deg, prepared, config)
    dev = deviation(window, alignment, targets.target_deg[config.mode],
                    reference.offset_spread_deg)
    assessment = assess(dev, handedness)
    if not np.isfinite(assessment.score):
        reasons = "; ".join(f"{joint}: {why}" for joint, why in assessment.not_scored.items())
        return StrokeCorrection(label, config.mode, reference_name, None,
                                f"no joint measured reliably ({reasons})", dev, targets, window)
    return StrokeCorrection(label, config.mode, reference_name, assessment, "", dev, targets,
                            window)


def correction_dict(correction: StrokeCorrection) -> dict[str, Any]:
    """JSON-ready: status, scores, advice, and each channel's curves on normalised time."""
    out: dict[str, Any] = {"status": "scored" if correction.scored else "not scored",
                           "reason": correction.reason, "label": correction.label,
                           "mode": correction.mode, "reference": correction.reference}
    if correction.assessment is None:
        return out
    out.update(correction.assessment.to_dict())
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
