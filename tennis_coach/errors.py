"""The one exception type the CLI turns into a single error line, and warnings for the user."""

from __future__ import annotations

import logging
from pathlib import Path

# Warnings for the user go to this logger: the CLI prints them as `tennis-coach: warning: ...`
# on stderr (none with --quiet); a library user gets Python's default handling of logging.
LOGGER = logging.getLogger("tennis_coach")


class InputError(Exception):
    """A problem with what the user gave us (a file, an option); the message names it."""

    def __init__(self, path: str | Path | None, problem: str):
        self.path = None if path is None else Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path is not None else problem)

    def __reduce__(self) -> tuple:  # picklable: it crosses process boundaries (pose, workers)
        return type(self), (self.path, self.problem)


def warn(path: str | Path | None, problem: str) -> None:
    """Tell the user about a doubtful input or result that does not stop the run."""
    LOGGER.warning("%s", problem if path is None else f"{path}: {problem}")
