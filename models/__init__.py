"""The shipped models and their cards (data package `tennis_coach.models`), and where each is,
without importing the code that reads them (so a batch can fingerprint them cheaply)."""

from importlib import resources
from pathlib import Path

STROKE_MODEL_FILE = "strokes7_ensemble.skops"
HAND_MODEL_FILE = "handedness.skops"
CONTACT_MODEL_FILE = "contact.skops"


def shipped_path(name: str) -> Path:
    """The installed path of the shipped file `name` (e.g. `STROKE_MODEL_FILE`)."""
    return Path(str(resources.files(__name__).joinpath(name)))
