"""The install the README gives: a headless cv2, the pinned offline pose model, a fast CLI."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY_MODULES = ("mediapipe", "torch", "matplotlib", "cv2", "sklearn", "scipy", "numba")


def test_cv2_is_the_headless_build():
    import cv2

    info = cv2.getBuildInformation()
    gui = re.search(r"GUI:\s*(\S+)", info)
    assert gui is not None and gui.group(1).upper() == "NONE", "cv2 has a GUI backend"
    assert cv2.VideoWriter_fourcc(*"mp4v") > 0


def test_mediapipe_is_the_pinned_offline_release():
    mediapipe = pytest.importorskip("mediapipe")
    from tennis_coach.pose.mediapipe_backend import MEDIAPIPE_VERSION

    assert mediapipe.__version__ == MEDIAPIPE_VERSION
    models = Path(mediapipe.__file__).parent / "modules"
    assert (models / "pose_detection" / "pose_detection.tflite").is_file()
    assert (models / "pose_landmark" / "pose_landmark_full.tflite").is_file()


def test_pose_runs_offline_on_a_rendered_player():
    pytest.importorskip("mediapipe")
    from tennis_coach.pose.mediapipe_backend import BlazePose
    from tennis_coach.synth import StrokeParams, render_stroke

    clip = render_stroke(StrokeParams(duration_s=0.2))
    with BlazePose() as pose:
        found = [pose.process(frame) for frame in clip.frames]
    assert sum(f is not None for f in found) >= len(found) - 1


def test_help_does_not_import_heavy_modules():
    code = ("import sys; from tennis_coach.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            f"print([m for m in {HEAVY_MODULES!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_readme_commands_are_what_ci_runs():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    blocks = re.findall(r"```bash\n(.*?)```", readme, flags=re.S)
    install, test = blocks[0].strip(), blocks[1].strip()
    install_steps = install.split(" && ")
    assert install_steps[-1].startswith("tennis-coach demo")
    pip_steps = [step for step in install_steps if step.startswith("pip ")]
    assert len(pip_steps) == 2
    for step in pip_steps:  # every install step of the README, verbatim
        assert step in ci, step
    assert test in ci
    from tennis_coach.pose.mediapipe_backend import INSTALL_HINT

    assert INSTALL_HINT in install
