"""Action-correction scores (0-100) and ranked advice from a stroke's deviations.

Cells. For every reliable channel: a `whole_stroke` cell, its whole-stroke offset (deg) over the
experts' offset spread (the advice's "whole stroke" sentences); and for every phase: the mean
local deviation (the offset taken out, deg) and its mean in expert local spreads `mean_z` (what
the advice ranks), and `rms_z`, the root mean square over the phase's known samples of the whole
deviation (offset included) in total expert spreads, sqrt(local^2 + offset^2) (what the scores
use, so a joint held 40 deg off for the whole stroke lowers every phase's score). For every
timed phase: a timing cell with z = log(duration ratio) / log(`TIMING_UNIT`) (a phase 1.5 times
the reference's length is 1 spread off).

Scores (documented in docs/correction.md):
- cell score = 100 * exp(-(max(rms_z - `TOLERANCE_Z`, 0) / `SCALE_Z`)^2): a cell within
  `TOLERANCE_Z` expert spreads of its target scores 100;
- joint score = the mean of its phase cells' scores; phase score = the mean of its joints' cells;
- stroke score = 100 * exp(-(max(D - `TOLERANCE_Z`, 0) / `SCALE_Z`)^2), where D is the power mean
  of order `POWER` (2: the root mean square) of the phase cells' and timing cells' rms_z (the
  whole-stroke cells are left out: the phase cells already carry the offset).
All are bounded 0-100, deterministic, and fall as any deviation grows.

Advice. Cells are ranked by |mean_z| (a consistent offset in one direction, which a student can
correct); those over `ADVICE_MIN_Z` and `ADVICE_MIN_DEG` give up to `MAX_ADVICE` sentences with
their numbers and the direction to correct (bend / straighten, raise / lower, earlier / later).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from tennis_coach.correction.chains import CHANNELS, body_side
from tennis_coach.correction.compare import TIMED_PHASES, Deviation

TOLERANCE_Z = 1.0
SCALE_Z = 4.0
POWER = 2.0
TIMING_UNIT = 1.5
ADVICE_MIN_Z = 1.0
ADVICE_MIN_DEG = 5.0
MAX_ADVICE = 3
WHOLE_STROKE = "whole_stroke"
PHASE_WORDS = {WHOLE_STROKE: "whole stroke", "ready": "ready position", "backswing": "backswing",
               "forward_swing": "forward swing", "contact": "contact",
               "follow_through": "follow-through"}
# channel kind -> (words when the student's value is above the target, below it)
DIRECTION_WORDS = {
    "knee": (("straighter", "bend it more"), ("more bent", "straighten it")),
    "elbow": (("more bent", "straighten it"), ("straighter", "bend it more")),
    "hip": (("more flexed (thigh further from the trunk line)", "keep the thigh closer to the "
             "trunk line"), ("straighter", "flex the hip more")),
    "shoulder": (("higher", "lower the arm"), ("lower", "raise the arm")),
    "lean": (("leaning more towards the hitting side", "lean less to that side"),
             ("leaning less towards the hitting side", "lean more to that side")),
    "tilt": (("higher on the hitting side", "level the shoulders (drop the hitting shoulder)"),
             ("lower on the hitting side", "raise the hitting shoulder")),
}


@dataclass(frozen=True)
class Cell:
    """One channel (or `timing`) in one phase."""

    channel: str
    phase: str
    mean_deviation: float  # deg, or the duration ratio for timing
    mean_z: float
    rms_z: float
    score: float


@dataclass(frozen=True)
class Advice:
    """One ranked correction: joint, phase, kind, signed deviation with units, message."""

    priority: int
    joint: str  # the player's own name, e.g. "left knee", or "timing"
    channel: str
    phase: str
    kind: str  # "angle" or "timing"
    deviation: float
    unit: str  # "deg" or "x reference duration"
    z: float
    message: str


@dataclass(frozen=True)
class Assessment:
    """Scores and advice of one stroke."""

    score: float
    joint_scores: dict[str, float]
    phase_scores: dict[str, float]
    cells: list[Cell]
    advice: list[Advice]
    not_scored: dict[str, str]  # channel -> why it was left out

    def to_dict(self) -> dict:
        return asdict(self)


def cell_score(rms_z: float) -> float:
    return round(100.0 * float(np.exp(-(max(rms_z - TOLERANCE_Z, 0.0) / SCALE_Z) ** 2)), 1)


def cells_of(dev: Deviation) -> list[Cell]:
    """Every (channel, phase) cell with known samples, then the timing cells."""
    z, deg = dev.z, dev.local_deg
    offset_z = dev.offset_deg / dev.offset_spread_deg
    total_z = dev.deviation_deg / np.hypot(dev.spread_deg, dev.offset_spread_deg)
    cells = []
    for c, channel in enumerate(CHANNELS):
        if np.isfinite(offset_z[c]):
            cells.append(Cell(channel, WHOLE_STROKE, round(float(dev.offset_deg[c]), 2),
                              round(float(offset_z[c]), 3), round(abs(float(offset_z[c])), 3),
                              cell_score(abs(float(offset_z[c])))))
        for phase, (start, stop) in dev.phases.items():
            known = np.isfinite(z[start:stop, c])
            if known.sum() == 0 or known.mean() < 0.5:
                continue
            rms = float(np.sqrt(np.mean(total_z[start:stop, c][known] ** 2)))
            cells.append(Cell(channel, phase, round(float(np.nanmean(deg[start:stop, c])), 2),
                              round(float(np.mean(z[start:stop, c][known])), 3), round(rms, 3),
                              cell_score(rms)))
    for phase in TIMED_PHASES:
        ratio = dev.duration_ratio.get(phase)
        if ratio and ratio > 0:
            tz = float(np.log(ratio) / np.log(TIMING_UNIT))
            cells.append(Cell("timing", phase, ratio, round(tz, 3), round(abs(tz), 3),
                              cell_score(abs(tz))))
    return cells


def assess(dev: Deviation, handedness: str) -> Assessment:
    """Scores and ranked advice of one stroke's deviations (see the module docstring)."""
    cells = cells_of(dev)
    phase_cells = [c for c in cells if c.channel != "timing" and c.phase != WHOLE_STROKE]
    if not phase_cells:
        return Assessment(float("nan"), {}, {}, cells, [], dict(dev.unreliable))
    rms = np.array([c.rms_z for c in cells if c.phase != WHOLE_STROKE])
    power_mean = float(np.mean(rms ** POWER) ** (1 / POWER))
    joints = {body_side(ch, handedness): round(float(np.mean(
        [c.score for c in phase_cells if c.channel == ch])), 1)
        for ch in CHANNELS if any(c.channel == ch for c in phase_cells)}
    phases = {p: round(float(np.mean([c.score for c in phase_cells if c.phase == p])), 1)
              for p in dev.phases if any(c.phase == p for c in phase_cells)}
    return Assessment(cell_score(power_mean), joints, phases, cells,
                      rank_advice(cells, handedness),
                      {body_side(ch, handedness): why for ch, why in dev.unreliable.items()})


def rank_advice(cells: list[Cell], handedness: str) -> list[Advice]:
    """The cells with the largest consistent deviations, as sentences."""
    ranked = sorted(cells, key=lambda c: (-abs(c.mean_z), c.channel, c.phase))
    advice = []
    for cell in ranked:
        if len(advice) == MAX_ADVICE or abs(cell.mean_z) < ADVICE_MIN_Z:
            break
        if cell.channel != "timing" and abs(cell.mean_deviation) < ADVICE_MIN_DEG:
            continue
        advice.append(_advice(len(advice) + 1, cell, handedness))
    return advice


def _advice(priority: int, cell: Cell, handedness: str) -> Advice:
    phase = PHASE_WORDS[cell.phase]
    if cell.channel == "timing":
        longer = cell.mean_deviation > 1
        how = (f"{abs(cell.mean_deviation - 1):.0%} "
               + ("longer than the reference: make it quicker" if longer
                  else "shorter than the reference: take more time over it"))
        return Advice(priority, "timing", "timing", cell.phase, "timing", cell.mean_deviation,
                      "x reference duration", cell.mean_z, f"{phase}: lasts {how}")
    joint = body_side(cell.channel, handedness)
    above, below = DIRECTION_WORDS[_kind(cell.channel)]
    state, fix = above if cell.mean_deviation > 0 else below
    joins = ":" if _kind(cell.channel) in ("lean", "tilt") else ","  # their fixes are sentences
    message = (f"{phase}: {joint} {abs(cell.mean_deviation):.0f} deg {state} than the "
               f"target{joins} {fix}")
    return Advice(priority, joint, cell.channel, cell.phase, "angle", cell.mean_deviation, "deg",
                  cell.mean_z, message)


def _kind(channel: str) -> str:
    return {"trunk_lean": "lean", "shoulder_tilt": "tilt"}.get(channel, channel.split("_")[-1])
