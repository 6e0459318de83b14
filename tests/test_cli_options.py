"""Options and config checked before any work, one precedence rule, and the CLI's conventions
(--version, --debug and --quiet after the subcommand, help for every option)."""

from __future__ import annotations

import argparse
import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from conftest import run_cli
from tennis_coach.cli import _build_parser, main
from tennis_coach.errors import InputError
from tennis_coach.commands.pose import run_pose_command
from tennis_coach.pipeline import detection_warning, PoseOptions
from tennis_coach.pose import SkeletonSequence
from tennis_coach.synth import StrokeParams, stroke_truth


@pytest.fixture(scope="module")
def truth() -> SkeletonSequence:
    return stroke_truth(StrokeParams(duration_s=1.0, size=(320, 240)))


@pytest.fixture
def keypoints(tmp_path, truth) -> Path:
    return truth.save(tmp_path / "stroke.json")


def one_error_line(capsys, *words: str) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("tennis-coach: error: "), err
    for word in words:
        assert word in err, err
    return err


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# ----- values refused up front -----------------------------------------------------------------
@pytest.mark.parametrize("args, words", [
    (["--cutoff-hz", "0"], ["--cutoff-hz", "positive"]),
    (["--cutoff-hz", "-3"], ["--cutoff-hz", "positive"]),
    (["--cutoff-hz", "inf"], ["--cutoff-hz", "finite"]),
    (["--cutoff-hz", "nan"], ["--cutoff-hz", "nan"]),
    (["--cutoff-hz", "15"], ["stroke.json", "Nyquist frequency 15 Hz"]),
    (["--slow-motion", "4", "--cutoff-hz", "59.9"], []),  # 120 fps real time: accepted
    (["--slow-motion", "inf"], ["--slow-motion", "finite"]),
    (["--slow-motion", "nan"], ["--slow-motion"]),
    (["--slow-motion", "0"], ["--slow-motion", "positive"]),
    (["--start", "-5"], ["--start", ">= 0"]),
    (["--start", "40", "--end", "10"], ["--end", "after --start (40)"]),
    (["--start", "400"], ["stroke.json", "no frame numbered in [400, end)"]),
])
def test_pose_options(tmp_path, capsys, keypoints, args, words):
    outdir = tmp_path / "out"
    code = main(["pose", str(keypoints), "-o", str(outdir), *args])
    if not words:
        assert code == 0
        return
    assert code == 2
    one_error_line(capsys, *words)
    assert not outdir.exists()


@pytest.mark.parametrize("text, words", [
    ('[pose]\nuse_crop = "no"\n', ["use_crop must be true or false"]),
    ("[pose]\nuse_crop = 0\n", ["use_crop must be true or false"]),
    ("[pose]\nhandedness = true\n", ["handedness must be a quoted string"]),
    ('[pose]\nhandedness = "both"\n', ["handedness must be"]),
    ("[kinematics]\ncutoff_hz = nan\n", ["cutoff_hz must be a finite number"]),
    ("[kinematics]\ncutoff_hz = 0\n", ["cutoff_hz must be positive"]),
    ("[kinematics]\ncutoff_hz = 16.0\n", ["stroke.json", "Nyquist"]),
    ("[kinematics]\nhampel_window = 7.5\n", ["hampel_window must be an integer"]),
    ("[pose]\nslow_motion = -1\n", ["slow_motion must be positive"]),
])
def test_config_values_are_type_checked(tmp_path, capsys, keypoints, text, words):
    config = write(tmp_path / "c.toml", text)
    outdir = tmp_path / "out"
    assert main(["pose", str(keypoints), "-o", str(outdir), "--config", str(config)]) == 2
    err = one_error_line(capsys, *words)
    assert "Nyquist" in err or "c.toml" in err
    assert not outdir.exists()


def test_start_end_select_frame_numbers_of_a_keypoint_file(tmp_path, truth):
    later = truth.replace(frame_index=truth.frame_index + 100).save(tmp_path / "late.json")
    options = PoseOptions.from_config(None, start_frame=110, end_frame=120)
    summary = run_pose_command(later, tmp_path / "out", options, progress=False)
    assert summary["frames"] == 10
    frames = json.loads(Path(summary["files"]["keypoints_json"]).read_text())["frame_index"]
    assert frames == list(range(110, 120))


# ----- precedence: defaults < config file < command line ---------------------------------------
@pytest.fixture
def captured(monkeypatch) -> dict:
    """Replace the commands' entry points by recorders of what the CLI gives them."""
    import tennis_coach.commands.analyze
    import tennis_coach.commands.pose

    seen: dict = {}
    monkeypatch.setattr(tennis_coach.commands.pose, "run_pose_command",
                        lambda clip, outdir, options, **kw: seen.update(options=options))
    monkeypatch.setattr(tennis_coach.commands.analyze, "run_analyze_command",
                        lambda clip, outdir, model, handedness, options, *a, **kw:
                        seen.update(options=options, handedness=handedness))
    return seen


CONFIG = ('[pose]\nuse_crop = false\nhandedness = "left"\nslow_motion = 2.0\n'
          "[kinematics]\ncutoff_hz = 4.0\n")


@pytest.mark.parametrize("command", ["pose", "analyze"])
def test_config_values_reach_the_stage(tmp_path, captured, keypoints, command):
    config = write(tmp_path / "c.toml", CONFIG)
    assert main([command, str(keypoints), "-o", str(tmp_path), "--config", str(config)]) == 0
    options = captured["options"]
    assert options.use_crop is False and options.handedness == "left"
    assert options.slow_motion == 2.0 and options.kinematics.cutoff_hz == 4.0
    if command == "analyze":
        assert captured["handedness"] == "left"


@pytest.mark.parametrize("command", ["pose", "analyze"])
def test_command_line_wins_over_the_config(tmp_path, captured, keypoints, command):
    config = write(tmp_path / "c.toml", CONFIG)
    extra = ["--cutoff-hz", "5"] if command == "pose" else []
    assert main([command, str(keypoints), "-o", str(tmp_path), "--config", str(config),
                 "--right-handed", "--slow-motion", "3", *extra]) == 0
    options = captured["options"]
    assert options.handedness == "right" and options.slow_motion == 3.0
    assert options.use_crop is False  # not given: the config's value
    assert options.kinematics.cutoff_hz == (5.0 if command == "pose" else 4.0)


def test_simulate_config_value_reaches_the_figure(tmp_path):
    config = write(tmp_path / "c.toml", "[admittance_study]\nduration_s = 1.25\n")
    assert main(["simulate", "--figure", "8", "-o", str(tmp_path / "o"),
                 "--config", str(config), "--quiet"]) == 0
    last_time_s = (tmp_path / "o" / "figure_8.csv").read_text().strip().splitlines()[-1]
    assert float(last_time_s.split(",")[0]) == pytest.approx(1.25, abs=0.01)


def test_simulate_refuses_a_huge_duration(tmp_path, capsys):
    config = write(tmp_path / "c.toml", "[simulation]\nduration_s = 1e9\n")
    assert main(["simulate", "-o", str(tmp_path / "o"), "--config", str(config)]) == 2
    one_error_line(capsys, "c.toml", "beyond the limit")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("args, words", [
    (["--blocks", "2"], ["--blocks", "at least 3"]),
    (["--particles", "0"], ["--particles", "at least 1"]),
    (["--cnn-epochs", "0"], ["--cnn-epochs", "at least 1"]),
    (["--shots-per-match", "0"], ["--shots-per-match", "at least 1"]),
])
def test_train_options(tmp_path, capsys, args, words):
    for label in ("a", "b"):
        (tmp_path / "data" / label).mkdir(parents=True)
    assert main(["train", str(tmp_path / "data"), "-o", str(tmp_path / "m.skops"), *args]) == 2
    one_error_line(capsys, *words)


# ----- output folders --------------------------------------------------------------------------
@pytest.mark.parametrize("command", ["pose", "analyze", "simulate", "demo"])
def test_output_path_that_is_a_file(tmp_path, capsys, keypoints, command):
    blocker = write(tmp_path / "taken", "a file")
    clip = [] if command in ("simulate", "demo") else [str(keypoints)]
    assert main([command, *clip, "-o", str(blocker / "sub")]) == 2
    one_error_line(capsys, "is a file, not a folder")


@pytest.mark.parametrize("outdir", ["/proc/tennis", "/sys/tennis"])
def test_output_under_proc_or_sys(capsys, keypoints, outdir):
    assert main(["pose", str(keypoints), "-o", outdir]) == 2
    one_error_line(capsys, "cannot be under /proc, /sys or /dev")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into read-only folders")
def test_output_folder_not_writable(tmp_path, capsys, keypoints):
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)
    assert main(["pose", str(keypoints), "-o", str(locked / "out")]) == 2
    one_error_line(capsys, "not writable")


def test_video_option_on_keypoints_refused_before_any_file(tmp_path, capsys, keypoints):
    assert main(["pose", str(keypoints), "-o", str(tmp_path / "out"), "--video"]) == 2
    one_error_line(capsys, "--video needs a video input")
    assert not (tmp_path / "out").exists()


# ----- conventions -----------------------------------------------------------------------------
def test_version(capsys):
    from tennis_coach import __version__

    with pytest.raises(SystemExit) as exit_info:
        main(["--version"])
    assert exit_info.value.code == 0 and capsys.readouterr().out.strip() == \
        f"tennis-coach {__version__}"


def test_debug_after_the_subcommand_shows_the_error(tmp_path):
    with pytest.raises(InputError, match="not found"):
        main(["pose", str(tmp_path / "absent.mp4"), "-o", str(tmp_path / "o"), "--debug"])


def _parsers(parser: argparse.ArgumentParser, name: str = "tennis-coach"):
    yield name, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for sub_name, sub in action.choices.items():
                yield from _parsers(sub, f"{name} {sub_name}")


def test_every_option_has_help():
    missing = [f"{name} {action.option_strings or action.dest}"
               for name, parser in _parsers(_build_parser()) for action in parser._actions
               if not action.help and not isinstance(action, argparse._SubParsersAction)]
    assert missing == []


def test_every_subcommand_takes_debug_and_quiet():
    for name, parser in _parsers(_build_parser()):
        if name != "tennis-coach":
            assert {"--debug", "--quiet"} <= set(parser._option_string_actions), name


def _sparse(truth: SkeletonSequence, keep: int) -> SkeletonSequence:
    points = truth.points.copy()
    points[keep:, :, :2] = np.nan
    return truth.replace(points=points)


def test_low_detection_rate_warns_and_quiet_silences_it(tmp_path, capsys, truth):
    path = _sparse(truth, 3).save(tmp_path / "far.json")
    assert main(["pose", str(path), "-o", str(tmp_path / "o")]) == 0
    captured = capsys.readouterr()
    message = "skeleton found in 3 of 30 frames: player too small or out of view"
    assert captured.err.strip() == f"tennis-coach: warning: {path}: {message}"
    summary = json.loads((tmp_path / "o" / "far.summary.json").read_text())
    assert summary["warning"] == message
    assert main(["pose", str(path), "-o", str(tmp_path / "o"), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


def test_detection_warning_rule():
    assert detection_warning(44, 90) is not None
    assert detection_warning(45, 90) is None
    assert detection_warning(0, 0) is None


def test_odd_file_names_and_absurd_coordinates_raise_no_library_warning(tmp_path, truth):
    data = truth.to_json_dict()
    data["points"][5][5][:2] = [1e308, 1e308]
    data["points"][6][5][:2] = [-1e308, -1e308]
    path = tmp_path / "日本語 $x$ 100%.json"
    path.write_text(json.dumps(data))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        summary = run_pose_command(path, tmp_path / "o", PoseOptions(), progress=False)
    assert Path(summary["files"]["angles_png"]).is_file()


def test_pose_on_its_own_output_keeps_the_stem(tmp_path, keypoints):
    outdir = tmp_path / "out"
    first = run_pose_command(keypoints, outdir, PoseOptions(), progress=False)
    again = run_pose_command(Path(first["files"]["keypoints_json"]), outdir, PoseOptions(),
                             progress=False)
    assert again["files"] == first["files"]
    assert sorted(p.name for p in outdir.iterdir()) == sorted(
        f"stroke{suffix}" for suffix in (".keypoints.json", ".keypoints.csv", ".angles.csv",
                                         ".raw_keypoints.json", ".angles.png", ".summary.json"))
    assert json.loads(Path(again["files"]["keypoints_json"]).read_text())["cleaned"] is True
    assert again["cleaning_summary"].startswith("input already cleaned")


def test_cleaned_keypoints_are_not_cleaned_again(tmp_path, keypoints):
    from tennis_coach.pose import load_keypoints

    first = run_pose_command(keypoints, tmp_path / "a", PoseOptions(), progress=False)
    once = load_keypoints(first["files"]["keypoints_json"])
    second = run_pose_command(Path(first["files"]["keypoints_json"]), tmp_path / "b",
                              PoseOptions(), progress=False)
    twice = load_keypoints(second["files"]["keypoints_json"])
    np.testing.assert_array_equal(twice.points, once.points)


def test_skeleton_without_size_is_refused(tmp_path, capsys, truth):
    points = truth.points.copy()
    points[..., :2] = 100.0  # every joint at one point
    path = truth.replace(points=points).save(tmp_path / "dot.json")
    assert main(["pose", str(path), "-o", str(tmp_path / "o")]) == 2
    one_error_line(capsys, "dot.json", "no size")


@pytest.mark.parametrize("args, problem", [
    (["pose", "clip.mp4", "-o", "out", "--start", "abc"], "invalid int value: 'abc'"),
    (["analyze", "clip.mp4"], "the following arguments are required: -o/--outdir"),
    (["bogus"], "invalid choice: 'bogus'"),
])
def test_a_usage_mistake_is_one_error_line(args, problem):
    done = run_cli(*args)
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert done.stderr.startswith("tennis-coach: error: ") and problem in done.stderr
