"""Shared fixtures: paths to the real data (tests skip when absent) and small generated clips."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = (ROOT / ".." / "shared" / "data").resolve()


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real data folder {SHARED_DATA} is absent (CI has it)")
    return SHARED_DATA


def write_video(path: Path, frames: list[np.ndarray], fps: float = 30.0) -> Path:
    """Write BGR frames to an MP4 with OpenCV."""
    h, w = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def run_cli(*args: str) -> subprocess.CompletedProcess:
    """Run `tennis-coach ARGS` in a fresh interpreter, as a user would."""
    return subprocess.run([sys.executable, "-m", "tennis_coach.cli", *args],
                          capture_output=True, text=True, timeout=600)
