"""Issue 4 measurements: simulation speed and the tracking model's headline numbers.

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 python bench/bench_control.py [--repeats 5]

Speed, as ratios measured in this one run (medians of `--repeats` rounds, CPU time of this
process, so another job on the machine inflates them less than wall time would; each round
runs the single trajectory several times, then the batch, so both see the same load):
- real-time factor of one 10 s trajectory at a 1 kHz step (10 s / time to simulate it);
- a batch of 1000 independent 10 s trajectories (each its own reference and start) against one;
outputs are kept every 10 steps in both (100 Hz), the time of one trajectory with every step kept
is also shown. All after a warm-up call: the compile time of the numba kernel is measured
separately, in two fresh processes sharing an empty NUMBA_CACHE_DIR (the first compiles and
writes the cache, the second loads it, as every later process does with cache=True).
Accuracy (paper parameters, 10 s, after 2 s): max tracking errors with the boundary layer, with
sgn(), and with the observer off; the observer's RMS error against the lumped disturbance and
against the friction alone; the change of the max errors when the step is halved. Results also
go to bench/results/control.json.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _shared import ROOT, save_results  # noqa: E402

from tennis_coach.control import (  # noqa: E402
    PAPER_REFERENCE, SimulationResult, SimulationSettings, Sinusoid, TrackingModel, simulate)

DURATION_S, STEP_S, SETTLE_S, BATCH = 10.0, 0.001, 2.0, 1000


def _cpu_seconds(run) -> float:
    start = time.process_time()
    run()
    return time.process_time() - start


def _batch_reference(n: int, seed: int = 0) -> Sinusoid:
    """`n` references near the paper's: offsets +-0.1 rad, amplitudes x0.8-1.2, random phases."""
    rng = np.random.default_rng(seed)
    paper = PAPER_REFERENCE
    return Sinusoid(offset=np.asarray(paper.offset) + rng.uniform(-0.1, 0.1, (n, 2)),
                    amplitude=np.asarray(paper.amplitude) * rng.uniform(0.8, 1.2, (n, 2)),
                    frequency_rad_s=paper.frequency_rad_s,
                    phase_rad=np.asarray(paper.phase_rad) + rng.uniform(0, 2 * np.pi, (n, 2)))


def measure_speed(repeats: int, singles_per_round: int = 5) -> dict[str, float]:
    model = TrackingModel()
    sparse = SimulationSettings(duration_s=DURATION_S, step_s=STEP_S, record_every=10)
    full = replace(sparse, record_every=1)
    batch_reference = _batch_reference(BATCH)
    simulate(model, batch_reference, settings=replace(sparse, duration_s=0.01))  # warm-up
    single, batch, single_full = [], [], []
    for _ in range(repeats):
        for _ in range(singles_per_round):
            single.append(_cpu_seconds(lambda: simulate(model, PAPER_REFERENCE, settings=sparse)))
            single_full.append(_cpu_seconds(
                lambda: simulate(model, PAPER_REFERENCE, settings=full)))
        batch.append(_cpu_seconds(lambda: simulate(model, batch_reference, settings=sparse)))
    one, many = statistics.median(single), statistics.median(batch)
    return {"single_s": one, "single_every_step_recorded_s": statistics.median(single_full),
            "batch_s": many, "batch_size": BATCH,
            "real_time_factor_single": DURATION_S / one,
            "batch_over_single": many / one,
            "real_time_factor_per_trajectory_in_batch": BATCH * DURATION_S / many,
            "single_runs": len(single), "batch_runs": len(batch)}


FIRST_CALL = """
import json, time
start = time.perf_counter()
from tennis_coach.control import PAPER_REFERENCE, SimulationSettings, TrackingModel, simulate
imported = time.perf_counter()
short = SimulationSettings(duration_s=0.01)
simulate(TrackingModel(), PAPER_REFERENCE, settings=short)
kernel = time.perf_counter()
simulate(TrackingModel(disturbance=lambda t, a, v: 0.0 * v), PAPER_REFERENCE, settings=short)
print(json.dumps({"import_s": imported - start, "first_call_s": kernel - imported,
                  "first_callable_disturbance_call_s": time.perf_counter() - kernel}))
"""


def measure_compile() -> dict[str, dict[str, float]]:
    """Wall seconds of the first simulate() in a fresh process: compiling, then from the cache."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        runs = [json.loads(subprocess.run([sys.executable, "-P", "-c", FIRST_CALL], env=env, cwd=ROOT,
                                          check=True, capture_output=True, text=True).stdout)
                for _ in range(2)]
    return {"compiling": runs[0], "from_cache": runs[1]}


def _max_errors(result: SimulationResult) -> list[float]:
    return result.max_abs_error_deg(after_s=SETTLE_S)[0].tolist()


def _rms(values: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(values**2, axis=0))


def measure_accuracy() -> dict[str, object]:
    paper = TrackingModel()
    settings = SimulationSettings(duration_s=DURATION_S, step_s=STEP_S)
    variants = {
        "saturation": paper,
        "sign": replace(paper, controller=replace(paper.controller, switching="sign")),
        "saturation_observer_off": replace(paper, observer=replace(paper.observer, enabled=False)),
    }
    runs = {name: simulate(model, PAPER_REFERENCE, settings=settings)
            for name, model in variants.items()}
    half = simulate(paper, PAPER_REFERENCE, settings=replace(settings, step_s=STEP_S / 2))
    results: dict[str, object] = {f"max_error_deg_{name}": _max_errors(run)
                                  for name, run in runs.items()}
    full_errors = np.array(_max_errors(runs["saturation"]))
    half_errors = np.array(_max_errors(half))
    results["max_error_change_when_step_halved"] = (np.abs(half_errors - full_errors)
                                                    / full_errors).tolist()
    for name, run in runs.items():
        if name == "saturation_observer_off":
            continue
        settled = run.time_s >= SETTLE_S
        lumped, estimate = run.lumped_disturbance_nm[0, settled], run.estimate_nm[0, settled]
        friction = run.disturbance_nm[0, settled]
        results[f"observer_{name}"] = {
            "rms_lumped_nm": _rms(lumped).tolist(),
            "rms_lumped_minus_estimate_nm": _rms(lumped - estimate).tolist(),
            "lumped_error_ratio": (_rms(lumped - estimate) / _rms(lumped)).tolist(),
            "rms_friction_minus_estimate_nm": _rms(friction - estimate).tolist(),
            "friction_error_ratio": (_rms(friction - estimate) / _rms(friction)).tolist()}
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    compile_times = measure_compile()
    for name, run in compile_times.items():
        print(f"first call in a fresh process, {name}: {run['first_call_s']:.2f} s "
              f"(import {run['import_s']:.2f} s; first call with a callable disturbance "
              f"{run['first_callable_disturbance_call_s']:.2f} s more)")
    speed = measure_speed(args.repeats)
    print(f"one 10 s trajectory at 1 kHz: {1e3 * speed['single_s']:.2f} ms CPU "
          f"(every step recorded: {1e3 * speed['single_every_step_recorded_s']:.2f} ms) -> "
          f"real-time factor {speed['real_time_factor_single']:.0f} (target >= 200)")
    print(f"batch of {BATCH}: {speed['batch_s']:.2f} s CPU -> {speed['batch_over_single']:.0f} x "
          f"one trajectory (target <= 20); per trajectory "
          f"{speed['real_time_factor_per_trajectory_in_batch']:.0f} x real time")
    accuracy = measure_accuracy()
    for name in ("saturation", "sign", "saturation_observer_off"):
        hip, knee = accuracy[f"max_error_deg_{name}"]
        print(f"max error after 2 s, {name:24s} hip {hip:.5f} deg, knee {knee:.5f} deg")
    print("max error change when the step is halved (hip, knee): "
          + ", ".join(f"{100 * c:.3f} %" for c in accuracy["max_error_change_when_step_halved"]))
    for name in ("saturation", "sign"):
        observer = accuracy[f"observer_{name}"]
        print(f"observer ({name}): RMS(d_l - d-hat) / RMS(d_l) = "
              + ", ".join(f"{100 * r:.1f} %" for r in observer["lumped_error_ratio"])
              + "; RMS(d - d-hat) / RMS(d) = "
              + ", ".join(f"{100 * r:.1f} %" for r in observer["friction_error_ratio"]))
    path = save_results("control", {"compile": compile_times, "speed": speed,
                                    "accuracy": accuracy})
    print(f"results: {path}")


if __name__ == "__main__":
    main()
