"""Helpers shared by the bench scripts: where the real data is, and result files.

The scripts start Python subprocesses with `-P` (`python -P -m tennis_coach.cli ...`): without
it `-m` and `-c` put the current folder first on sys.path, so a before/after run from one
checkout's folder with PYTHONPATH=<other worktree> read the current folder's code."""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = (ROOT / ".." / "shared" / "data").resolve()
RESULTS = ROOT / "bench" / "results"
# strokes7 clips n = 1..20 tune (block folds); n = 21..35 are the development hold-out, on which
# nothing is tuned (measured once through the user path, then the shipped models use all 35)
TUNING_MAX_NUMBER = 20


def require_shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        sys.exit(f"bench: {SHARED_DATA} not found; the benchmarks need the shared real data")
    return SHARED_DATA


def save_results(name: str, results: dict) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(results, indent=2, default=float))
    return path
