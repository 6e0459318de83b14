"""Classes, students, sessions and uploads in the database, every lookup scoped to its class.

A lookup of a student, session or clip takes the class it is asked under and finds nothing
(`NotFound`, a 404) when the thing belongs to another class, so guessing ids never reaches
another class's data. The values a teacher types are checked here (one-line `Invalid`).
"""

from __future__ import annotations

import datetime as dt
import json
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session as DbSession

from tennis_coach.evaluation.roster import (HANDEDNESS, MAX_BODY_MASS_KG, MIN_BODY_MASS_KG,
                                            RosterEntry)
from tennis_coach.evaluation.tasks import BatchOptions, clip_task
from tennis_coach.web.db import Analysis, Clip, SchoolClass, Session, Student, now
from tennis_coach.web.storage import DataFolder, StoredClip

MAX_TEXT = 200
MIN_HEIGHT_M, MAX_HEIGHT_M = 1.0, 2.5  # as the correction's config accepts


class NotFound(Exception):
    """No such thing in this class."""


class Invalid(Exception):
    """A value the teacher typed that cannot be used (one line)."""


def get_class(db: DbSession, class_id: int) -> SchoolClass:
    found = db.get(SchoolClass, class_id)
    if found is None:
        raise NotFound(f"class {class_id}")
    return found


def get_student(db: DbSession, class_id: int, student_id: int) -> Student:
    found = db.get(Student, student_id)
    if found is None or found.class_id != class_id:
        raise NotFound(f"student {student_id}")
    return found


def get_session(db: DbSession, class_id: int, session_id: int) -> Session:
    found = db.get(Session, session_id)
    if found is None or found.class_id != class_id:
        raise NotFound(f"session {session_id}")
    return found


def get_clip(db: DbSession, class_id: int, clip_id: int) -> Clip:
    found = db.get(Clip, clip_id)
    if found is None or found.student.class_id != class_id:
        raise NotFound(f"clip {clip_id}")
    return found


def all_classes(db: DbSession) -> list[SchoolClass]:
    return list(db.scalars(select(SchoolClass).order_by(SchoolClass.id)))


def create_class(db: DbSession, name: str) -> SchoolClass:
    created = SchoolClass(name=_text(name, "class name"), created_at=now())
    db.add(created)
    db.flush()
    return created


def add_student(db: DbSession, school_class: SchoolClass, name: str, handedness: str = "auto",
                height_m: str | float | None = None, mass_kg: str | float | None = None
                ) -> Student:
    name = _text(name, "student name")
    if any(s.name == name for s in school_class.students):
        raise Invalid(f"a student named {name!r} is already in this class")
    if handedness not in HANDEDNESS:
        raise Invalid(f"hitting hand must be auto, right or left, got {handedness!r}")
    student = Student(class_id=school_class.id, name=name, handedness=handedness,
                      height_m=_number(height_m, "height (m)", MIN_HEIGHT_M, MAX_HEIGHT_M),
                      mass_kg=_number(mass_kg, "mass (kg)", MIN_BODY_MASS_KG, MAX_BODY_MASS_KG))
    db.add(student)
    db.flush()
    return student


def add_session(db: DbSession, school_class: SchoolClass, date: str, label: str) -> Session:
    label = _text(label, "session label")
    try:
        day = dt.date.fromisoformat(date.strip()).isoformat()
    except ValueError:
        raise Invalid(f"session date must be a date (YYYY-MM-DD), got {date!r}") from None
    if any(s.label == label for s in school_class.sessions):
        raise Invalid(f"a session labelled {label!r} is already in this class")
    session = Session(class_id=school_class.id, date=day, label=label)
    db.add(session)
    db.flush()
    return session


def entry_of(student: Student, session: Session, clip_path: Any, line: str = "upload"
             ) -> RosterEntry:
    """The student's clip as a roster entry of `tennis-coach evaluate` (same options)."""
    return RosterEntry(line, student.name, session.label, clip_path, None,
                       None if student.handedness == "auto" else student.handedness, None,
                       student.mass_kg, student.height_m)


def add_upload(db: DbSession, data: DataFolder, student: Student, session: Session,
               stored: StoredClip, upload_name: str, options: BatchOptions,
               fingerprint: dict[str, Any]) -> tuple[Clip, bool]:
    """The clip row of an accepted upload, and whether its analysis is new (to queue). The
    same content with the same student options is one analysis, computed once."""
    task = clip_task(entry_of(student, session, data.clip(stored.blob)), options, fingerprint)
    if task is None:
        raise Invalid(f"{upload_name}: the stored clip cannot be read")
    analysis = db.get(Analysis, task.key)
    new = analysis is None
    if new:
        own = {"stroke": task.stroke, "handedness": task.handedness,
               "slow_motion": task.slow_motion, "body_mass_kg": task.body_mass_kg,
               "body_height_m": task.body_height_m}
        analysis = Analysis(key=task.key, blob=stored.blob, kind=stored.kind, status="queued",
                            options=json.dumps(own), created_at=now())
        db.add(analysis)
    existing = db.scalars(select(Clip).where(Clip.student_id == student.id,
                                             Clip.session_id == session.id,
                                             Clip.analysis_key == task.key)).first()
    if existing is not None:
        return existing, False
    clip = Clip(student_id=student.id, session_id=session.id, analysis_key=task.key,
                upload_name=upload_name, created_at=now())
    db.add(clip)
    db.flush()
    return clip, new


def _text(value: str, what: str) -> str:
    text = " ".join((value or "").split())
    if not text:
        raise Invalid(f"{what} is empty")
    if len(text) > MAX_TEXT:
        raise Invalid(f"{what} is longer than {MAX_TEXT} characters")
    return text


def _number(value: str | float | None, what: str, low: float, high: float) -> float | None:
    if value is None or (isinstance(value, str) and not value.strip()):
        return None
    try:
        number = float(value)
    except ValueError:
        raise Invalid(f"{what} must be a number, got {value!r}") from None
    if not low <= number <= high:
        raise Invalid(f"{what} must be within {low:g}-{high:g}, got {number:g}")
    return number
