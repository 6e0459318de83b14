"""Shared fixtures: paths to the real data (tests skip when absent) and small generated clips."""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = (ROOT / ".." / "shared" / "data").resolve()

# A standing figure in body units (torso = 1): u to the player's right, v up from the pelvis.
STANDING_BODY = {
    "nose": (0.0, 1.35), "left_eye": (-0.05, 1.4), "right_eye": (0.05, 1.4),
    "left_ear": (-0.1, 1.37), "right_ear": (0.1, 1.37),
    "left_shoulder": (-0.4, 1.0), "right_shoulder": (0.4, 1.0),
    "left_elbow": (-0.5, 0.55), "left_wrist": (-0.45, 0.15),
    "left_hip": (-0.2, 0.0), "right_hip": (0.2, 0.0), "left_knee": (-0.25, -0.9),
    "right_knee": (0.25, -0.9), "left_ankle": (-0.3, -1.8), "right_ankle": (0.3, -1.8),
}


# Files with the longest tests (`--durations`, 10 s or more), collected first: on every core the
# long ones start early and the short ones fill in at the end, instead of one long test running
# alone after the rest.
LONG_FIRST = ("test_evaluate_resume.py", "test_notebook.py", "test_slow_motion.py",
              "test_web_server.py", "test_evaluate_video.py", "test_evaluate_scheduler.py",
              "test_web_browser.py", "test_wheel.py", "test_evaluate.py",
              "test_classify_shared_data.py", "test_pipeline_synthetic.py", "test_long_clips.py")


def pytest_configure(config: pytest.Config) -> None:
    """On a fresh checkout, compile the tracking model's numba kernel once, before the test
    processes start: each process that needs it would otherwise compile it at the same time
    (about 15 s of a core each) until one of them has written numba's cache."""
    kernel_cache = ROOT / "tennis_coach" / "control" / "__pycache__"
    if hasattr(config, "workerinput") or any(kernel_cache.glob("kernel.*.nbi")):
        return  # an xdist worker (the controller did it), or compiled before
    from tennis_coach.correction.target import warm_up

    warm_up()


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The tests of `LONG_FIRST` files first, in that order; the others as collected."""
    rank = {name: k for k, name in enumerate(LONG_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))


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


def run_cli(*args: str, fresh: bool = False) -> subprocess.CompletedProcess:
    """`tennis-coach ARGS`: its exit code, stdout and stderr. Run in this process through
    `cli.main` (made to be called so: it gives the logger back, and turns every failure into
    one line and an exit code, so an uncaught exception fails the test), or with `fresh` in a
    new interpreter, as a user's shell runs it. A new interpreter costs seconds of imports
    and model loading; the bad-input bench (`bench/bench_bad_input.py`) runs every case so."""
    if fresh:
        return subprocess.run([sys.executable, "-m", "tennis_coach.cli", *args],
                              capture_output=True, text=True, timeout=600)
    from tennis_coach.cli import main

    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        try:
            code = main(list(args))
        except SystemExit as stop:  # the parser's usage errors
            code = stop.code if isinstance(stop.code, int) else int(stop.code is not None)
    return subprocess.CompletedProcess(["tennis-coach", *args], code, stdout.getvalue(),
                                       stderr.getvalue())
