"""Deviations of a student's stroke from its target, per channel and phase, and its timing.

The student's `StrokeWindow` is aligned to the class reference (contact on contact, DTW inside
each half: `reference.align`), which gives the reference median and spread on the student's
own time axis and the reference's phases in the student's time. Deviation = theta_h - theta_e
(student minus reachable target) in degrees of the control convention, split in two: the
whole-stroke offset (its median over the stroke, per channel, against the experts' offset
spread) and the local deviation left in each phase (against the experts' local spread at that
instant, z). Channels whose measurement is unreliable in this stroke (known in under
`MIN_VALID_FRACTION` of the window's samples that have a skeleton, so a stroke near the clip's
start or end is judged on the part inside the clip; a spike, out and back by more than
`SPIKE_DEG`; or a jump of more than `MAX_STEP_DEG` between two samples, faster than any joint
moves) are dropped with the reason. A fast swing (an elbow extending by 60-110 deg in 1/30 s in a
serve) is not a spike. Timing: each phase's duration in the student's time over the reference's
(from the DTW path).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tennis_coach.correction.cells import duration_ratios
from tennis_coach.correction.chains import CHANNELS
from tennis_coach.correction.reference import ClassReference, StrokeWindow
from tennis_coach.correction.warping import align, inverse, warp

MIN_VALID_FRACTION = 0.6
SPIKE_DEG = 40.0  # a sample this far from both neighbours, the same way, is a pose glitch
MAX_STEP_DEG = 150.0  # per 1/30 s (4500 deg/s): a line flipping or sides mixed up, not a joint


@dataclass(frozen=True)
class Alignment:
    """The reference on the student's grid and the phases in the student's time."""

    mapping: np.ndarray  # (N,) student sample matched to each reference sample
    reference_deg: np.ndarray  # (N, C) reference median at each student sample
    spread_deg: np.ndarray  # (N, C)
    phases: dict[str, tuple[int, int]]  # [start, stop) student samples
    duration_ratio: dict[str, float]  # student phase duration / reference's


@dataclass(frozen=True)
class Deviation:
    """theta_h - theta_e on the grid, with the student's, target's and reference's angles."""

    student_deg: np.ndarray  # (N, C)
    target_deg: np.ndarray
    reference_deg: np.ndarray
    spread_deg: np.ndarray
    deviation_deg: np.ndarray  # NaN where unknown or unreliable
    phases: dict[str, tuple[int, int]]
    duration_ratio: dict[str, float]
    unreliable: dict[str, str]  # channel -> reason it is left out
    offset_spread_deg: np.ndarray  # (C,)
    cell_scale: dict[str, float] = field(default_factory=dict)  # `cells.cell_scales`

    @property
    def offset_deg(self) -> np.ndarray:
        """(C,) the whole-stroke offset: median deviation over the stroke (NaN if unknown)."""
        known = np.isfinite(self.deviation_deg).any(axis=0)
        return np.where(known, np.nanmedian(np.where(known, self.deviation_deg, 0.0), axis=0),
                        np.nan)

    @property
    def local_deg(self) -> np.ndarray:
        """(N, C) deviation once the whole-stroke offset is taken out."""
        return self.deviation_deg - self.offset_deg

    @property
    def z(self) -> np.ndarray:
        """(N, C) local deviation in expert spreads."""
        return self.local_deg / self.spread_deg


def align_student(window: StrokeWindow, reference: ClassReference) -> Alignment:
    """Warp the reference onto the student's stroke (see the module docstring)."""
    mapping = align(reference.median_deg, window.angle_deg, reference.alignment_scale_deg())
    back = inverse(mapping)
    spans = reference.phase_index()
    phases = {}
    for name, (start, stop) in spans.items():
        s0 = int(round(np.interp(start, np.arange(len(mapping)), mapping)))
        s1 = int(round(np.interp(stop - 1, np.arange(len(mapping)), mapping))) + 1
        phases[name] = (s0, max(s1, s0 + 1))
    return Alignment(mapping, warp(reference.median_deg, back), warp(reference.spread_deg, back),
                     phases, duration_ratios(mapping, spans))


def deviation(window: StrokeWindow, alignment: Alignment, target_deg: np.ndarray,
              offset_spread_deg: np.ndarray, cell_scale: dict[str, float] | None = None
              ) -> Deviation:
    """Student minus target, reliable channels only."""
    student = window.angle_deg
    unreliable = unreliable_channels(student)
    dev = student - target_deg
    dev[~np.isfinite(alignment.reference_deg)] = np.nan
    for channel in unreliable:
        dev[:, CHANNELS.index(channel)] = np.nan
    return Deviation(student, target_deg, alignment.reference_deg, alignment.spread_deg, dev,
                     alignment.phases, alignment.duration_ratio, unreliable, offset_spread_deg,
                     dict(cell_scale or {}))


def unreliable_channels(student_deg: np.ndarray) -> dict[str, str]:
    """Channels whose measurement in this stroke is too sparse or too jumpy to advise on."""
    reasons = {}
    with_skeleton = np.isfinite(student_deg).any(axis=1)
    for c, channel in enumerate(CHANNELS):
        values = student_deg[:, c]
        known = np.isfinite(values)
        share = known.sum() / max(with_skeleton.sum(), 1)
        if share < MIN_VALID_FRACTION:
            reasons[channel] = (f"measured in only {share:.0%} of the stroke "
                                f"(joint hidden or pose unsure)")
            continue
        step = np.diff(values)
        spikes = ((np.abs(step[:-1]) > SPIKE_DEG) & (np.abs(step[1:]) > SPIKE_DEG)
                  & (np.sign(step[:-1]) != np.sign(step[1:])))
        largest = np.nanmax(np.abs(step), initial=0.0)
        if spikes.any():
            size = np.nanmax(np.minimum(np.abs(step[:-1]), np.abs(step[1:]))[spikes])
            reasons[channel] = f"unsteady measurement (a spike of {size:.0f} deg)"
        elif largest > MAX_STEP_DEG:
            reasons[channel] = (f"unsteady measurement (a jump of {largest:.0f} deg between "
                                f"frames)")
    return reasons
