"""The one exception type the CLI turns into a single error line."""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """A problem with what the user gave us (a file, an option); the message names it."""

    def __init__(self, path: str | Path | None, problem: str):
        self.path = None if path is None else Path(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}" if self.path is not None else problem)
