"""Long clips (issue 22): `analyze` on clips of 2, 10 and 30 minutes made from a shared rally.

The clips are made here, in /tmp (never in the repository), by copying the packets of
`rallies/demo_forehand.mp4` (647 frames of slow-motion forehands, 852x480) end to end.

Parts (each holds /tmp/heavy.lock while it measures, and only then):
- `speed`: the 2-minute clip, `analyze --workers 2` and `--workers 1`, interleaved, 3 each: wall
  time medians and ratio (target >= 1.7), strokes compared (count, contact within 1 frame,
  labels, scores within 0.5), peak memory.
- `scheduler`: the 2-minute clip, `analyze --scheduler ADDRESS` (a Dask cluster of 2 single-
  threaded worker processes, started here and kept up over the runs) and `--workers 1`,
  interleaved, 3 each: wall time medians and ratio, strokes compared as in `speed`. Peak memory
  here is the command's alone (the cluster's workers are not its children).
- `baseline`: one run of the one-process path of before on the 2-minute clip (no chunks:
  `chunk_frames` larger than the clip), its strokes compared with the chunked runs' the same way.
- `length`: the 30-minute clip once: time, frames per second, peak memory, against the 2- and
  10-minute figures (fps within 10 %, peak memory at most 1.2 x that at 2 minutes).
- `resume`: the 10-minute clip in full, then killed (SIGKILL, the whole process group) at half
  that time and run again: the rerun's time (target <= 0.6 x) and result (the same strokes).

Every run is the whole command: `python -m tennis_coach.cli analyze CLIP -o OUT --slow-motion 4
--quiet [--workers N]`, with its own chunk cache folder. Peak memory is the largest sum of the
resident memory of the command's processes (the command, its pose process and workers), sampled
every 0.2 s with psutil; `peak_single_mb` is its largest single process.

    python bench/bench_long_clips.py speed length resume baseline scheduler   # lock per part
    HEAVY_LOCK_HELD=1 flock /tmp/heavy.lock python bench/bench_long_clips.py speed length \
        --deadline 19:05
"""

from __future__ import annotations

import argparse
import fcntl
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import psutil

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _shared import ROOT, require_shared_data, save_results  # noqa: E402

CLIPS = Path(tempfile.gettempdir()) / "tennis_coach_long_clips"
LOCK = "/tmp/heavy.lock"
SOURCE = "rallies/demo_forehand.mp4"
COPIES = {"2min": 6, "10min": 28, "30min": 84}  # 647 frames (21.6 s) each
SAMPLE_S = 0.2
PARTS = ["speed", "length", "baseline", "resume", "scheduler"]  # the order they run in
FALLBACK_FPS = 30.0  # the fps a part's duration is estimated with before `speed` has run


def make_clip(name: str, copies: int) -> Path:
    """`copies` of the shared rally end to end (packets copied, nothing re-encoded)."""
    import av

    path = CLIPS / f"{name}.mp4"
    if path.exists():
        return path
    CLIPS.mkdir(parents=True, exist_ok=True)
    source = require_shared_data() / SOURCE
    tmp = path.with_suffix(".part.mp4")
    with av.open(str(tmp), "w") as out:
        stream, offset = None, 0
        for _ in range(copies):
            with av.open(str(source)) as inp:
                video = inp.streams.video[0]
                stream = stream or out.add_stream_from_template(video)
                first = video.start_time or 0  # the copies meet without a gap in time
                last = first
                for packet in inp.demux(video):
                    if packet.dts is None:
                        continue
                    last = max(last, packet.pts + packet.duration)
                    packet.pts += offset
                    packet.dts += offset
                    packet.stream = stream
                    out.mux(packet)
                offset += last - first
    tmp.rename(path)
    return path


@contextmanager
def heavy_lock():
    """The machine's shared lock for heavy work, held for one measurement (not taken again
    under `flock /tmp/heavy.lock` with HEAVY_LOCK_HELD=1: the whole run holds it)."""
    if os.environ.get("HEAVY_LOCK_HELD") == "1":
        yield
        return
    with open(LOCK, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def command(clip: Path, outdir: Path, workers: int | None, config: Path | None = None,
            scheduler: str | None = None) -> list:
    cmd = [sys.executable, "-P", "-m", "tennis_coach.cli", "analyze", str(clip), "-o", str(outdir),
           "--slow-motion", "4", "--quiet"]
    cmd += [] if workers is None else ["--workers", str(workers)]
    cmd += [] if scheduler is None else ["--scheduler", scheduler]
    return cmd + ([] if config is None else ["--config", str(config)])


def run(cmd: list, cache: Path, kill_after_s: float | None = None) -> dict:
    """Run the command; wall time, peak memory (tree sum and largest process), exit code."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "XDG_CACHE_HOME": str(cache)}
    started = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    peak_sum = peak_single = 0
    cpu_s = None
    while cpu_s is None:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:  # the command and every process it waited for (pose process, workers)
            proc.returncode = os.waitstatus_to_exitcode(status)
            cpu_s = usage.ru_utime + usage.ru_stime
            break
        sizes = _tree_rss(proc.pid)
        peak_sum, peak_single = max(peak_sum, sum(sizes)), max([peak_single, *sizes])
        if kill_after_s is not None and time.perf_counter() - started > kill_after_s:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            cpu_s = 0.0
            break
        time.sleep(SAMPLE_S)
    wall_s = time.perf_counter() - started
    _wait_tree_gone(proc.pid)
    return {"wall_s": round(wall_s, 2), "cpu_s": round(cpu_s, 2),
            "cores_busy": round(cpu_s / wall_s, 2), "peak_mb": round(peak_sum / 2**20, 1),
            "peak_single_mb": round(peak_single / 2**20, 1), "exit": proc.returncode,
            "stderr": proc.stderr.read().decode()[-2000:]}


def _tree_rss(pid: int) -> list[int]:
    try:
        root = psutil.Process(pid)
        procs = [root, *root.children(recursive=True)]
    except psutil.NoSuchProcess:
        return []
    sizes = []
    for p in procs:
        try:
            sizes.append(p.memory_info().rss)
        except psutil.NoSuchProcess:
            pass
    return sizes


def _wait_tree_gone(pgid: int, timeout_s: float = 30) -> None:
    """Wait until no process of the run's group is left (killed workers exit on their own)."""
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        if not any(_in_group(p, pgid) for p in psutil.process_iter()):
            return
        time.sleep(0.2)


def _in_group(process: psutil.Process, pgid: int) -> bool:
    try:
        return os.getpgid(process.pid) == pgid
    except (ProcessLookupError, psutil.NoSuchProcess):
        return False


def strokes_of(outdir: Path, clip: Path) -> list[dict]:
    data = json.loads((outdir / f"{clip.stem}.analysis.json").read_text())
    return [{"label": s["label"], "contact_frame": s["contact_frame"],
             "score": (s.get("correction") or {}).get("score")}
            for s in data["strokes"]]


def compare(a: list[dict], b: list[dict]) -> dict:
    """Issue 22's test of identical strokes: count, contacts within 1 frame, labels, scores
    within 0.5 points."""
    same_count = len(a) == len(b)
    pairs = list(zip(a, b))
    contact = max((abs(x["contact_frame"] - y["contact_frame"]) for x, y in pairs), default=0)
    scores = [abs(x["score"] - y["score"]) for x, y in pairs
              if x["score"] is not None and y["score"] is not None]
    labels = all(x["label"] == y["label"] for x, y in pairs)
    score_diff = max(scores, default=0.0)
    return {"count": [len(a), len(b)], "max_contact_diff_frames": contact,
            "labels_equal": labels, "max_score_diff": round(score_diff, 3),
            "identical": same_count and contact <= 1 and labels and score_diff <= 0.5}


def frames_of(clip: Path) -> int:
    import cv2

    capture = cv2.VideoCapture(str(clip))
    n_frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    capture.release()
    return n_frames


def part_speed(work: Path) -> dict:
    clip = make_clip("2min", COPIES["2min"])
    runs: dict[str, list] = {"workers_2": [], "workers_1": []}
    strokes: dict[str, list] = {"workers_2": [], "workers_1": []}
    with heavy_lock():
        for k in range(3):
            for name, workers in (("workers_2", 2), ("workers_1", 1)):
                out = work / f"speed-{name}-{k}"
                runs[name].append(run(command(clip, out, workers), work / f"cache-{name}-{k}"))
                strokes[name].append(strokes_of(out, clip))
                print(name, k, runs[name][-1]["wall_s"], "s", flush=True)
    median = {name: statistics.median(r["wall_s"] for r in rs) for name, rs in runs.items()}
    result = {"clip": str(clip), "frames": frames_of(clip), "runs": runs, "median_s": median,
              "speedup": round(median["workers_1"] / median["workers_2"], 3),
              "target_speedup": 1.7,
              "strokes_workers_1": strokes["workers_1"][0],
              "strokes_workers_2": strokes["workers_2"][0],
              "workers_2_vs_1": [compare(strokes["workers_1"][0], s)
                                 for s in strokes["workers_2"] + strokes["workers_1"][1:]]}
    return result


def part_scheduler(work: Path) -> dict:
    """The 2-minute clip's chunks as tasks on a Dask cluster of 2 workers, against --workers 1."""
    from dask.distributed import LocalCluster

    clip = make_clip("2min", COPIES["2min"])
    runs: dict[str, list] = {"scheduler": [], "workers_1": []}
    strokes: dict[str, list] = {"scheduler": [], "workers_1": []}
    with heavy_lock(), LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                    dashboard_address=":0") as cluster:
        for k in range(3):
            for name in ("scheduler", "workers_1"):
                out = work / f"dask-{name}-{k}"
                cmd = (command(clip, out, None, scheduler=cluster.scheduler_address)
                       if name == "scheduler" else command(clip, out, 1))
                runs[name].append(run(cmd, work / f"cache-dask-{name}-{k}"))
                strokes[name].append(strokes_of(out, clip))
                print(name, k, runs[name][-1]["wall_s"], "s", flush=True)
    median = {name: statistics.median(r["wall_s"] for r in rs) for name, rs in runs.items()}
    return {"clip": str(clip), "frames": frames_of(clip), "runs": runs, "median_s": median,
            "speedup": round(median["workers_1"] / median["scheduler"], 3),
            "scheduler_vs_workers_1": [compare(strokes["workers_1"][0], s)
                                       for s in strokes["scheduler"] + strokes["workers_1"][1:]]}


def part_baseline(work: Path, speed: dict | None) -> dict:
    """The path of before (one run, no chunks), its strokes against the chunked runs'."""
    clip = make_clip("2min", COPIES["2min"])
    config = work / "no_chunks.toml"
    config.write_text("[chunks]\nchunk_frames = 100000000\n")
    out = work / "baseline"
    with heavy_lock():
        measured = run(command(clip, out, 1, config), work / "cache-baseline")
    before = strokes_of(out, clip)
    result = {**measured, "strokes": len(before)}
    if speed:
        result["vs_workers_1"] = compare(before, speed["strokes_workers_1"])
        result["vs_workers_2"] = compare(before, speed["strokes_workers_2"])
    return result


def part_length(work: Path) -> dict:
    """The 30-minute clip once (default workers: one per core)."""
    clip = make_clip("30min", COPIES["30min"])
    out = work / "length-30min"
    with heavy_lock():
        measured = run(command(clip, out, None), work / "cache-30min")
    frames = frames_of(clip)
    return {**measured, "frames": frames, "fps": round(frames / measured["wall_s"], 2),
            "strokes": len(strokes_of(out, clip))}


def by_length(results: dict) -> dict:
    """Time, fps and peak memory at 2, 10 and 30 minutes (default workers), with the targets:
    fps at 30 min within 10 % of that at 2 min, peak memory at most 1.2 x."""
    table = {}
    if "speed" in results:
        speed = results["speed"]
        median_s = speed["median_s"]["workers_2"]
        table["2min"] = {"wall_s": median_s, "frames": speed["frames"],
                         "fps": round(speed["frames"] / median_s, 2),
                         "peak_mb": statistics.median(
                             r["peak_mb"] for r in speed["runs"]["workers_2"]),
                         "peak_single_mb": statistics.median(
                             r["peak_single_mb"] for r in speed["runs"]["workers_2"])}
    if "resume" in results:
        table["10min"] = {k: results["resume"]["full"][k]
                          for k in ("wall_s", "frames", "fps", "peak_mb", "peak_single_mb")}
    if "length" in results:
        table["30min"] = {k: results["length"][k]
                          for k in ("wall_s", "frames", "fps", "peak_mb", "peak_single_mb")}
    if "2min" in table and "30min" in table:
        two, thirty = table["2min"], table["30min"]
        table["fps_ratio_30_to_2"] = round(thirty["fps"] / two["fps"], 3)
        table["peak_ratio_30_to_2"] = round(thirty["peak_mb"] / two["peak_mb"], 3)
        table["peak_single_ratio_30_to_2"] = round(
            thirty["peak_single_mb"] / two["peak_single_mb"], 3)
        table["fps_within_10_percent"] = abs(table["fps_ratio_30_to_2"] - 1) <= 0.1
        table["peak_at_most_1.2x"] = table["peak_ratio_30_to_2"] <= 1.2
    return table


def part_resume(work: Path) -> dict:
    clip = make_clip("10min", COPIES["10min"])
    frames = frames_of(clip)
    with heavy_lock():
        full = run(command(clip, work / "resume-full", None), work / "cache-resume-full")
        cache = work / "cache-resume"
        killed = run(command(clip, work / "resume-run", None), cache,
                     kill_after_s=full["wall_s"] / 2)
        chunks_left = len(list(cache.rglob("*.npz")))
        rerun = run(command(clip, work / "resume-run", None), cache)
    full["frames"], full["fps"] = frames, round(frames / full["wall_s"], 2)
    return {"clip": str(clip), "full": full, "killed_after_s": killed["wall_s"],
            "chunks_kept_after_kill": chunks_left, "rerun": rerun,
            "rerun_fraction": round(rerun["wall_s"] / full["wall_s"], 3), "target": 0.6,
            "same_result": compare(strokes_of(work / "resume-full", clip),
                                   strokes_of(work / "resume-run", clip)),
            "cache_left_after_rerun": len(list(cache.rglob("*.npz")))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("parts", nargs="+", choices=PARTS)
    parser.add_argument("--deadline", default=None, metavar="HH:MM",
                        help="UTC time by which the run must end: a part that would end "
                             "later (by its estimated duration) is not started")
    args = parser.parse_args()
    results_path = ROOT / "bench" / "results" / "bench_long_clips.json"
    results = json.loads(results_path.read_text()) if results_path.exists() else {}
    work = Path(tempfile.mkdtemp(prefix="tennis_coach_long_runs_"))
    for part in sorted(args.parts, key=PARTS.index):
        if not fits(part, results, args.deadline):
            print(f"{part}: not started, it would end after {args.deadline} UTC", flush=True)
            continue
        if part == "speed":
            results["speed"] = part_speed(work)
        elif part == "resume":
            results["resume"] = part_resume(work)
        elif part == "length":
            results["length"] = part_length(work)
        elif part == "scheduler":
            results["scheduler"] = part_scheduler(work)
        else:
            results["baseline"] = part_baseline(work, results.get("speed"))
        results["by_length"] = by_length(results)
        print(json.dumps({part: _headline(results[part]), "by_length": results["by_length"]},
                         indent=1), flush=True)
        save_results("bench_long_clips", results)
    print(f"wrote {results_path}")


def fits(part: str, results: dict, deadline: str | None) -> bool:
    """Whether `part`, by its estimated duration, ends before `deadline` (UTC HH:MM)."""
    if deadline is None:
        return True
    speed = results.get("speed")
    fps = (speed["frames"] / speed["median_s"]["workers_2"]) if speed else FALLBACK_FPS
    frames = {"speed": 8.3 * 647 * COPIES["2min"], "length": 647 * COPIES["30min"],
              "baseline": 2 * 647 * COPIES["2min"], "resume": 2.6 * 647 * COPIES["10min"],
              "scheduler": 8.3 * 647 * COPIES["2min"]}
    now = time.gmtime()
    hours, minutes = map(int, deadline.split(":"))
    left_s = (hours - now.tm_hour) * 3600 + (minutes - now.tm_min) * 60 - now.tm_sec
    return frames[part] / fps * 1.05 < left_s


def _headline(part: dict) -> dict:
    return {k: v for k, v in part.items()
            if k not in ("runs", "strokes_workers_1", "strokes_workers_2", "stderr")}


if __name__ == "__main__":
    main()
