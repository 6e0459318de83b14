"""The package installs like a package: its wheel in a fresh virtual environment finds its
shipped model and data from any working directory.

The fresh environment holds the wheel alone; its dependencies are read from the environment the
tests run in (a `.pth` file adds that environment's site-packages after the venv's own), so the
test checks what the wheel ships without downloading and installing numpy, scipy, torch... again
(`.ci/run` installs those from the registry in its own fresh venv), and builds the wheel with
this environment's setuptools (no isolated build environment to download)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
pytestmark = [pytest.mark.install, pytest.mark.timeout(300)]
# what the wheel is not built from (the rest of the checkout is copied to build it)
NOT_BUILT = (".git", ".venv", ".ci-venv", ".cache", "build", "bench", "tests", "notebooks", "docs",
             "out", "demo_out", "__pycache__", "*.egg-info")


def run(*args: str | Path, cwd: Path | None = None) -> subprocess.CompletedProcess:
    done = subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, f"{args}: {done.stderr[-2000:]}"
    return done


def test_wheel_in_a_fresh_venv_analyzes_from_another_folder(tmp_path):
    source = tmp_path / "source"  # a copy: setuptools builds in the tree (`build/`), not here
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(*NOT_BUILT))
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", source,
        "-w", tmp_path / "dist")
    (wheel,) = (tmp_path / "dist").glob("tennis_coach-*.whl")
    run(sys.executable, "-m", "venv", "--without-pip", tmp_path / "venv")
    python = tmp_path / "venv" / "bin" / "python"
    venv_site = Path(run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"
                         ).stdout.strip())
    # the dependencies: this environment's packages, but not its editable tennis_coach
    (venv_site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run(sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-compile",
        "--target", venv_site, wheel)
    (venv_site / "bin").rename(tmp_path / "venv" / "wheel_bin")  # pip --target puts scripts here
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code = ("import tennis_coach; from tennis_coach.synth import StrokeParams, stroke_truth\n"
            "stroke_truth(StrokeParams(duration_s=2.0, size=(320, 240)))"
            ".save('stroke.json')\nprint(tennis_coach.__file__)")
    installed = run(python, "-c", code, cwd=elsewhere).stdout.strip()
    assert Path(installed).is_relative_to(tmp_path / "venv")
    run(python, "-m", "tennis_coach.cli", "analyze", "stroke.json", "-o", "out", cwd=elsewhere)
    result = json.loads((elsewhere / "out" / "stroke.analysis.json").read_text())
    assert result["model"] == "strokes7_ensemble.skops" and result["n_frames"] == 60
