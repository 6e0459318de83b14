"""Batch evaluation of a class (issue 8): real-data class, speed of the batch, tracking-model
batch across cores.

    python bench/bench_evaluate.py kernel   # 1,000 trajectories on 1 and 2 threads, same run
    python bench/bench_evaluate.py class    # strokes7 + THETIS class: tables, 1 vs 2 workers,
                                            # each clip alone through `tennis-coach analyze`
    python bench/bench_evaluate.py speed    # only the 1 vs 2 workers figure of `class`

The class: 14 strokes7 professionals (2 clips per class) are the students; their "before"
session is the keypoint file of their clip with both knees and both hips moved by FAULT_DEG over
the whole clip (`bench_correction.inject`), each further away from the expert target where its
measured offset says which way that is (the other way when that would fold the joint through
straight), their "after" session the real video;
the 6 THETIS amateur clips are one-session students. Clip files derived from the data are
written under bench/results/ (never committed).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from _shared import RESULTS, ROOT, require_shared_data, save_results

FAULT_DEG = 50.0
STROKES7_NUMBERS = (3, 13)  # two clips of each of the 7 classes, from different blocks
THETIS_CLASS = {"backhand": "backhand", "foreopen": "forehand", "serkick": "serve"}
KERNEL_TRAJECTORIES = 1000
KERNEL_DURATION_S = 2.0
KERNEL_REPEATS = 3
CLI = [sys.executable, "-P", "-m", "tennis_coach.cli"]


def run_kernel() -> dict:
    """The same 1,000-trajectory batch on one thread and on two, alternately; identical?"""
    import numba

    from tennis_coach.control import (ACTIVE, PAPER_REFERENCE, SimulationSettings, TrackingModel,
                                      TwoLinkParams, simulate)

    chains = TwoLinkParams.stack([TwoLinkParams.from_segments(
        (0.38 + 0.1 * k / KERNEL_TRAJECTORIES, 0.42), 55.0 + 30.0 * k / KERNEL_TRAJECTORIES,
        chain="leg") for k in range(KERNEL_TRAJECTORIES)])
    model = TrackingModel.for_chain(chains, admittance=ACTIVE)
    human = lambda t: PAPER_REFERENCE.evaluate(t, 0)[0][:, 0] + 0.05  # noqa: E731
    settings = SimulationSettings(duration_s=KERNEL_DURATION_S, record_every=10, parallel=True)

    def run(threads: int):
        numba.set_num_threads(threads)
        started = time.perf_counter()
        result = simulate(model, PAPER_REFERENCE, human=human, settings=settings)
        return time.perf_counter() - started, result

    run(2)  # compile
    serial_start = time.perf_counter()
    serial = simulate(model, PAPER_REFERENCE, human=human,
                      settings=SimulationSettings(duration_s=KERNEL_DURATION_S, record_every=10))
    serial_s = time.perf_counter() - serial_start
    times: dict[int, list[float]] = {1: [], 2: []}
    identical = True
    for _ in range(KERNEL_REPEATS):
        for threads in (1, 2):
            elapsed, result = run(threads)
            times[threads].append(elapsed)
            identical &= bool(np.array_equal(result.angle_rad, serial.angle_rad)
                              and np.array_equal(result.torque_nm, serial.torque_nm))
    one, two = (float(np.median(times[k])) for k in (1, 2))
    out = {"trajectories": KERNEL_TRAJECTORIES, "duration_s": KERNEL_DURATION_S,
           "steps": settings.n_steps, "serial_kernel_s": round(serial_s, 3),
           "one_thread_s": [round(t, 3) for t in times[1]],
           "two_threads_s": [round(t, 3) for t in times[2]],
           "throughput_ratio": round(one / two, 3), "identical_to_serial": identical}
    print(f"  {KERNEL_TRAJECTORIES} trajectories x {settings.n_steps} steps: serial kernel "
          f"{serial_s:.2f} s; parallel, 1 thread {one:.2f} s, 2 threads {two:.2f} s (medians of "
          f"{KERNEL_REPEATS}): throughput x{one / two:.2f}; identical: {identical}")
    return out


def build_class(folder: Path) -> Path:
    """The roster of the real-data class (see the module's docstring)."""
    from tennis_coach.datasets import cached_skeleton
    from tennis_coach.correction.reference import load_library
    from tennis_coach.evaluation.synthetic import write_roster

    data = require_shared_data()
    rows, library = [], load_library()
    for label in sorted(p.name for p in (data / "strokes7").iterdir() if p.is_dir()):
        for number in STROKES7_NUMBERS:
            clip = data / "strokes7" / label / f"{label}{number}.mp4"
            skeleton = cached_skeleton(clip, ROOT / ".cache")
            faulted = _inject_faults(skeleton, label, library)
            before = folder / f"{clip.stem}_faulted.keypoints.json"
            faulted.save(before)
            student = f"pro_{clip.stem}"
            rows.append({"student": student, "clip": before.name, "session": "before",
                         "stroke": label})
            rows.append({"student": student, "clip": str(clip), "session": "after",
                         "stroke": label})
    for clip in sorted((data / "thetis_clips").glob("*.*")):
        kind = next((v for k, v in THETIS_CLASS.items() if k in clip.stem), None)
        if kind is not None:
            rows.append({"student": f"amateur_{clip.stem.split('_')[0]}", "clip": str(clip),
                         "session": "after", "stroke": kind})
    return write_roster(folder / "roster.csv", rows)


def _inject_faults(skeleton, label: str, library):
    """Both knees and hips FAULT_DEG further from the target for the whole clip (see the
    module's docstring). The legs, not the arms: a rotated forearm moves the wrist, whose path
    the segmenter follows, so the "before" stroke would be found at another contact."""
    from bench_correction import FAULT_JOINTS, inject, score

    from tennis_coach.correction.chains import CHANNELS
    from tennis_coach.kinematics import clean, to_right_handed

    clean_run, _ = score(skeleton, label, library)
    hitting = to_right_handed(clean(skeleton)[0])[1]
    for side in ("right", "left"):
        for joint in ("hip", "knee"):
            _, _, channel, flex_sign, _ = FAULT_JOINTS[joint]
            if side != hitting:
                channel = channel.replace("right_", "left_")
            offset = (clean_run.deviation.offset_deg[CHANNELS.index(channel)]
                      if channel and clean_run.scored else np.nan)
            away = np.sign(offset) * flex_sign if np.isfinite(offset) and offset else 1.0
            for direction in (away, -away):
                moved = inject(skeleton, side, joint, (0, skeleton.n_frames), FAULT_DEG,
                               direction)
                if moved is not None:
                    skeleton = moved
                    break
    return skeleton


def _evaluate(roster: Path, outdir: Path, workers: int) -> float:
    shutil.rmtree(outdir, ignore_errors=True)
    started = time.perf_counter()
    subprocess.run(CLI + ["evaluate", str(roster), "-o", str(outdir), "--workers", str(workers),
                          "--quiet"], check=True)
    return time.perf_counter() - started


def _analyze_alone(clips: pd.DataFrame, outdir: Path, report: bool) -> list[float]:
    """Wall time of `tennis-coach analyze` on each clip, as a user runs it (one process each)."""
    times = []
    for row in clips.itertuples():
        started = time.perf_counter()
        subprocess.run(CLI + ["analyze", row.path, "-o", str(outdir), "--stroke", row.stroke,
                              "--quiet"] + (["--report"] if report else []), check=True)
        times.append(time.perf_counter() - started)
    return times


def _class_roster() -> tuple[Path, Path, pd.DataFrame]:
    folder = RESULTS / "evaluate_class"
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir(parents=True)
    roster = build_class(folder)
    entries = pd.read_csv(roster)
    entries["path"] = [str(p if Path(p).is_absolute() else folder / p) for p in entries["clip"]]
    return folder, roster, entries


def _speed(folder: Path, roster: Path, n: int) -> tuple[float, float]:
    """Wall time of the whole batch on 1 worker, then on 2 (fresh output folders)."""
    one = _evaluate(roster, folder / "one_worker", 1)
    two = _evaluate(roster, folder / "two_workers", 2)
    print(f"  {n} clips: 1 worker {one:.1f} s, 2 workers {two:.1f} s: ratio {two / one:.2f}")
    return one, two


def run_speed() -> dict:
    """Only the 1 vs 2 workers figure (for a moment when the machine is otherwise idle)."""
    folder, roster, entries = _class_roster()
    one, two = _speed(folder, roster, len(entries))
    return {"clips": len(entries), "one_worker_s": round(one, 2), "two_workers_s": round(two, 2),
            "ratio_two_over_one": round(two / one, 3)}


def _analyze_in_one_process(clips: pd.DataFrame) -> float:
    """Wall time of the same analyses and report pages in one process, one after the other
    (what a worker does, without Dask, hashing or storing): a fresh interpreter, timed from
    its start."""
    script = ("import sys, time, pandas as pd\n"
              "started = time.perf_counter()\n"
              "import tennis_coach\n"
              "from tennis_coach.report.html_report import report_html\n"
              "from tennis_coach.classify.model_files import load_model\n"
              "model = load_model()\n"
              "for row in pd.read_csv(sys.argv[1]).itertuples():\n"
              "    report_html(tennis_coach.analyze(row.path, model, stroke_class=row.stroke))\n"
              "print(time.perf_counter() - started)\n")
    listing = RESULTS / "evaluate_class" / "in_process.csv"
    clips[["path", "stroke"]].to_csv(listing, index=False)
    done = subprocess.run([sys.executable, "-P", "-c", script, str(listing)], check=True,
                          capture_output=True, text=True)
    return float(done.stdout.split()[-1])


def run_class() -> dict:
    folder, roster, entries = _class_roster()
    n = len(entries)
    one, two = _speed(folder, roster, n)
    alone = _analyze_alone(entries, folder / "alone", report=True)
    per_clip = one / n
    print(f"  per clip: batch (1 worker) {per_clip:.2f} s, `tennis-coach analyze --report` "
          f"alone {np.mean(alone):.2f} s: overhead {per_clip / np.mean(alone) - 1:+.1%}")
    loop_s = _analyze_in_one_process(entries)
    print(f"  the same analyses and pages in one plain process: {loop_s:.1f} s, "
          f"{loop_s / n:.2f} s per clip: the batch's overhead over it {one / loop_s - 1:+.1%}")
    tables = {d: {name: pd.read_csv(folder / d / name) for name in
                  ("table1_action_correction.csv", "table2_teaching_effect.csv")}
              for d in ("one_worker", "two_workers")}
    same_tables = all(tables["one_worker"][k].equals(tables["two_workers"][k])
                      for k in tables["one_worker"])
    matches = _compare_with_alone(folder, entries)
    table2 = tables["one_worker"]["table2_teaching_effect.csv"]
    injected = table2[table2.student.str.startswith("pro_")]
    positive = int((injected.teaching_effect > 50).sum())
    print(f"  teaching effect > 50 for {positive} of {len(injected)} injected-fault students "
          f"({injected.teaching_effect.isna().sum()} without a number); tables of 1 and 2 "
          f"workers identical: {same_tables}; clips whose scores equal `analyze` alone: "
          f"{matches['equal']} of {matches['compared']}")
    print(pd.read_csv(folder / "one_worker" / "summary.csv").to_string(index=False))
    clips = pd.read_csv(folder / "one_worker" / "clips.csv")
    return {"clips": n, "one_worker_s": round(one, 2), "two_workers_s": round(two, 2),
            "ratio_two_over_one": round(two / one, 3), "batch_per_clip_s": round(per_clip, 3),
            "analyze_alone_mean_s": round(float(np.mean(alone)), 3),
            "overhead": round(per_clip / float(np.mean(alone)) - 1, 4),
            "one_process_loop_s": round(loop_s, 2),
            "overhead_over_one_process_loop": round(one / loop_s - 1, 4),
            "same_tables_1_2_workers": same_tables, "equal_to_alone": matches,
            "injected_positive_effect": positive, "injected_students": len(injected),
            "teaching_effect": injected.set_index("student").teaching_effect.to_dict(),
            "failed_clips": clips[clips.status != "ok"][["clip", "status"]].to_dict("records"),
            "summary": pd.read_csv(folder / "one_worker" / "summary.csv").to_dict("records")}


def _compare_with_alone(folder: Path, entries: pd.DataFrame) -> dict:
    """Every stroke's score and advice of the batch against `analyze` alone's JSON."""
    from tennis_coach.files import output_stem

    batch = pd.read_csv(folder / "one_worker" / "clips.csv", dtype=str, keep_default_na=False)
    equal = compared = 0
    for row, path in zip(batch.itertuples(), entries["path"]):
        alone = folder / "alone" / f"{output_stem(path)}.analysis.json"
        if row.status != "ok" or not alone.exists():
            continue
        strokes = json.loads(alone.read_text())["strokes"]
        scores = ";".join(f"{s['correction']['score']:.1f}" for s in strokes
                          if s["correction"] and s["correction"]["status"] == "scored")
        compared += 1
        equal += scores == str(row.scores)
    return {"compared": compared, "equal": equal}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["kernel", "class", "speed", "all"])
    args = parser.parse_args()
    results = {"load_average_before": os.getloadavg()}
    if args.what in ("kernel", "all"):
        results["kernel"] = run_kernel()
    if args.what in ("class", "all"):
        results["class"] = run_class()
    if args.what == "speed":
        results["speed"] = run_speed()
    results["load_average_after"] = os.getloadavg()  # the machine is shared: others' load
    print(f"  load average (1, 5, 15 min) before {results['load_average_before']}, after "
          f"{results['load_average_after']}")
    print(f"saved {save_results(f'evaluate_{args.what}', results)}")


if __name__ == "__main__":
    main()
