"""The shipped expert reference library (data package `tennis_coach.references`), and where it
is, without importing the correction that reads it."""

from importlib import resources
from pathlib import Path

LIBRARY_FILE = "strokes7.json"


def shipped_path(name: str = LIBRARY_FILE) -> Path:
    """The installed path of the shipped file `name` (default: the library)."""
    return Path(str(resources.files(__name__).joinpath(name)))
