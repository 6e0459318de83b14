"""What one clip's analysis depends on: the batch's options, the roster entry, and its key.

A clip's key is a hash of its content and of everything that changes its analysis (the package
version and its source files, the stroke model's and reference library's bytes, the config
file's bytes, the mode, and the entry's stroke, handedness, slow motion and body mass), so a
finished clip is found again by any later run with the same inputs, whatever its path or roster
line, and an upgraded program computes it anew.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from tennis_coach.evaluation.roster import RosterEntry
from tennis_coach.files import file_digest
from tennis_coach.version import __version__



@dataclass(frozen=True)
class BatchOptions:
    """The options every clip of the batch shares (those of `tennis-coach analyze`)."""

    model: Path | None = None  # stroke model (default: the shipped one)
    reference: Path | None = None  # reference library (default: the shipped one)
    config: Path | None = None  # TOML config ([pose], [kinematics], [correction] ...)
    mode: str | None = None  # tracking-model mode of the target (default: the config's)
    body_mass_kg: float | None = None  # for students without their own in the roster

    def fingerprint(self) -> dict[str, Any]:
        """What of these options the results depend on (files by content)."""
        # the shipped files' paths, without importing the stages that read them (scikit-learn
        # and scipy: about 2.5 s of every `evaluate` and `serve` start)
        from tennis_coach.models import (CONTACT_MODEL_FILE, HAND_MODEL_FILE, STROKE_MODEL_FILE,
                                         shipped_path)
        from tennis_coach.references import shipped_path as shipped_reference

        return {"version": __version__, "code": code_digest(),
                "model": file_digest(self.model or shipped_path(STROKE_MODEL_FILE)),
                "hand_model": file_digest(shipped_path(HAND_MODEL_FILE)),
                "contact_model": file_digest(shipped_path(CONTACT_MODEL_FILE)),
                "reference": file_digest(self.reference or shipped_reference()),
                "config": None if self.config is None else file_digest(self.config),
                "mode": self.mode, "body_mass_kg": self.body_mass_kg}


@dataclass(frozen=True)
class ClipTask:
    """One clip to analyze, as a worker receives it (plain, picklable values)."""

    key: str
    clip: str
    options: BatchOptions
    stroke: str | None
    handedness: str | None
    slow_motion: float | str | None  # a factor, or "auto"
    body_mass_kg: float | None
    body_height_m: float | None = None  # the student's standing height (default: the config's)


@lru_cache(maxsize=1)
def code_digest() -> str:
    """sha256 of the package's source and config files, in path order."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.suffix in (".py", ".toml")):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def clip_task(entry: RosterEntry, options: BatchOptions, fingerprint: dict[str, Any]
              ) -> ClipTask | None:
    """The entry's task keyed by content and options; None when its clip cannot be read."""
    try:
        content = file_digest(entry.clip)
    except OSError:
        return None
    own = {"stroke": entry.stroke, "handedness": entry.handedness,
           "slow_motion": entry.slow_motion, "body_mass_kg": entry.body_mass_kg}
    if entry.body_height_m is not None:  # only when given: the keys of earlier rosters stay
        own["body_height_m"] = entry.body_height_m
    text = json.dumps({"clip": content, "options": fingerprint, "entry": own}, sort_keys=True)
    key = hashlib.sha256(text.encode()).hexdigest()[:32]
    return ClipTask(key, str(entry.clip), options, **own)


def describe(options: BatchOptions) -> dict[str, Any]:
    """The options as JSON-ready values, for the run's record."""
    return {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(options).items()}
