"""The class tables from the roster and the clips' records (pure functions of both).

- `clips_table`: one row per roster entry: status, strokes found and scored, labels, scores,
  the strokes the stroke model is unsure of (with their two likeliest classes), the warnings
  the clip's analysis gave (`tennis-coach analyze` prints them; a worker keeps them here),
  why strokes were not scored (or why none was found: a clip too short to hold one says so),
  seconds taken (of the run that computed the clip), and the clip's report page.
- `table1`: per student, the action-correction score: the mean over the scored strokes of the
  student's last session, the mean of each joint's score over those strokes, and the most
  frequent advice (same phase, joint and direction) with how many strokes got it.
- `table2`: per student, the score before (first session) and after (last session) over the
  stroke classes of both, the change and the teaching effect (`teaching.py`); a student with
  one session has empty cells and the reason.
- `summary_table`: n, mean, SD, min and max of each score column, like the paper's tables.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
import pandas as pd

from tennis_coach.classify.confidence import is_uncertain, uncertain_text
from tennis_coach.evaluation.roster import Roster, RosterEntry
from tennis_coach.evaluation.teaching import session_change

NO_JOINT = "no score: every joint was left out"
STROKE_COLUMNS = ["student", "session", "line", "clip", "label", "probability", "uncertain",
                  "score", "joint_scores", "advice"]


def clips_table(roster: Roster, records: list[dict[str, Any] | None],
                reports: list[str | None]) -> pd.DataFrame:
    """One row per roster entry (`records` and `reports` in roster order)."""
    rows = []
    for entry, record, report in zip(roster.entries, records, reports):
        strokes = _strokes(record)
        scored = [s for s in strokes if _scored(s)]
        rows.append({"line": entry.line, "student": entry.student, "session": entry.session,
                     "clip": str(entry.clip), "status": _status(entry, record),
                     "strokes": len(strokes), "scored": len(scored),
                     "labels": ";".join(s["correction"]["label"] if s["correction"]
                                        else s["label"] for s in strokes),
                     "scores": ";".join(f"{s['correction']['score']:.1f}" for s in scored),
                     "uncertain": ";".join(f"#{k + 1} {uncertain_text(_probabilities(s))}"
                                           for k, s in enumerate(strokes) if _uncertain(s)),
                     "not_scored": _not_scored(record, strokes),
                     "warnings": "" if record is None else "; ".join(record.get("warnings") or []),
                     "time_s": None if record is None else record.get("elapsed_s"),
                     "report": report or ""})
    return pd.DataFrame(rows)


def stroke_table(roster: Roster, records: list[dict[str, Any] | None]) -> pd.DataFrame:
    """One row per scored stroke of the roster."""
    rows = [{"student": e.student, "session": e.session, "line": e.line, "clip": str(e.clip),
             "label": s["correction"]["label"],
             "probability": _probabilities(s).get(s["correction"]["label"], float("nan")),
             "uncertain": _uncertain(s), "score": s["correction"]["score"],
             "joint_scores": s["correction"]["joint_scores"],
             "advice": s["correction"]["advice"]}
            for e, record in zip(roster.entries, records) for s in _strokes(record)
            if _scored(s)]
    return pd.DataFrame(rows, columns=STROKE_COLUMNS)


def table1(roster: Roster, strokes: pd.DataFrame) -> pd.DataFrame:
    """Table 1: the action-correction score of every student (last session)."""
    rows = []
    for number, student in enumerate(roster.students, start=1):
        session = roster.sessions_of(student)[-1]
        own = strokes[(strokes.student == student) & (strokes.session == session)]
        row: dict[str, Any] = {"number": number, "student": student, "session": session,
                               "strokes_scored": len(own)}
        row["action_correction_score"] = _mean(own.score)
        row.update({f"score_{joint}": value for joint, value in _joint_means(own).items()})
        row["most_frequent_advice"], row["advice_strokes"] = _most_frequent_advice(own)
        row["reason"] = "" if len(own) else f"no stroke scored in session {session!r}"
        rows.append(row)
    table = pd.DataFrame(rows)
    first = ["number", "student", "session", "strokes_scored", "action_correction_score"]
    joints = sorted(c for c in table.columns if c.startswith("score_"))
    return table[first + joints + ["most_frequent_advice", "advice_strokes", "reason"]]


def table2(roster: Roster, strokes: pd.DataFrame) -> pd.DataFrame:
    """Table 2: the teaching effect of every student between the first and last session."""
    rows = []
    for number, student in enumerate(roster.students, start=1):
        sessions = roster.sessions_of(student)
        row: dict[str, Any] = {"number": number, "student": student,
                               "session_before": sessions[0], "session_after": sessions[-1]}
        if len(sessions) < 2:
            row.update(session_before="", classes="", score_before=None, score_after=None,
                       change=None, teaching_effect=None,
                       reason=f"one session only ({sessions[0]}): no change to measure")
        else:
            own = strokes[strokes.student == student]
            change = session_change(own[own.session == sessions[0]],
                                    own[own.session == sessions[-1]],
                                    (sessions[0], sessions[-1]))
            row.update(classes=";".join(change.classes), score_before=change.before,
                       score_after=change.after, change=change.change,
                       teaching_effect=change.effect, reason=change.reason)
        rows.append(row)
    return pd.DataFrame(rows, columns=["number", "student", "session_before", "session_after",
                                       "classes", "score_before", "score_after", "change",
                                       "teaching_effect", "reason"])


def summary_table(first: pd.DataFrame, second: pd.DataFrame) -> pd.DataFrame:
    """n, mean, SD (n - 1), min and max of the tables' score columns."""
    columns = {"action_correction_score": first["action_correction_score"],
               **{c: second[c] for c in ("score_before", "score_after", "change",
                                         "teaching_effect")}}
    rows = []
    for name, values in columns.items():
        values = pd.to_numeric(values, errors="coerce").dropna()
        rows.append({"quantity": name, "n": len(values), "mean": _round(values.mean()),
                     "sd": _round(values.std(ddof=1)), "min": _round(values.min()),
                     "max": _round(values.max())})
    return pd.DataFrame(rows)


def fault_counts(strokes: pd.DataFrame) -> pd.DataFrame:
    """How many strokes got advice on each joint in each phase (joints x phases)."""
    pairs = Counter((item["joint"], item["phase"]) for advice in strokes.advice
                    for item in {(a["joint"], a["phase"]): a for a in advice}.values())
    if not pairs:
        return pd.DataFrame()
    table = pd.Series(pairs).unstack(fill_value=0)
    return table.loc[table.sum(axis=1).sort_values(ascending=False).index]


def _strokes(record: dict[str, Any] | None) -> list[dict[str, Any]]:
    if record is None or record.get("analysis") is None:
        return []
    return record["analysis"]["strokes"]


def _probabilities(stroke: dict[str, Any]) -> dict[str, float]:
    return stroke.get("probabilities") or {}


def _uncertain(stroke: dict[str, Any]) -> bool:
    """The stroke model was unsure of the class (a record without probabilities: not known)."""
    return bool(_probabilities(stroke)) and is_uncertain(_probabilities(stroke))


def _scored(stroke: dict[str, Any]) -> bool:
    """Scored with a number (a stroke whose every joint was left out has none)."""
    correction = stroke["correction"]
    return (bool(correction) and correction["status"] == "scored"
            and np.isfinite(correction["score"]))


def _not_scored(record: dict[str, Any] | None, strokes: list[dict[str, Any]]) -> str:
    """Why the clip's strokes were not scored (distinct reasons), or why none was found (a clip
    too short to hold one says so)."""
    if record is None or record.get("analysis") is None:
        return ""
    if not strokes:
        return record["analysis"].get("no_stroke_reason") or "no stroke found"
    reasons = [(s["correction"]["reason"] or NO_JOINT) if s["correction"] else "no correction"
               for s in strokes if not _scored(s)]
    return "; ".join(dict.fromkeys(reasons))


def _status(entry: RosterEntry, record: dict[str, Any] | None) -> str:
    if record is None:
        return f"{entry.clip}: clip not found or not readable"
    return record["status"]


def _joint_means(strokes: pd.DataFrame) -> dict[str, float | None]:
    table = pd.DataFrame(list(strokes.joint_scores))
    return {joint.replace(" ", "_"): _mean(table[joint]) for joint in table.columns}


def _most_frequent_advice(strokes: pd.DataFrame) -> tuple[str, str]:
    """The advice given to most strokes (same phase, joint, kind and direction), the one of
    the largest deviation as its text, and "k of n" strokes; ("", "") without advice."""
    seen: dict[tuple, list[dict[str, Any]]] = {}
    for advice in strokes.advice:
        for key, item in {_advice_key(a): a for a in advice}.items():
            seen.setdefault(key, []).append(item)
    if not seen:
        return "", ""
    key = max(seen, key=lambda k: (len(seen[k]), max(abs(a["z"]) for a in seen[k])))
    example = max(seen[key], key=lambda a: abs(a["z"]))
    return example["message"], f"{len(seen[key])} of {len(strokes)}"


def _advice_key(item: dict[str, Any]) -> tuple:
    return item["phase"], item["joint"], item["kind"], bool(np.sign(item["deviation"]) > 0)


def _mean(values: pd.Series) -> float | None:
    values = pd.to_numeric(values, errors="coerce").dropna()
    return _round(values.mean()) if len(values) else None


def _round(value: float) -> float | None:
    return None if value is None or not np.isfinite(value) else round(float(value), 1)
