"""Output files: atomic writes, one run's outputs replaced together, stale temp files of killed
runs removed, output stems, output folders checked."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from tennis_coach.errors import InputError
from tennis_coach.files import OutputSet, atomic_path, check_output_dir, output_stem, write_atomic


def test_write_replaces_the_file(tmp_path):
    path = tmp_path / "out" / "a.json"
    write_atomic(path, "old")
    write_atomic(path, b"new")
    assert path.read_text() == "new"
    assert [p.name for p in path.parent.iterdir()] == ["a.json"]


def test_failed_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "a.csv"
    write_atomic(path, "old")
    with pytest.raises(RuntimeError):
        with atomic_path(path) as tmp:
            assert tmp.suffix == ".csv" and tmp.parent == tmp_path
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.csv"]


# ----- one run's outputs together, stale temp files, stems, output folders --------------------
def test_output_set_renames_all_at_the_end_and_drops_stale_siblings(tmp_path):
    write_atomic(tmp_path / "x.keypoints.json", "old")
    write_atomic(tmp_path / "x.annotated.mp4", "old video")
    with OutputSet(tmp_path, replaces=["x.keypoints.json", "x.annotated.mp4"]) as outputs:
        outputs.path("x.keypoints.json").write_text("new")
        outputs.path("x.angles.csv").write_text("new angles")
        assert (tmp_path / "x.keypoints.json").read_text() == "old"  # nothing renamed yet
        assert not (tmp_path / "x.angles.csv").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.angles.csv", "x.keypoints.json"]
    assert (tmp_path / "x.keypoints.json").read_text() == "new"


def test_output_set_keeps_the_old_run_on_error(tmp_path):
    write_atomic(tmp_path / "x.keypoints.json", "old")
    with pytest.raises(KeyboardInterrupt):
        with OutputSet(tmp_path, replaces=["x.keypoints.json"]) as outputs:
            outputs.path("x.keypoints.json").write_text("new")
            outputs.path("x.angles.csv").write_text("new")
            raise KeyboardInterrupt
    assert [p.name for p in tmp_path.iterdir()] == ["x.keypoints.json"]
    assert (tmp_path / "x.keypoints.json").read_text() == "old"


def test_temp_file_of_a_killed_run_is_removed_at_the_next_run(tmp_path):
    code = ("import os, signal, sys\n"
            "from tennis_coach.files import atomic_path\n"
            "with atomic_path(sys.argv[1]) as tmp:\n"
            "    tmp.write_text('half a video')\n"
            "    os.kill(os.getpid(), signal.SIGKILL)\n")
    killed = subprocess.run([sys.executable, "-c", code, str(tmp_path / "x.annotated.mp4")])
    assert killed.returncode == -signal.SIGKILL
    (left,) = tmp_path.iterdir()
    assert left.name.startswith(".x.annotated.tmp.")
    with atomic_path(tmp_path / "y.json") as live:  # a running process's temp file stays
        check_output_dir(tmp_path)
        assert sorted(tmp_path.iterdir()) == [live]
    assert [p.name for p in tmp_path.iterdir()] == ["y.json"]


@pytest.mark.parametrize("name, stem", [
    ("serve.mp4", "serve"), ("x.keypoints.json", "x"), ("x.keypoints.keypoints.json", "x"),
    ("x.raw_keypoints.json", "x"), ("x.analysis.json", "x"), ("x.keypoints.csv", "x"),
    ("a.b.mp4", "a.b"), ("federer.alphapose.json", "federer.alphapose"),
])
def test_output_stem(name, stem):
    assert output_stem(name) == stem


def test_check_output_dir_creates_nothing(tmp_path):
    assert check_output_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="is a file"):
        check_output_dir(tmp_path / "file")
    with pytest.raises(InputError, match="/proc"):
        check_output_dir("/proc/self/x")
    assert os.path.isdir(tmp_path)
