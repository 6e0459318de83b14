"""The teaching-effect score: a 0-100 number of a student's change between two sessions.

For each stroke class the student has scored strokes of in both the first and the last
session, the change is the mean action-correction score of that class after minus before; the
student's change D is the mean over those classes (a class counts once, however many strokes
it has), and

    teaching effect = 50 + 50 tanh(D / 20)

so no change gives 50, more improvement gives more (+10 points: 73, +20: 88, +40: 98), a
decline gives under 50, and the value stays within (0, 100). Without a class in both sessions
there is no number: the cell is empty and the reason says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

SCALE_POINTS = 20.0  # a change of this many score points gives 50 + 50 tanh(1) = 88
NO_CHANGE = 50.0


def teaching_effect(change_points: float, scale_points: float = SCALE_POINTS) -> float:
    """50 + 50 tanh(change / scale), rounded to 0.1."""
    return round(NO_CHANGE + 50.0 * math.tanh(change_points / scale_points), 1)


@dataclass(frozen=True)
class SessionChange:
    """Before and after of one student over the classes scored in both sessions."""

    classes: tuple[str, ...]
    before: float | None
    after: float | None
    reason: str = ""

    @property
    def change(self) -> float | None:
        return None if self.before is None else round(self.after - self.before, 1)

    @property
    def effect(self) -> float | None:
        return None if self.before is None else teaching_effect(self.after - self.before)


CLASSES_DIFFER = "no stroke class scored in both sessions"


def session_change(before: pd.DataFrame, after: pd.DataFrame, names: tuple[str, str]
                   ) -> SessionChange:
    """From the scored strokes (columns `label`, `score`) of two sessions named `names`."""
    for strokes, name in ((before, names[0]), (after, names[1])):
        if strokes.empty:
            return SessionChange((), None, None, f"no stroke scored in session {name!r}")
    means = [s.groupby("label")["score"].mean() for s in (before, after)]
    shared = tuple(sorted(set(means[0].index) & set(means[1].index)))
    if not shared:
        return SessionChange((), None, None,
                             f"{CLASSES_DIFFER} ({names[0]}: "
                             f"{_classes_text(before)}; {names[1]}: {_classes_text(after)})")
    return SessionChange(shared, round(float(means[0][list(shared)].mean()), 1),
                         round(float(means[1][list(shared)].mean()), 1))


def _classes_text(strokes: pd.DataFrame) -> str:
    """'b_slice 62%, forehand 81%': each class with the model's mean probability for it (just
    the classes when the table has no `probability` column)."""
    if "probability" not in strokes:
        return ", ".join(sorted(strokes.label.unique()))
    means = strokes.groupby("label")["probability"].mean()
    return ", ".join(f"{label} {p:.0%}" if np.isfinite(p) else label for label, p in means.items())
