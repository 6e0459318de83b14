"""A batch killed mid-run (SIGKILL of `tennis-coach evaluate`) and run again: no clip is
computed twice, nothing half-written is read back, no worker outlives the command, and the
tables equal those of a run that was never interrupted."""

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import psutil

from conftest import run_cli
from tennis_coach.evaluation.store import ClipStore
from tennis_coach.evaluation.synthetic import LIBRARY_NAME, write_synthetic_class

TABLES = ("table1_action_correction.csv", "table2_teaching_effect.csv", "summary.csv")


def _args(roster: Path, outdir: Path, workers: int) -> list[str]:
    """`tennis-coach evaluate`'s arguments for the roster's class."""
    return ["evaluate", str(roster), "-o", str(outdir), "--workers", str(workers),
            "--reference", str(roster.parent / LIBRARY_NAME), "--quiet"]


def _kill_when_stored(roster: Path, outdir: Path, n_stored: int) -> tuple[int, list[int]]:
    """Start the command, SIGKILL it once `n_stored` clips are stored; returns how many were
    stored when it died and the pids of its worker processes."""
    command = [sys.executable, "-m", "tennis_coach.cli", *_args(roster, outdir, 1)]
    process = subprocess.Popen(command, stderr=subprocess.PIPE)
    store = outdir / ".clips"
    deadline = time.monotonic() + 120
    while len(list(store.glob("*.json"))) < n_stored:
        assert process.poll() is None, process.stderr.read().decode()
        assert time.monotonic() < deadline, "the batch stored too few clips"
        time.sleep(0.02)
    workers = [p.pid for p in psutil.Process(process.pid).children(recursive=True)]
    process.send_signal(signal.SIGKILL)
    process.wait()
    return len(list(store.glob("*.json"))), workers


def _gone(pids: list[int], timeout_s: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        alive = [p for p in pids if psutil.pid_exists(p)
                 and psutil.Process(p).status() != psutil.STATUS_ZOMBIE]
        if not alive:
            return True
        time.sleep(0.1)
    return False


def test_killed_batch_resumes_without_computing_a_clip_twice(tmp_path):
    roster = write_synthetic_class(tmp_path / "class", n_students=3)
    n_clips = len(pd.read_csv(roster))
    killed = tmp_path / "killed"
    stored, workers = _kill_when_stored(roster, killed, 2)
    assert 2 <= stored < n_clips, "the kill did not come mid-run"
    assert workers and _gone(workers), "worker processes outlived the killed command"
    before_rerun = set(ClipStore(killed).computed_keys())
    assert not (killed / "table1_action_correction.csv").exists()

    assert run_cli(*_args(roster, killed, 1)).returncode == 0  # again, as a user would
    run = json.loads((killed / "evaluation.json").read_text())
    assert not set(run["computed"]) & before_rerun  # finished clips were not recomputed
    assert set(run["reused"]) == before_rerun
    keys = ClipStore(killed).computed_keys()
    assert len(keys) == len(set(keys)) == n_clips  # each clip computed exactly once

    clean = tmp_path / "clean"
    assert run_cli(*_args(roster, clean, 1)).returncode == 0
    for name in TABLES:
        assert (killed / name).read_text() == (clean / name).read_text(), name
    resumed, fresh = (pd.read_csv(d / "clips.csv").drop(columns="time_s")
                      for d in (killed, clean))
    pd.testing.assert_frame_equal(resumed, fresh)
    assert not [p for p in killed.rglob(".*.tmp.*")]
