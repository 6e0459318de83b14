"""What the pages show, from the database and the clip store, through the same table code as
`tennis-coach evaluate` (`evaluation.api.class_tables`, `write_outputs`, `teaching`).

A class's finished clips are a `Roster` (student, session label, stored clip, the student's
options) with their records in roster order, and sessions in the class's date order, so the
tables are those `evaluate` gives for the same clips.
"""

from __future__ import annotations

import hashlib
import json
import threading
from collections import Counter
from pathlib import Path
from typing import Any

import pandas as pd

from tennis_coach.evaluation.roster import Roster
from tennis_coach.evaluation.store import ClipStore
from tennis_coach.web.catalog import entry_of
from tennis_coach.web.db import Clip, SchoolClass, Student
from tennis_coach.web.storage import DataFolder

CSV_TABLES = {"table1": "table1_action_correction.csv", "table2": "table2_teaching_effect.csv",
              "clips": "clips.csv", "summary": "summary.csv"}


class Records:
    """The clip store's records, read once each (a record never changes under its key), and
    the tables computed from them, kept by what they depend on (`memo`)."""

    MEMO_SIZE = 64

    def __init__(self, store: ClipStore):
        self.store = store
        self._cache: dict[str, dict[str, Any]] = {}
        self._memo: dict[tuple, Any] = {}
        self._lock = threading.Lock()

    def memo(self, key: tuple, compute: Any) -> Any:
        """`compute()` once per key (the oldest forgotten past `MEMO_SIZE`)."""
        with self._lock:
            if key in self._memo:
                return self._memo[key]
        value = compute()
        with self._lock:
            self._memo[key] = value
            while len(self._memo) > self.MEMO_SIZE:
                self._memo.pop(next(iter(self._memo)))
        return value

    def get(self, key: str) -> dict[str, Any] | None:
        with self._lock:
            found = self._cache.get(key)
        if found is None:
            found = self.store.get(key)
            if found is not None:
                with self._lock:
                    self._cache[key] = found
        return found


def finished(clips: list[Clip], records: Records) -> list[tuple[Clip, dict[str, Any]]]:
    """The clips whose analysis has a stored record, with it."""
    pairs = [(clip, records.get(clip.analysis_key)) for clip in clips
             if clip.analysis.status in ("done", "failed")]
    return [(clip, record) for clip, record in pairs if record is not None]


def roster_of(school_class: SchoolClass, pairs: list[tuple[Clip, dict[str, Any]]],
              data: DataFolder) -> Roster | None:
    """The finished clips as an `evaluate` roster (None without any)."""
    if not pairs:
        return None
    entries = tuple(entry_of(clip.student, clip.session, data.clip(clip.analysis.blob),
                             f"clip {clip.id}") for clip, _ in pairs)
    used = {e.session for e in entries}
    sessions = tuple(s.label for s in school_class.sessions if s.label in used)
    return Roster(f"class {school_class.name}", entries, sessions)


def class_clips(school_class: SchoolClass) -> list[Clip]:
    return [clip for student in school_class.students for clip in student.clips]


def class_tables(school_class: SchoolClass, records: Records, data: DataFolder
                 ) -> dict[str, pd.DataFrame] | None:
    """Table 1, Table 2, clips, summary and strokes of the class's finished clips (computed
    again only when they change)."""
    from tennis_coach.evaluation.api import class_tables as tables_of

    pairs = finished(class_clips(school_class), records)
    roster = roster_of(school_class, pairs, data)
    if roster is None:
        return None
    return records.memo(("class", school_class.id, _stamp(pairs)), lambda: tables_of(
        roster, [record for _, record in pairs], [None] * len(pairs)))


def _stamp(pairs: list[tuple[Clip, dict[str, Any]]]) -> str:
    """What a class's or student's tables depend on: the finished clips, their keys, students
    and sessions (names, options, order)."""
    return hashlib.sha256(json.dumps(
        [(c.id, c.analysis_key, c.session.label, c.session.date, c.student.name)
         for c, _ in pairs] + [[(s.label, s.date) for s in pairs[0][0].student.school_class
                                .sessions] if pairs else []]).encode()).hexdigest()


def class_report(school_class: SchoolClass, records: Records, data: DataFolder) -> Path | None:
    """The class report page (`evaluate`'s report.html), written again when clips changed."""
    from tennis_coach.evaluation.api import REPORT_FILE, write_outputs

    pairs = finished(class_clips(school_class), records)
    roster = roster_of(school_class, pairs, data)
    if roster is None:
        return None
    folder = data.class_folder(school_class.id)
    stamp = _stamp(pairs)
    stamp_file = folder / "clips.sha256"
    if not (stamp_file.exists() and stamp_file.read_text() == stamp
            and (folder / REPORT_FILE).exists()):
        folder.mkdir(parents=True, exist_ok=True)
        write_outputs(roster, [r for _, r in pairs], records.store, folder,
                      {"roster": roster.source, "clips": stamp})
        from tennis_coach.files import write_atomic

        write_atomic(stamp_file, stamp)
    return folder / REPORT_FILE


def student_strokes(student: Student, records: Records, data: DataFolder) -> pd.DataFrame:
    """The student's scored strokes (`tables.stroke_table`), sessions in class order."""
    from tennis_coach.evaluation.tables import STROKE_COLUMNS, stroke_table

    pairs = finished(student.clips, records)
    roster = roster_of(student.school_class, pairs, data)
    if roster is None:
        return pd.DataFrame(columns=STROKE_COLUMNS)
    return records.memo(("student", student.id, _stamp(pairs)),
                        lambda: stroke_table(roster, [r for _, r in pairs]))


def session_scores(student: Student, strokes: pd.DataFrame) -> list[dict[str, Any]]:
    """Per session of the class (date order): strokes scored, mean score, mean joint scores."""
    rows = []
    for session in student.school_class.sessions:
        own = strokes[strokes.session == session.label]
        joints = pd.DataFrame(list(own.joint_scores)) if len(own) else pd.DataFrame()
        rows.append({"session": session, "n": len(own),
                     "score": _mean(own.score) if len(own) else None,
                     "joints": {j: _mean(joints[j]) for j in joints.columns}})
    return rows


def recurring_advice(strokes: pd.DataFrame) -> list[dict[str, Any]]:
    """Advice on the same joint and phase in most (over half) of the strokes, most first."""
    counts: Counter = Counter()
    examples: dict[tuple[str, str], dict[str, Any]] = {}
    for advice in strokes.advice:
        for key, item in {(a["joint"], a["phase"]): a for a in advice}.items():
            counts[key] += 1
            if key not in examples or abs(item["z"]) > abs(examples[key]["z"]):
                examples[key] = item
    n = len(strokes)
    return [{"joint": joint, "phase": phase, "count": count, "of": n,
             "message": examples[(joint, phase)]["message"]}
            for (joint, phase), count in counts.most_common() if count * 2 > n]


def teaching_between(strokes: pd.DataFrame, before: str, after: str) -> dict[str, Any]:
    """Score before and after, change and teaching effect between two sessions (as Table 2)."""
    from tennis_coach.evaluation.teaching import session_change

    change = session_change(strokes[strokes.session == before],
                            strokes[strokes.session == after], (before, after))
    return {"before": before, "after": after, "classes": ", ".join(change.classes),
            "score_before": change.before, "score_after": change.after,
            "change": change.change, "effect": change.effect, "reason": change.reason}


def student_export(student: Student, records: Records, data: DataFolder) -> dict[str, Any]:
    """Everything the student page shows, JSON-ready."""
    strokes = student_strokes(student, records, data)
    return {"student": {"name": student.name, "handedness": student.handedness,
                        "height_m": student.height_m, "mass_kg": student.mass_kg},
            "sessions": [{"date": r["session"].date, "label": r["session"].label, "n": r["n"],
                          "score": r["score"], "joint_scores": r["joints"]}
                         for r in session_scores(student, strokes)],
            "recurring_advice": recurring_advice(strokes),
            "clips": [{"id": clip.id, "session": clip.session.label, "file": clip.upload_name,
                       "status": clip.analysis.status, "error": clip.analysis.error,
                       "analysis": (records.get(clip.analysis_key) or {}).get("analysis")}
                      for clip in student.clips]}


def student_csv(student: Student, records: Records, data: DataFolder) -> str:
    """One row per scored stroke: session, clip, class, score, joint scores, first advice."""
    strokes = student_strokes(student, records, data)
    rows = [{"student": r.student, "session": r.session, "clip": r.line, "label": r.label,
             "score": r.score, **{f"score_{j.replace(' ', '_')}": v
                                  for j, v in r.joint_scores.items()},
             "first_advice": r.advice[0]["message"] if r.advice else ""}
            for r in strokes.itertuples()]
    return pd.DataFrame(rows).to_csv(index=False)


def _mean(values: pd.Series) -> float | None:
    values = pd.to_numeric(values, errors="coerce").dropna()
    return round(float(values.mean()), 1) if len(values) else None
