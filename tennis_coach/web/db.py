"""The database: SQLite (WAL) through SQLAlchemy 2, with a schema version and migrations.

The schema's version is SQLite's `user_version`; `MIGRATIONS[k]` is the SQL that takes a
database from version k to k + 1, run in one transaction at start-up, so the next change to the
schema is one more entry here (never an edit of an old one). A database written by a newer
version of tennis_coach is refused (InputError) rather than changed.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path

from sqlalchemy import ForeignKey, String, create_engine, event, text
from sqlalchemy.engine import Engine
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship, sessionmaker

from tennis_coach.errors import InputError

MIGRATIONS: list[str] = [
    # 0 -> 1: classes, students, sessions, analyses (one per content key) and uploaded clips
    """
    CREATE TABLE classes (id INTEGER PRIMARY KEY, name TEXT NOT NULL, created_at TEXT NOT NULL);
    CREATE TABLE students (
        id INTEGER PRIMARY KEY, class_id INTEGER NOT NULL REFERENCES classes(id),
        name TEXT NOT NULL, handedness TEXT NOT NULL DEFAULT 'auto',
        height_m REAL, mass_kg REAL, UNIQUE (class_id, name));
    CREATE TABLE sessions (
        id INTEGER PRIMARY KEY, class_id INTEGER NOT NULL REFERENCES classes(id),
        date TEXT NOT NULL, label TEXT NOT NULL, UNIQUE (class_id, label));
    CREATE TABLE analyses (
        key TEXT PRIMARY KEY, blob TEXT NOT NULL, kind TEXT NOT NULL, status TEXT NOT NULL,
        options TEXT NOT NULL DEFAULT '{}', error TEXT NOT NULL DEFAULT '',
        created_at TEXT NOT NULL, finished_at TEXT);
    CREATE TABLE clips (
        id INTEGER PRIMARY KEY, student_id INTEGER NOT NULL REFERENCES students(id),
        session_id INTEGER NOT NULL REFERENCES sessions(id),
        analysis_key TEXT NOT NULL REFERENCES analyses(key),
        upload_name TEXT NOT NULL DEFAULT '', created_at TEXT NOT NULL,
        UNIQUE (student_id, session_id, analysis_key));
    CREATE INDEX analyses_status ON analyses(status);
    """,
]
SCHEMA_VERSION = len(MIGRATIONS)
STATUSES = ("queued", "done", "failed")


class Base(DeclarativeBase):
    """The tables of `MIGRATIONS` (mapped, never created from here)."""


class SchoolClass(Base):
    """A teacher's class."""

    __tablename__ = "classes"
    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str]
    created_at: Mapped[str]
    students: Mapped[list[Student]] = relationship(back_populates="school_class",
                                                   order_by="Student.id", lazy="selectin")
    sessions: Mapped[list[Session]] = relationship(order_by="(Session.date, Session.id)",
                                                   lazy="selectin")


class Student(Base):
    """A student: hitting hand (auto = detected), optional height and mass for the correction."""

    __tablename__ = "students"
    id: Mapped[int] = mapped_column(primary_key=True)
    class_id: Mapped[int] = mapped_column(ForeignKey("classes.id"))
    name: Mapped[str]
    handedness: Mapped[str] = mapped_column(default="auto")
    height_m: Mapped[float | None]
    mass_kg: Mapped[float | None]
    school_class: Mapped[SchoolClass] = relationship(back_populates="students")
    clips: Mapped[list[Clip]] = relationship(back_populates="student", order_by="Clip.id",
                                             lazy="selectin")


class Session(Base):
    """A lesson of the class: an ISO date and a label ("week 1", "before", ...)."""

    __tablename__ = "sessions"
    id: Mapped[int] = mapped_column(primary_key=True)
    class_id: Mapped[int] = mapped_column(ForeignKey("classes.id"))
    date: Mapped[str]
    label: Mapped[str]


class Analysis(Base):
    """One clip content with one student's options: queued, done or failed (`error`)."""

    __tablename__ = "analyses"
    key: Mapped[str] = mapped_column(String, primary_key=True)
    blob: Mapped[str]  # the stored clip's file name under clips/
    kind: Mapped[str]  # video or keypoints
    status: Mapped[str]
    options: Mapped[str] = mapped_column(default="{}")  # the ClipTask's own options, JSON
    error: Mapped[str] = mapped_column(default="")
    created_at: Mapped[str]
    finished_at: Mapped[str | None]


class Clip(Base):
    """An upload: a student's clip in a session, analyzed as `analysis`."""

    __tablename__ = "clips"
    id: Mapped[int] = mapped_column(primary_key=True)
    student_id: Mapped[int] = mapped_column(ForeignKey("students.id"))
    session_id: Mapped[int] = mapped_column(ForeignKey("sessions.id"))
    analysis_key: Mapped[str] = mapped_column(ForeignKey("analyses.key"))
    upload_name: Mapped[str] = mapped_column(default="")  # shown only, never a path
    created_at: Mapped[str]
    student: Mapped[Student] = relationship(back_populates="clips")
    session: Mapped[Session] = relationship(lazy="selectin")
    analysis: Mapped[Analysis] = relationship(lazy="selectin")


def now() -> str:
    """UTC time, ISO 8601 to the second."""
    return dt.datetime.now(dt.timezone.utc).replace(microsecond=0).isoformat()


def open_database(path: Path) -> sessionmaker:
    """The session factory of the database at `path`, created or migrated to `SCHEMA_VERSION`."""
    engine = create_engine(f"sqlite:///{path}", connect_args={"check_same_thread": False,
                                                              "timeout": 30})
    event.listen(engine, "connect", _pragmas)
    migrate(engine, path)
    return sessionmaker(engine, expire_on_commit=False)


def _pragmas(connection, _record) -> None:
    """WAL journal (readers never wait for the writer), foreign keys on."""
    cursor = connection.cursor()
    cursor.execute("PRAGMA journal_mode=WAL")
    cursor.execute("PRAGMA foreign_keys=ON")
    cursor.execute("PRAGMA synchronous=NORMAL")
    cursor.close()


def schema_version(engine: Engine) -> int:
    with engine.connect() as connection:
        return int(connection.execute(text("PRAGMA user_version")).scalar_one())


def migrate(engine: Engine, path: Path | str = "database") -> list[int]:
    """Run the migrations the database has not had, each in one transaction; their numbers."""
    version = schema_version(engine)
    if version > SCHEMA_VERSION:
        raise InputError(path, f"database schema version {version} is newer than this "
                               f"tennis_coach's ({SCHEMA_VERSION}): upgrade tennis_coach")
    done = []
    for number in range(version, SCHEMA_VERSION):
        raw = engine.raw_connection()
        try:
            cursor = raw.cursor()
            cursor.executescript(f"BEGIN; {MIGRATIONS[number]}; "
                                 f"PRAGMA user_version = {number + 1}; COMMIT;")
        except Exception:
            raw.rollback()
            raise
        finally:
            raw.close()
        done.append(number + 1)
    return done
