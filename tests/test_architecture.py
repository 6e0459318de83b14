"""The floors of the package (docs/architecture.md): the import-linter contracts of pyproject.toml
hold, an upward import breaks them with the two modules named, no file is long, and the names
that moved keep working for a release with a DeprecationWarning."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
import warnings
from pathlib import Path

import pytest

pytest.importorskip("importlinter", reason="the contracts need import-linter (the dev extra)")

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "tennis_coach"
MAX_LINES = 420  # "about 400": one module, one job


def lint_imports(root: Path) -> subprocess.CompletedProcess:
    """`lint-imports` on the package and pyproject.toml found in `root`."""
    script = Path(sys.executable).with_name("lint-imports")
    env = {**os.environ, "PYTHONPATH": str(root)}  # the copy's package before the installed one
    return subprocess.run([str(script), "--no-cache", "--config", str(root / "pyproject.toml")],
                          cwd=root, env=env, capture_output=True, text=True, timeout=120)


def test_the_floors_hold():
    run = lint_imports(REPO)
    assert run.returncode == 0, run.stdout[-3000:]
    assert "2 kept, 0 broken" in run.stdout


@pytest.mark.parametrize("module, upward, contract, named", [
    ("kinematics.py", "from tennis_coach.analysis import analyze", "floors",
     ["tennis_coach.kinematics", "tennis_coach.analysis"]),
    ("classify/contact.py", "from tennis_coach.commands.analyze import run", "floors",
     ["tennis_coach.classify.contact", "tennis_coach.commands.analyze"]),
    ("web/api.py", "from tennis_coach.web import pages", "no import circle",
     ["tennis_coach.web", ".pages -> .api"]),
    ("segment.py", "import tennis_coach", "floors",
     ["tennis_coach.segment -> tennis_coach", "tennis_coach -> tennis_coach.analysis"]),
])
def test_an_upward_import_breaks_the_contract_and_names_both_modules(tmp_path, module, upward,
                                                                      contract, named):
    shutil.copytree(PACKAGE, tmp_path / "tennis_coach",
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", tmp_path / "pyproject.toml")
    changed = tmp_path / "tennis_coach" / module
    changed.write_text(changed.read_text() + f"\n\ndef _upward():\n    {upward}\n")
    run = lint_imports(tmp_path)
    assert run.returncode != 0
    assert "BROKEN" in run.stdout
    broken = run.stdout[run.stdout.index("Broken contracts"):]
    assert contract in broken
    assert all(name in broken for name in named), broken[-3000:]


def test_every_module_of_the_package_stands_on_a_floor():
    layers = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["importlinter"][
        "contracts"][0]["layers"]
    on_floors = {name.strip() for layer in layers for name in layer.split("|")}
    modules = {f"tennis_coach.{path.stem}" for path in PACKAGE.iterdir()
               if (path.suffix == ".py" and path.stem != "__init__")
               or (path / "__init__.py").is_file()}
    assert modules <= on_floors, f"put these on a floor in pyproject.toml: {modules - on_floors}"


def test_no_module_is_long():
    long = {str(path.relative_to(REPO)): n for path in PACKAGE.rglob("*.py")
            if (n := len(path.read_text().splitlines())) > MAX_LINES}
    assert not long, f"split by job: {long}"


def test_moved_names_still_work_with_a_deprecation_warning():
    from tennis_coach.classify import training
    from tennis_coach.classify.model_files import load_model
    from tennis_coach.datasets import discover

    with pytest.warns(DeprecationWarning, match="moved to tennis_coach.classify.model_files"):
        assert training.load_model is load_model
    with pytest.warns(DeprecationWarning, match="moved to tennis_coach.datasets"):
        assert training.discover is discover
    with pytest.raises(AttributeError):
        training.no_such_name


def test_the_shipped_stroke_model_loads_without_a_deprecation_warning():
    from tennis_coach.classify.model_files import load_model

    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        model = load_model()
    assert type(model.estimator).__module__ == "tennis_coach.classify.ensemble"
