"""TOML configuration (defaults = the paper's values, user overrides, clear errors) and the
`tennis-coach simulate` command."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from tennis_coach.cli import main
from tennis_coach.control import TrackingModel, load_config
from tennis_coach.control.trajectory import PAPER_REFERENCE
from tennis_coach.errors import InputError

SHORT_RUN = "[simulation]\nduration_s = 2.5\nsettle_s = 1.0\n"


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "params.toml"
    path.write_text(text)
    return path


def test_defaults_are_the_papers_values():
    config = load_config()
    model, paper = config.model, TrackingModel()
    for name in ("phi1_kgm2", "phi2_kgm2", "phi3_kgm2", "phi4_kgm"):
        assert getattr(model.plant, name) == getattr(paper.plant, name)
        assert getattr(model.nominal, name) == pytest.approx(0.8 * getattr(paper.plant, name))
    assert model.plant.proximal_length_m == 0.38
    assert model.controller.surface_gain_per_s == (200.0, 30.0)
    assert model.controller.switching_gain_nm is None  # Gamma from eq. 31
    assert model.observer.gain == 3000.0 and model.observer.enabled
    assert model.disturbance.coulomb_nm == (13.0, 10.0)
    assert model.disturbance.viscous_nms_per_rad == (3.0, 2.0)
    assert config.settings.duration_s == 10.0 and config.settings.step_s == 0.001
    times = np.linspace(0.0, 4.0, 9)
    assert np.allclose(config.reference.evaluate(times, 2)[0],
                       PAPER_REFERENCE.evaluate(times, 2)[0])


def test_user_file_overrides_keys(tmp_path):
    path = _write(tmp_path, '[observer]\ngain = 1500\n[controller]\nswitching = "sign"\n'
                            'gain_from_eq31 = false\nswitching_gain_nm = [40, 12.5]\n'
                            '[chain]\nnominal_scale = 0.9\n')
    model = load_config(path).model
    assert model.observer.gain == 1500
    assert model.controller.switching == "sign"
    assert model.controller.switching_gain_nm == (40, 12.5)
    assert model.nominal.phi2_kgm2 == pytest.approx(0.9 * 6.91)
    assert model.controller.surface_gain_per_s == (200.0, 30.0)  # untouched keys keep defaults


@pytest.mark.parametrize("text, problem", [
    ("[observer\ngain = 1", "not valid TOML"),
    ("[observer]\ngian = 10.0\n", "unknown key 'gian'"),
    ("[plant]\nphi1_kgm2 = 1.0\n", "unknown section [plant]"),
    ("[observer]\ngain = \"high\"\n", "must be a finite number"),
    ("[observer]\ngain = nan\n", "must be a finite number"),
    ("[simulation]\nduration_s = 1e9\n", "beyond the limit"),
    ("[admittance_study]\nduration_s = 1e9\n", "beyond the limit"),
    ("[friction]\ncoulomb_nm = [13.0]\n", "must be a list of 2 numbers"),
    ("[observer]\nenabled = 1\n", "must be true or false"),
    ("[observer]\ngain = -5.0\n", "bad parameter value"),
    ("[controller]\nswitching = \"tanh\"\n", "bad parameter value"),
    ("[chain]\nphi3_kgm2 = 50.0\n", "positive definite"),
    ("[simulation]\nstep_s = 0.0\n", "bad parameter value"),
])
def test_bad_files_raise_input_error_naming_the_problem(tmp_path, text, problem):
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as caught:
        load_config(path)
    assert caught.value.path == path and problem in caught.value.problem


def test_missing_config_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_config(tmp_path / "absent.toml")


def test_cli_simulate_figure_4_writes_png_csv_json(tmp_path):
    outdir = tmp_path / "out"
    config = _write(tmp_path, SHORT_RUN)
    completed = subprocess.run(
        [sys.executable, "-m", "tennis_coach.cli", "simulate", "--figure", "4", "-o", str(outdir),
         "--config", str(config)], capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr
    assert {p.name for p in outdir.iterdir()} == {"figure_4.png", "figure_4.csv", "figures.json"}
    assert (outdir / "figure_4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    headline = json.loads((outdir / "figures.json").read_text())["figure_4"]
    assert headline["saturation"]["max_abs_knee_error_deg"] < 0.05
    assert headline["saturation_observer_off"]["max_abs_knee_error_deg"] > \
        headline["saturation"]["max_abs_knee_error_deg"]
    header = (outdir / "figure_4.csv").read_text().splitlines()[0]
    assert header.startswith("time_s,hip_desired_deg,hip_angle_deg,hip_error_deg")


def test_cli_admittance_figure(tmp_path):
    config = _write(tmp_path, "[admittance_study]\nduration_s = 1.5\n")
    assert main(["simulate", "--figure", "8", "-o", str(tmp_path / "out"),
                 "--config", str(config)]) == 0
    headline = json.loads((tmp_path / "out" / "figures.json").read_text())["figure_8"]
    finals = [abs(v["final_correction_deg"]) for v in headline.values()]
    assert finals == sorted(finals, reverse=True)  # stiffer knee, smaller adjustment


@pytest.mark.parametrize("text", ["[observer\n", "[observer]\nbogus = 1\n"])
def test_cli_bad_config_exits_2_with_one_line(tmp_path, capsys, text):
    config = _write(tmp_path, text)
    assert main(["simulate", "--figure", "4", "-o", str(tmp_path / "out"),
                 "--config", str(config)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert err.startswith("tennis-coach: error:") and "params.toml" in err
    assert not (tmp_path / "out").exists()


def test_cli_diverging_step_exits_2(tmp_path, capsys):
    config = _write(tmp_path, "[simulation]\nduration_s = 1.0\nsettle_s = 0.5\nstep_s = 0.01\n")
    assert main(["simulate", "--figure", "4", "-o", str(tmp_path / "out"),
                 "--config", str(config)]) == 2
    assert "diverged" in capsys.readouterr().err
