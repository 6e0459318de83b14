"""Action-correction scores (0-100) and ranked advice from one measure: each cell's z.

Cells (`cells`): per reliable channel, the whole stroke (its offset) and each phase (its local
deviation, the offset taken out); per timed phase, its timing. Each has one signed z, its raw z
over the scale the reference measured on its own experts for that cell, so that z reads "in
units of what professionals do in this cell", and never less than the degrees the student shows
in that cell (`Cell.phase_deviation`) over `MAX_DEG_PER_Z`, so a cell whose professionals vary
widely still counts a large deviation as large: an advice line of 4 x `MAX_DEG_PER_Z` degrees
or more means a score below 75. The
score and the advice both read that z. The offset and the local deviation do not overlap: a knee
held straight all stroke long is one whole-stroke cell, a knee straight in one phase that
phase's cell.

Scores (documented in docs/correction.md):
- the stroke's deviation D = the `NORM_ORDER`-norm of all its cells' |z|, (sum |z|^p)^(1/p): never
  below the worst cell's |z|, raised a little by the next worst ones (a soft maximum), so one
  joint far outside the professionals' range costs points however good the rest is;
- score = 100 * 2^(-(D / `HALF_SCORE_Z`)^`SCORE_SHAPE`): 100 only without any deviation, falling
  from the first degree (no dead zone), 90 at D = 1.64, 75 at 3.92, 50 at D = `HALF_SCORE_Z`;
  `HALF_SCORE_Z` is set so that a stroke with a cell beyond 4 spreads scores below 75, and the
  order, the shape and `MAX_DEG_PER_Z` were chosen on the strokes7 tuning folds (clips
  n = 1..20, 3D angles) so that professionals the library never saw score a median of 80-90
  and a 10th percentile of at least 60 in every class (docs/correction.md);
- joint score: the same on the norm of that joint's cells (whole stroke and phases); phase score:
  the same on the norm of that phase's cells (joints and timing); cell score: on its own |z|.
All are bounded 0-100, deterministic, and never rise as any deviation grows.

Advice: one line per joint, so a coach never reads two lines about one joint. Joints (and timing
cells) are ranked by their cell of largest |z|, and those over `ADVICE_MIN_Z` give up to
`MAX_ADVICE` sentences with their numbers and the direction to correct (bend / straighten,
raise / lower, earlier / later). A line states what the student shows against the target: when
the joint is off the same way in every phase, the whole stroke's offset (and the phase where it
is most, when that is clearly more); else the phase where it is furthest off (the offset plus
that phase's own deviation, `Cell.phase_deviation`). Lines under `ADVICE_MIN_DEG` are left out.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from tennis_coach.correction.cells import WHOLE_STROKE, raw_cells
from tennis_coach.correction.chains import CHANNELS, body_side
from tennis_coach.correction.compare import Deviation

NORM_ORDER = 16.0
SCORE_SHAPE = 1.15
HALF_SCORE_Z = 8.42  # 4 spreads score 74.5
MAX_DEG_PER_Z = 15.0  # a cell's z is at least its stated degrees over this
ADVICE_MIN_Z = 1.0
ADVICE_MIN_DEG = 5.0
MAX_ADVICE = 3
# (lowest score, words): what a score means, from the formula (90: D <= 1.64, 75: D <= 3.92)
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
    phase_deviation: float | None = None  # deg: offset + the phase's own (None: timing)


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
    """100 * 2^(-(D / `HALF_SCORE_Z`)^`SCORE_SHAPE`), rounded to 0.1: 100 at D = 0, 50 at
    `HALF_SCORE_Z`."""
    return round(100.0 * 2.0 ** (-(max(deviation_z, 0.0) / HALF_SCORE_Z) ** SCORE_SHAPE), 1)


def soft_max(z: list[float] | np.ndarray) -> float:
    """The `NORM_ORDER`-norm of the |z|: at least the largest, raised by the next largest."""
    values = np.abs(np.asarray(z, dtype=float))
    return float(np.sum(values ** NORM_ORDER) ** (1.0 / NORM_ORDER)) if values.size else 0.0


def cells_of(dev: Deviation) -> list[Cell]:
    """Every whole-stroke and (channel, phase) cell with known samples, then the timing cells,
    each with its raw z over the reference's scale of that cell (`cells`)."""
    cells = []
    offsets = dict(zip(CHANNELS, dev.offset_deg))
    for raw in raw_cells(dev.local_deg, dev.spread_deg, dev.offset_deg, dev.offset_spread_deg,
                         dev.phases, dev.duration_ratio):
        z = raw.raw_z / dev.cell_scale.get(raw.key, 1.0)
        seen = None
        if raw.channel != "timing":
            seen = round(raw.deviation + (0.0 if raw.phase == WHOLE_STROKE
                                          else float(np.nan_to_num(offsets[raw.channel]))), 3)
            z = floored_z(z, seen)
        cells.append(Cell(raw.channel, raw.phase, round(raw.deviation, 3), round(z, 3),
                          score_of(abs(z)), seen))
    return cells


def floored_z(z: float, seen_deg: float) -> float:
    """z, raised in size to |seen_deg| / `MAX_DEG_PER_Z` where that is larger (sign kept)."""
    floor = abs(seen_deg) / MAX_DEG_PER_Z
    if abs(z) >= floor:
        return z
    return float(np.copysign(floor, z if z != 0 else seen_deg))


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
    """One line per joint (and per timing cell), ranked by its cell of largest |z| (the score
    reads the same z; see the module docstring)."""
    groups: dict[str, list[Cell]] = {}
    for cell in cells:
        key = cell.channel if cell.channel != "timing" else f"timing@{cell.phase}"
        groups.setdefault(key, []).append(cell)
    worst = {key: max(group, key=lambda c: abs(c.z)) for key, group in groups.items()}
    advice = []
    for key in sorted(groups, key=lambda k: (-abs(worst[k].z), worst[k].channel,
                                             worst[k].phase)):
        if len(advice) == MAX_ADVICE or abs(worst[key].z) < ADVICE_MIN_Z:
            break
        line = (_timing_advice(len(advice) + 1, worst[key]) if worst[key].channel == "timing"
                else _angle_advice(len(advice) + 1, groups[key], worst[key].z, handedness))
        if line.kind == "timing" or abs(line.deviation) >= ADVICE_MIN_DEG:
            advice.append(line)
    return advice


def _timing_advice(priority: int, cell: Cell) -> Advice:
    longer = cell.mean_deviation > 1
    how = (f"{abs(cell.mean_deviation - 1):.0%} "
           + ("longer than the reference: make it quicker" if longer
              else "shorter than the reference: take more time over it"))
    return Advice(priority, "timing", "timing", cell.phase, "timing", cell.mean_deviation,
                  "x reference duration", cell.z, f"{PHASE_WORDS[cell.phase]}: lasts {how}")


def _angle_advice(priority: int, cells: list[Cell], z: float, handedness: str) -> Advice:
    """The line of one joint: its whole-stroke offset when every phase is off the same way,
    else the phase where the student is furthest from the target."""
    offset = next((c.mean_deviation for c in cells if c.phase == WHOLE_STROKE), 0.0)
    phases = [c for c in cells if c.phase != WHOLE_STROKE]
    most = max(phases, key=lambda c: abs(c.phase_deviation), default=None)
    same_way = offset != 0 and all(np.sign(c.phase_deviation) == np.sign(offset)
                                   for c in phases)
    where, deviation, aside = WHOLE_STROKE, offset, ""
    if most is not None and not same_way:
        where, deviation = most.phase, most.phase_deviation
    elif most is not None and abs(most.phase_deviation) >= abs(offset) + ADVICE_MIN_DEG:
        where_most = ("at contact" if most.phase == "contact"
                      else f"in the {PHASE_WORDS[most.phase]}")
        aside = f" (most {where_most}: {abs(most.phase_deviation):.0f} deg)"
    channel = cells[0].channel
    joint = body_side(channel, handedness)
    state, fix = above_below(channel, deviation)
    joins = ":" if _kind(channel) in ("lean", "tilt") else ","  # their fixes are sentences
    message = (f"{PHASE_WORDS[where]}: {joint} {abs(deviation):.0f} deg {state} than the "
               f"target{aside}{joins} {fix}")
    return Advice(priority, joint, channel, where, "angle", round(deviation, 3), "deg", z,
                  message)


def above_below(channel: str, deviation: float) -> tuple[str, str]:
    """(state, fix) words of a channel's deviation from the target (`DIRECTION_WORDS`)."""
    above, below = DIRECTION_WORDS[_kind(channel)]
    return above if deviation > 0 else below


def _kind(channel: str) -> str:
    return {"trunk_lean": "lean", "shoulder_tilt": "tilt"}.get(channel, channel.split("_")[-1])
