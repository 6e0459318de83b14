"""The class to evaluate: one entry per clip (student, session, clip and its own options).

A roster is a CSV file with the columns `student, clip, session` and optionally `stroke`
(the class to score against), `handedness` (auto, right, left), `slow_motion` (factor, or auto:
the ball's fall gives it) and
`body_mass_kg`; clip paths are relative to the roster's folder. Or a folder with one subfolder
per student: clips directly in it take their session from the file name's first word
(`before_serve.mp4`, `after-1.mp4`, `2024-03-01_fh.mp4`; otherwise one session, "single"), and
clips in a sub-subfolder take that folder's name as session. Every problem is an InputError
naming the file and line, raised before any clip is analyzed.

Sessions are in teaching order: by date when every session name is an ISO date; otherwise
before/pre first, after/post last, and any other name in between, in the order they first
appear.
"""

from __future__ import annotations

import datetime as dt
import re
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from tennis_coach.errors import InputError

REQUIRED_COLUMNS = ("student", "clip", "session")
OPTIONAL_COLUMNS = ("stroke", "handedness", "slow_motion", "body_mass_kg")
HANDEDNESS = ("auto", "right", "left")
VIDEO_SUFFIXES = {".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg"}
KEYPOINT_SUFFIXES = {".json", ".csv"}
SINGLE_SESSION = "single"
SESSION_RANK = {"before": 0, "pre": 0, "after": 2, "post": 2}  # other names: 1
SESSION_PREFIX = re.compile(r"^(before|after|pre|post|\d{4}-\d{2}-\d{2})(?=[_\-. ])",
                            re.IGNORECASE)
MIN_BODY_MASS_KG, MAX_BODY_MASS_KG = 20.0, 250.0


@dataclass(frozen=True)
class RosterEntry:
    """One clip of one student in one session, with the options its analysis takes."""

    line: str  # where it comes from, for messages: "line 4" or a path in the folder
    student: str
    session: str
    clip: Path
    stroke: str | None = None
    handedness: str | None = None  # None: the config's (default auto, detected)
    slow_motion: float | str | None = None  # a factor, or "auto"
    body_mass_kg: float | None = None
    body_height_m: float | None = None  # standing height (the web app's students; default 1.75)


@dataclass(frozen=True)
class Roster:
    """The entries in roster order and the sessions in teaching order."""

    source: str
    entries: tuple[RosterEntry, ...]
    sessions: tuple[str, ...]

    @property
    def students(self) -> list[str]:
        """Students in the order they first appear."""
        return list(dict.fromkeys(e.student for e in self.entries))

    def sessions_of(self, student: str) -> list[str]:
        """The student's sessions in teaching order."""
        own = {e.session for e in self.entries if e.student == student}
        return [s for s in self.sessions if s in own]


def load_roster(source: str | Path | pd.DataFrame, base_dir: str | Path | None = None,
                missing_ok: bool = False) -> Roster:
    """A roster from a CSV file, a folder of student folders, or a DataFrame (paths relative
    to `base_dir`, default the working folder). `missing_ok` keeps entries whose clip does not
    exist (they get their row with the reason) instead of refusing the roster."""
    if isinstance(source, pd.DataFrame):
        name = "roster"
        entries = _table_entries(source, Path(base_dir or "."), name, missing_ok)
    else:
        path = Path(source)
        name = str(path)
        if path.is_dir():
            entries = _folder_entries(path)
        elif path.is_file():
            entries = _table_entries(_read_csv(path), path.parent, path, missing_ok)
        else:
            raise InputError(path, "roster not found (a CSV file or a folder of student folders)")
    if not entries:
        raise InputError(name, "the roster has no clip")
    return Roster(name, tuple(entries), session_order([e.session for e in entries]))


def session_order(sessions: list[str]) -> tuple[str, ...]:
    """Distinct session names in teaching order (see the module's docstring)."""
    names = list(dict.fromkeys(sessions))
    dates = [_date(s) for s in names]
    if all(d is not None for d in dates):
        return tuple(s for _, s in sorted(zip(dates, names)))
    return tuple(sorted(names, key=lambda s: SESSION_RANK.get(s.lower(), 1)))  # stable


def _date(text: str) -> dt.date | None:
    try:
        return dt.date.fromisoformat(text)
    except ValueError:
        return None


def _read_csv(path: Path) -> pd.DataFrame:
    try:
        return pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise InputError(path, "the roster is empty (expected a header: student,clip,session)"
                         ) from None
    except (pd.errors.ParserError, UnicodeDecodeError) as error:
        raise InputError(path, f"not a readable CSV roster: {str(error).strip()}") from None


def _table_entries(table: pd.DataFrame, base: Path, name: str | Path, missing_ok: bool
                   ) -> list[RosterEntry]:
    columns = [str(c).strip() for c in table.columns]
    absent = [c for c in REQUIRED_COLUMNS if c not in columns]
    if absent:
        raise InputError(name, f"missing column(s) {', '.join(absent)} (a roster has "
                               f"{', '.join(REQUIRED_COLUMNS)})")
    unknown = [c for c in columns if c not in REQUIRED_COLUMNS + OPTIONAL_COLUMNS]
    if unknown:
        raise InputError(name, f"unknown column(s) {', '.join(map(repr, unknown))} (allowed: "
                               f"{', '.join(REQUIRED_COLUMNS + OPTIONAL_COLUMNS)})")
    table = table.set_axis(columns, axis=1).astype(object).fillna("").astype(str)
    entries, seen = [], {}
    for i, row in enumerate(table.to_dict("records")):
        line = f"line {i + 2}"  # line 1 is the header
        entry = _entry(row, base, line, name)
        if not missing_ok and not entry.clip.exists():
            raise InputError(name, f"{line}: clip not found: {entry.clip}")
        if entry.clip.is_dir():
            raise InputError(name, f"{line}: clip is a folder: {entry.clip}")
        same = (entry.student, entry.session, entry.clip.resolve())
        if same in seen:
            raise InputError(name, f"{line}: duplicate of {seen[same]} (same student, session "
                                   "and clip)")
        seen[same] = line
        entries.append(entry)
    return entries


def _entry(row: dict[str, str], base: Path, line: str, name: str | Path) -> RosterEntry:
    """One CSV row, checked."""
    values = {k: v.strip() for k, v in row.items()}
    for column in REQUIRED_COLUMNS:
        if not values[column]:
            raise InputError(name, f"{line}: empty {column}")
    handedness = values.get("handedness") or None
    if handedness is not None and handedness not in HANDEDNESS:
        raise InputError(name, f"{line}: handedness must be auto, right or left, got "
                               f"{handedness!r}")
    slow: float | str | None = ("auto" if values.get("slow_motion") == "auto" else
                                _number(values.get("slow_motion", ""), "slow_motion", line, name))
    if isinstance(slow, float) and not slow > 0:
        raise InputError(name, f"{line}: slow_motion must be positive, got {slow:g}")
    mass = _number(values.get("body_mass_kg", ""), "body_mass_kg", line, name)
    if mass is not None and not MIN_BODY_MASS_KG <= mass <= MAX_BODY_MASS_KG:
        raise InputError(name, f"{line}: body_mass_kg must be within "
                               f"{MIN_BODY_MASS_KG:g}-{MAX_BODY_MASS_KG:g}, got {mass:g}")
    clip = Path(values["clip"])
    return RosterEntry(line, values["student"], values["session"],
                       clip if clip.is_absolute() else base / clip,
                       values.get("stroke") or None, handedness, slow, mass)


def _number(text: str, column: str, line: str, name: str | Path) -> float | None:
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        raise InputError(name, f"{line}: {column} must be a number, got {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise InputError(name, f"{line}: {column} must be finite, got {text!r}")
    return value


def _folder_entries(folder: Path) -> list[RosterEntry]:
    """FOLDER/<student>/<clip> (session from the file name), FOLDER/<student>/<session>/<clip>."""
    students = sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not students:
        raise InputError(folder, "no student subfolder (expected FOLDER/<student>/<clip>)")
    entries = []
    for student in students:
        for clip in sorted(student.rglob("*")):
            relative = clip.relative_to(folder)
            if not _is_clip(clip) or any(p.startswith(".") for p in relative.parts):
                continue
            depth = len(clip.relative_to(student).parts)
            if depth > 2:
                continue
            session = clip.parent.name if depth == 2 else _session_of(clip.name)
            entries.append(RosterEntry(str(relative), student.name, session, clip))
    return entries


def _is_clip(path: Path) -> bool:
    return path.is_file() and path.suffix.lower() in VIDEO_SUFFIXES | KEYPOINT_SUFFIXES


def _session_of(file_name: str) -> str:
    match = SESSION_PREFIX.match(file_name)
    return match[1].lower() if match else SINGLE_SESSION
