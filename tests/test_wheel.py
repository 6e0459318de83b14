"""The package installs like a package: a wheel in a fresh virtual environment finds its
shipped model and data from any working directory (a minute or so; needs the package registry)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tennis_coach.pose.mediapipe_backend import MEDIAPIPE_VERSION

ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.install, pytest.mark.timeout(900)]


def run(*args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess:
    done = subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, f"{args}: {done.stderr[-2000:]}"
    return done


def test_wheel_in_a_fresh_venv_analyzes_from_another_folder(tmp_path):
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", ROOT, "-w", tmp_path / "dist")
    (wheel,) = (tmp_path / "dist").glob("tennis_coach-*.whl")
    run(sys.executable, "-m", "venv", tmp_path / "venv")
    python = tmp_path / "venv" / "bin" / "python"
    run(python, "-m", "pip", "install", "-q", wheel)
    run(python, "-m", "pip", "install", "-q", "--no-deps", f"mediapipe=={MEDIAPIPE_VERSION}")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code = ("import tennis_coach; from tennis_coach.synth import StrokeParams, render_stroke\n"
            "render_stroke(StrokeParams(duration_s=2.0, size=(320, 240))).truth"
            ".save('stroke.json')\nprint(tennis_coach.__file__)")
    installed = run(python, "-c", code, cwd=elsewhere).stdout.strip()
    assert Path(installed).is_relative_to(tmp_path / "venv")
    run(tmp_path / "venv" / "bin" / "tennis-coach", "analyze", "stroke.json", "-o", "out",
        cwd=elsewhere)
    result = json.loads((elsewhere / "out" / "stroke.analysis.json").read_text())
    assert result["model"] == "strokes7_ensemble.skops" and result["n_frames"] == 60
