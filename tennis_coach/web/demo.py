"""The built-in demo class (`tennis-coach serve --demo`): rendered forehands of three students
before and after a term, uploaded through the same path as a teacher's clips, so a newcomer
sees a full class, its tables and a student's progress without any footage."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

from sqlalchemy import select

from tennis_coach.synth import StrokeParams, render_stroke, write_clip

DEMO_CLASS = "Demo class (rendered clips)"
SESSIONS = (("2026-09-07", "before"), ("2026-12-14", "after"))
SIZE = (480, 360)
# student -> (hitting hand, (before, after) stroke parameters): the knees and the swing improve
STUDENTS: dict[str, tuple[str, tuple[StrokeParams, StrokeParams]]] = {
    "Ana": ("right", (StrokeParams(knee_scale=0.3, size=SIZE, seed=1),
                      StrokeParams(knee_scale=1.0, size=SIZE, seed=1))),
    "Ben": ("auto", (StrokeParams(swing_scale=0.75, size=SIZE, seed=2),
                     StrokeParams(swing_scale=0.95, size=SIZE, seed=2))),
    "Chloe": ("left", (StrokeParams(handedness="left", knee_scale=0.6, swing_scale=0.85,
                                    size=SIZE, seed=3),
                       StrokeParams(handedness="left", knee_scale=1.05, size=SIZE, seed=3))),
}


def install_demo(context: Any) -> bool:
    """Create the demo class and queue its clips, unless it exists; whether it was made."""
    from tennis_coach.web import catalog
    from tennis_coach.web.db import SchoolClass

    with context.sessions.begin() as db:
        if db.scalars(select(SchoolClass).where(SchoolClass.name == DEMO_CLASS)).first():
            return False
        school_class = catalog.create_class(db, DEMO_CLASS)
        sessions = [catalog.add_session(db, school_class, d, label) for d, label in SESSIONS]
        with tempfile.TemporaryDirectory(dir=context.data.root / "uploads") as tmp:
            for name, (hand, params) in STUDENTS.items():
                student = catalog.add_student(db, school_class, name, hand)
                for session, stroke in zip(sessions, params):
                    stored = _store(write_clip(render_stroke(stroke), Path(tmp) / name)["video"],
                                    context.data)
                    catalog.add_upload(db, context.data, student, session, stored,
                                       f"{name.lower()}_{session.label}.mp4", context.options,
                                       context.fingerprint)
    context.runner.wake()
    return True


def _store(path: Path, data: Any) -> Any:
    """A rendered clip accepted as an upload is (checked by content, named by hash)."""
    import hashlib

    from tennis_coach.web import storage

    content = path.read_bytes()
    tmp = path.with_name(path.name + ".upload")
    tmp.write_bytes(content)
    return storage.accept(tmp, hashlib.sha256(content).hexdigest(), len(content), data, path.name)
