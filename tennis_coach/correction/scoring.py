"""Action-correction scores (0-100) and ranked advice from one measure: each cell's z.

Cells (`cells`): per reliable channel, the whole stroke (its offset) and each phase (its local
deviation, the offset taken out); per timed phase, its timing. Each has one signed z, its raw z
over the scale the reference measured on its own experts for that cell, so that z reads "in
units of what professionals do in this cell". The score and the advice both read that z. The
offset and the local deviation do not overlap: a knee held straight all stroke long is one
whole-stroke cell, a knee straight in one phase that phase's cell.

Scores (documented in docs/correction.md):
- the stroke's deviation D = the `NORM_ORDER`-norm of all its cells' |z|, (sum |z|^p)^(1/p): never
  below the worst cell's |z|, raised a little by the next worst ones (a soft maximum), so one
  joint far outside the professionals' range costs points however good the rest is;
- score = 100 * 2^(-D / `HALF_SCORE_Z`): 100 only without any deviation, falling from the first
  degree (no dead zone), 90 at D = 1.43, 75 at 3.9, 50 at D = `HALF_SCORE_Z`; the constants
  were set on the strokes7 tuning folds (clips n = 1..20) so that a stroke with a cell beyond 4
  spreads scores below 75 and professionals the library never saw score a median of at least
  80 in every class (docs/correction.md);
- joint score: the same on the norm of that joint's cells (whole stroke and phases); phase score:
  the same on the norm of that phase's cells (joints and timing); cell score: on its own |z|.
All are bounded 0-100, deterministic, and never rise as any deviation grows.

Advice. Cells are ranked by |z|; those over `ADVICE_MIN_Z` and `ADVICE_MIN_DEG` give up to
`MAX_ADVICE` sentences with their numbers and the direction to correct (bend / straighten,
raise / lower, earlier / later).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from tennis_coach.correction.cells import WHOLE_STROKE, raw_cells
from tennis_coach.correction.chains import CHANNELS, body_side
from tennis_coach.correction.compare import Deviation

NORM_ORDER = 12.0
HALF_SCORE_Z = 9.4
ADVICE_MIN_Z = 1.0
ADVICE_MIN_DEG = 5.0
MAX_ADVICE = 3
# (lowest score, words): what a score means, from the formula (90: D <= 1.43, 75: D <= 3.9)
GRADES = ((90.0, "excellent: every joint within the professionals' range"),
          (75.0, "good: no joint more than 4 spreads outside the professionals' range"),
          (50.0, "needs work: a joint clearly outside the professionals' range"),
          (0.0, "major fault: a joint far outside the professionals' range"))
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
    """One channel (or `timing`) in one phase (or the whole stroke), with its one z."""

    channel: str
    phase: str
    mean_deviation: float  # deg, or the duration ratio for timing
    z: float  # signed, in expert spreads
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
    grade: str = ""  # the score in a coach's words (`grade_of`)

    def to_dict(self) -> dict:
        return asdict(self)


def score_of(deviation_z: float) -> float:
    """100 * 2^(-D / `HALF_SCORE_Z`), rounded to 0.1: 100 at D = 0, 50 at `HALF_SCORE_Z`."""
    return round(100.0 * 2.0 ** (-max(deviation_z, 0.0) / HALF_SCORE_Z), 1)


def soft_max(z: list[float] | np.ndarray) -> float:
    """The `NORM_ORDER`-norm of the |z|: at least the largest, raised by the next largest."""
    values = np.abs(np.asarray(z, dtype=float))
    return float(np.sum(values ** NORM_ORDER) ** (1.0 / NORM_ORDER)) if values.size else 0.0


def cells_of(dev: Deviation) -> list[Cell]:
    """Every whole-stroke and (channel, phase) cell with known samples, then the timing cells,
    each with its raw z over the reference's scale of that cell (`cells`)."""
    cells = []
    for raw in raw_cells(dev.local_deg, dev.spread_deg, dev.offset_deg, dev.offset_spread_deg,
                         dev.phases, dev.duration_ratio):
        z = raw.raw_z / dev.cell_scale.get(raw.key, 1.0)
        cells.append(Cell(raw.channel, raw.phase, round(raw.deviation, 3), round(z, 3),
                          score_of(abs(z))))
    return cells


def assess(dev: Deviation, handedness: str) -> Assessment:
    """Scores and ranked advice of one stroke's deviations (see the module docstring)."""
    cells = cells_of(dev)
    angle_cells = [c for c in cells if c.channel != "timing"]
    if not any(c.phase != WHOLE_STROKE for c in angle_cells):
        return Assessment(float("nan"), {}, {}, cells, [], dict(dev.unreliable))
    joints = {body_side(ch, handedness): score_of(soft_max(
        [c.z for c in angle_cells if c.channel == ch]))
        for ch in CHANNELS if any(c.channel == ch for c in angle_cells)}
    phases = {p: score_of(soft_max([c.z for c in cells if c.phase == p]))
              for p in dev.phases if any(c.phase == p for c in cells)}
    score = score_of(soft_max([c.z for c in cells]))
    return Assessment(score, joints, phases, cells, rank_advice(cells, handedness),
                      {body_side(ch, handedness): why for ch, why in dev.unreliable.items()},
                      grade_of(score))


def grade_of(score: float) -> str:
    """The score in a coach's words (`GRADES`: the first whose floor it reaches)."""
    return next(words for floor, words in GRADES if score >= floor)


def rank_advice(cells: list[Cell], handedness: str) -> list[Advice]:
    """The cells with the largest |z|, as sentences (the score reads the same z)."""
    ranked = sorted(cells, key=lambda c: (-abs(c.z), c.channel, c.phase))
    advice = []
    for cell in ranked:
        if len(advice) == MAX_ADVICE or abs(cell.z) < ADVICE_MIN_Z:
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
                      "x reference duration", cell.z, f"{phase}: lasts {how}")
    joint = body_side(cell.channel, handedness)
    above, below = DIRECTION_WORDS[_kind(cell.channel)]
    state, fix = above if cell.mean_deviation > 0 else below
    joins = ":" if _kind(cell.channel) in ("lean", "tilt") else ","  # their fixes are sentences
    message = (f"{phase}: {joint} {abs(cell.mean_deviation):.0f} deg {state} than the "
               f"target{joins} {fix}")
    return Advice(priority, joint, cell.channel, cell.phase, "angle", cell.mean_deviation, "deg",
                  cell.z, message)


def _kind(channel: str) -> str:
    return {"trunk_lean": "lean", "shoulder_tilt": "tilt"}.get(channel, channel.split("_")[-1])
