"""The cells of a stroke's deviation and their raw z: one definition for experts and students.

A cell is a channel in one phase, a channel over the whole stroke (`WHOLE_STROKE`), or the
timing of a timed phase. Its raw z:
- phase cell: the mean, over the phase's known samples (at least `MIN_KNOWN_FRACTION` of them),
  of the local deviation (the whole-stroke offset taken out) over the experts' local spread;
- whole-stroke cell: the offset (the median deviation over the stroke) over the experts'
  offset spread;
- timing cell: log(duration ratio) / log(`TIMING_UNIT`).
The reference build computes the raw z of each of its own experts' cells, each expert against
the template of the others, and keeps per cell their root mean square times the angles'
`UNSEEN_FACTOR` (`cell_scales`, at least `SCALE_FLOOR`): the scale that makes a cell's z read
"in units of what professionals do in this very cell", so cells of 3 samples and cells of 20,
steady joints and busy ones, weigh alike. A student's cell z = raw z / scale. `UNSEEN_FACTOR`
was measured on the strokes7 tuning folds (clips n = 1..20, block folds): professionals of a
block the library never saw deviate 1.17 times (3D angles; 1.25 in 2D) as much (root mean square
of their cell z) as the leave-one-out experts, whose neighbours (same player, same session) stay
in the template.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tennis_coach.correction.chains import CHANNELS

WHOLE_STROKE = "whole_stroke"
TIMED_PHASES = ("backswing", "forward_swing", "follow_through")
TIMING_UNIT = 1.5
MIN_KNOWN_FRACTION = 0.5
SCALE_FLOOR = 0.5
UNSEEN_FACTOR = {"world": 1.17, "image": 1.25}  # per `chains.SOURCES`
MIN_EXPERT_CELLS = 3  # experts with the cell needed to measure its scale


@dataclass(frozen=True)
class RawCell:
    channel: str  # or "timing"
    phase: str  # or `WHOLE_STROKE`
    deviation: float  # deg (mean local deviation, or the offset), or the duration ratio
    raw_z: float

    @property
    def key(self) -> str:
        return f"{self.channel}@{self.phase}"


def raw_cells(local_deg: np.ndarray, spread_deg: np.ndarray, offset_deg: np.ndarray,
              offset_spread_deg: np.ndarray, phases: dict[str, tuple[int, int]],
              duration_ratio: dict[str, float]) -> list[RawCell]:
    """Every cell with known samples of one stroke's (N, C) local deviation (see the module
    docstring): whole stroke and phases per channel, then timing."""
    cells = []
    z = local_deg / spread_deg
    for c, channel in enumerate(CHANNELS):
        if np.isfinite(offset_deg[c]):
            cells.append(RawCell(channel, WHOLE_STROKE, float(offset_deg[c]),
                                 float(offset_deg[c] / offset_spread_deg[c])))
        for phase, (start, stop) in phases.items():
            known = np.isfinite(z[start:stop, c])
            if known.sum() == 0 or known.mean() < MIN_KNOWN_FRACTION:
                continue
            cells.append(RawCell(channel, phase, float(np.mean(local_deg[start:stop, c][known])),
                                 float(np.mean(z[start:stop, c][known]))))
    for phase in TIMED_PHASES:
        ratio = duration_ratio.get(phase)
        if ratio and ratio > 0:
            cells.append(RawCell("timing", phase, float(ratio),
                                 float(np.log(ratio) / np.log(TIMING_UNIT))))
    return cells


def cell_scales(experts: list[list[RawCell]], angle_source: str = "image") -> dict[str, float]:
    """Per cell key, the root mean square of the experts' raw z times the `UNSEEN_FACTOR` of
    their angles (at least `SCALE_FLOOR`)."""
    factor = UNSEEN_FACTOR[angle_source]
    values: dict[str, list[float]] = {}
    for cells in experts:
        for cell in cells:
            values.setdefault(cell.key, []).append(cell.raw_z)
    return {key: round(max(factor * float(np.sqrt(np.mean(np.square(v)))),
                           SCALE_FLOOR), 4)
            for key, v in sorted(values.items()) if len(v) >= MIN_EXPERT_CELLS}


def duration_ratios(mapping: np.ndarray, spans: dict[str, tuple[int, int]]) -> dict[str, float]:
    """Each timed phase's duration in the series' time over the template's, from the (N,) series
    sample matched to each template sample (phases of at least 3 template samples)."""
    return {name: round(float((mapping[stop - 1] - mapping[start]) / (stop - 1 - start)), 3)
            for name, (start, stop) in spans.items()
            if name in TIMED_PHASES and stop - start >= 3}
