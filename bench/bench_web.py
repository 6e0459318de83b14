"""The web app under load (issue 21): 30 clips uploaded at once through the HTTP API.

    python bench/bench_web.py            # 30 rendered clips, 2 workers
    python bench/bench_web.py --clips 8  # a quicker look

Figures (printed, and written to bench/results/web_load.json):
- every upload finishes, and each clip's analysis equals `tennis_coach.analyze` with the
  options of `tennis-coach analyze` on the clip alone (one process, clips one after another;
  three of them also through the `tennis-coach analyze` command itself);
- the time from the first upload to the last result, against `tennis-coach evaluate` on a
  roster of the same clips with the same workers (wall time of the command), interleaved,
  `--repeats` times each (medians), with the CPU seconds of the server and of its workers;
- page loads while the clips run: a bounded loop of GET requests to 127.0.0.1 (class, student
  and clip pages, the index and the status API, in turn), median and 95th percentile;
- the site's Table 1 and Table 2 against evaluate's.
The clips are rendered forehands (`tennis_coach.synth`, 2 s at 30 fps, 320x240) of 10 students
in 3 sessions, with varied knees, swing and placement; they are written under bench/results/.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pandas as pd

from _shared import RESULTS, ROOT, save_results

sys.path.insert(0, str(ROOT / "tests"))
from web_support import Server, make_class, upload  # noqa: E402

CLI = [sys.executable, "-P", "-m", "tennis_coach.cli"]
SESSIONS = ("before", "week 2", "after")
MAX_PAGE_REQUESTS = 3000
PAGE_PAUSE_S = 0.2  # five page loads a second: a class of teachers clicking, not a flood


def render_clips(folder: Path, n: int) -> list[dict]:
    """n rendered forehands: (student, session, path), 10 students x 3 sessions at most."""
    from tennis_coach.synth import StrokeParams, render_stroke, write_clip

    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(21)
    plan = []
    for k in range(n):
        student, session = f"student {k % 10 + 1:02d}", SESSIONS[(k // 10) % len(SESSIONS)]
        params = StrokeParams(size=(320, 240), seed=k, knee_scale=float(rng.uniform(0.2, 1.2)),
                              swing_scale=float(rng.uniform(0.8, 1.1)),
                              position=(float(rng.uniform(0.4, 0.6)), 0.5))
        path = write_clip(render_stroke(params), folder / f"clip{k:02d}")["video"]
        plan.append({"student": student, "session": session, "clip": str(path)})
    return plan


def run_site(plan: list[dict], data: Path, workers: int) -> dict:
    """Upload every clip at once; time to the last result; page loads meanwhile."""
    server = Server(data, "--workers", str(workers))
    try:
        client = server.client
        class_id, _, _ = make_class(client, "Load", "student 01", ())
        students = {"student 01": int(client.get(f"/classes/{class_id}").text.split(
            f"/classes/{class_id}/students/")[1].split('"')[0])}
        for name in sorted({p["student"] for p in plan} - set(students)):
            made = client.post(f"/classes/{class_id}/students", data={"name": name})
            students[name] = int(made.headers["location"].rsplit("/", 1)[1])
        for k, label in enumerate(SESSIONS):
            client.post(f"/classes/{class_id}/sessions", data={"date": f"2026-0{k + 1}-01",
                                                               "label": label})
        page = client.get(f"/classes/{class_id}/students/{students['student 01']}").text
        ids = sorted(int(i) for i in set(re.findall(r"/sessions/(\d+)/clips", page)))
        sessions = dict(zip(SESSIONS, ids))
        started = time.perf_counter()
        clip_ids = _upload_all(server.url, class_id, students, sessions, plan)
        latencies: list[tuple[str, float]] = []
        stop = threading.Event()
        urls = [f"/classes/{class_id}", f"/classes/{class_id}/students/{students['student 01']}",
                f"/classes/{class_id}/clips/{clip_ids[0]}", "/",
                f"/api/classes/{class_id}/clips/{clip_ids[-1]}"]
        loop = threading.Thread(target=_page_loop, args=(server.url, urls, latencies, stop))
        loop.start()
        statuses = _wait_all(client, class_id, clip_ids)
        elapsed = time.perf_counter() - started
        cpu_s = _cpu_s(server.process.pid)
        stop.set()
        loop.join()
        exported = _analyses(client, class_id, students, clip_ids)
        tables = {name: client.get(f"/classes/{class_id}/export/{name}.csv").text
                  for name in ("table1", "table2")}
    finally:
        server.stop()
        server.kill()
    times = [t for _, t in latencies]
    return {"elapsed_s": round(elapsed, 2), **cpu_s, "statuses": [s["status"] for s in statuses],
            "errors": [s["error"] for s in statuses if s["status"] != "done"],
            "page_requests": len(times),
            "page_median_ms": round(1000 * statistics.median(times), 1) if times else None,
            "page_p95_ms": round(1000 * float(np.percentile(times, 95)), 1) if times else None,
            "page_max_ms": round(1000 * max(times), 1) if times else None,
            "per_page_median_ms": {u: round(1000 * statistics.median(
                [t for v, t in latencies if v == u]), 1) for u in urls
                if any(v == u for v, _ in latencies)},
            "analyses": exported, "tables": tables}


def _cpu_s(pid: int) -> dict[str, float]:
    """CPU seconds so far of the server process and of its children (the Dask workers)."""
    import psutil

    server = psutil.Process(pid)
    children = 0.0
    for child in server.children(recursive=True):
        try:
            times = child.cpu_times()
            children += times.user + times.system
        except psutil.NoSuchProcess:
            pass
    own = server.cpu_times()
    return {"server_cpu_s": round(own.user + own.system, 2),
            "workers_cpu_s": round(children, 2)}


def _upload_all(url: str, class_id: int, students: dict, sessions: dict, plan: list[dict]
                ) -> list[int]:
    """All uploads at once, one thread (and connection) each; the clip ids in plan order."""
    ids: list[int | None] = [None] * len(plan)

    def send(k: int) -> None:
        with httpx.Client(base_url=url, timeout=120) as own:
            made = upload(own, class_id, students[plan[k]["student"]],
                          sessions[plan[k]["session"]], Path(plan[k]["clip"]))
            made.raise_for_status()
            ids[k] = made.json()["clip"]

    threads = [threading.Thread(target=send, args=(k,)) for k in range(len(plan))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return [int(i) for i in ids]


def _page_loop(url: str, urls: list[str], out: list, stop: threading.Event) -> None:
    """GET the pages in turn until the clips are done (at most MAX_PAGE_REQUESTS)."""
    with httpx.Client(base_url=url, timeout=30) as client:
        for n in range(MAX_PAGE_REQUESTS):
            if stop.is_set():
                return
            target = urls[n % len(urls)]
            started = time.perf_counter()
            client.get(target).raise_for_status()
            out.append((target, time.perf_counter() - started))
            time.sleep(PAGE_PAUSE_S)


def _wait_all(client: httpx.Client, class_id: int, ids: list[int]) -> list[dict]:
    deadline = time.monotonic() + 3600
    while time.monotonic() < deadline:
        statuses = [client.get(f"/api/classes/{class_id}/clips/{i}").json() for i in ids]
        if all(s["status"] in ("done", "failed") for s in statuses):
            return statuses
        time.sleep(1.0)
    raise TimeoutError("the clips did not finish in an hour")


def _analyses(client: httpx.Client, class_id: int, students: dict, ids: list[int]) -> dict:
    """Each clip's analysis as the site exports it, by clip id."""
    out = {}
    for student_id in students.values():
        for clip in client.get(f"/classes/{class_id}/students/{student_id}/export.json"
                               ).json()["clips"]:
            out[clip["id"]] = clip["analysis"]
    return {i: out.get(i) for i in ids}


def run_evaluate(plan: list[dict], folder: Path, workers: int) -> dict:
    """`tennis-coach evaluate` on the same clips: wall time of the command, its tables."""
    folder.mkdir(parents=True, exist_ok=True)
    roster = folder / "roster.csv"
    pd.DataFrame(plan).to_csv(roster, index=False)
    outdir = folder / "evaluate_out"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run([*CLI, "evaluate", str(roster), "-o", str(outdir), "--workers",
                           str(workers), "--quiet"], capture_output=True, text=True,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})
    elapsed = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu_s = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    if done.returncode:
        sys.exit(f"bench: evaluate failed: {done.stderr}")
    return {"elapsed_s": round(elapsed, 2), "cpu_s": round(cpu_s, 2),
            "tables": {name: (outdir / f"{file}").read_text() for name, file in (
                ("table1", "table1_action_correction.csv"),
                ("table2", "table2_teaching_effect.csv"))}}


def alone(plan: list[dict], folder: Path, n_cli: int = 3) -> list[dict]:
    """Each clip's analysis by `analyze` alone (CLI defaults); the first n_cli also through
    `tennis-coach analyze` (the command), which must agree."""
    from tennis_coach.evaluation.tasks import BatchOptions, ClipTask
    from tennis_coach.evaluation.worker import _analyze

    results = []
    for k, entry in enumerate(plan):
        task = ClipTask("alone", entry["clip"], BatchOptions(), None, None, None, None)
        results.append(_normal(_analyze(task).to_dict()))
        if k < n_cli:
            subprocess.run([*CLI, "analyze", entry["clip"], "-o", str(folder / "cli"),
                            "--quiet"], check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
            stem = Path(entry["clip"]).stem
            cli = json.loads((folder / "cli" / f"{stem}.analysis.json").read_text())
            assert _normal(cli) == results[-1], f"the command differs on {entry['clip']}"
    return results


def _normal(analysis: dict | None) -> dict | None:
    """JSON round trip without the source path."""
    if analysis is None:
        return None
    return {k: v for k, v in json.loads(json.dumps(analysis)).items() if k != "source"}


def _same_tables(site: str, evaluated: str) -> bool:
    keep = lambda text: pd.read_csv(io.StringIO(text), keep_default_na=False)  # noqa: E731
    try:
        pd.testing.assert_frame_equal(keep(site), keep(evaluated), check_exact=True)
    except AssertionError:
        return False
    return True


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=30)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=3,
                        help="site and evaluate runs, interleaved (figures: medians)")
    args = parser.parse_args()
    folder = RESULTS / "web_load"
    shutil.rmtree(folder, ignore_errors=True)
    plan = render_clips(folder / "clips", args.clips)
    load_before = os.getloadavg()
    sites, evaluations = [], []
    for k in range(args.repeats):
        sites.append(run_site(plan, folder / f"data-{k}", args.workers))
        evaluations.append(run_evaluate(plan, folder / f"evaluate-{k}", args.workers))
        print(f"run {k}: site {sites[-1]['elapsed_s']} s, evaluate "
              f"{evaluations[-1]['elapsed_s']} s", flush=True)
    expected = alone(plan, folder)
    equal = [sum(_normal(a) == e for a, e in zip(site.pop("analyses").values(), expected))
             for site in sites]
    site_s = statistics.median(site["elapsed_s"] for site in sites)
    evaluate_s = statistics.median(evaluated["elapsed_s"] for evaluated in evaluations)
    pages = sorted(sites, key=lambda site: site["elapsed_s"])[len(sites) // 2]  # a median run
    results = {"clips": args.clips, "workers": args.workers, "cores": os.cpu_count(),
               "repeats": args.repeats,
               "load_average_before": load_before, "load_average_after": os.getloadavg(),
               "all_done": all(s == "done" for site in sites for s in site["statuses"]),
               "equal_to_analyze_alone": equal,
               "errors": [e for site in sites for e in site["errors"]],
               "site_s": [site["elapsed_s"] for site in sites],
               "evaluate_s": [evaluated["elapsed_s"] for evaluated in evaluations],
               "site_over_evaluate": round(site_s / evaluate_s, 3),
               "server_cpu_s": [site["server_cpu_s"] for site in sites],
               "site_workers_cpu_s": [site["workers_cpu_s"] for site in sites],
               "evaluate_cpu_s": [evaluated["cpu_s"] for evaluated in evaluations],
               **{k: pages[k] for k in ("page_requests", "page_median_ms", "page_p95_ms",
                                        "page_max_ms", "per_page_median_ms")},
               "tables_equal": [{name: _same_tables(site["tables"][name],
                                                    evaluated["tables"][name])
                                 for name in ("table1", "table2")}
                                for site, evaluated in zip(sites, evaluations)]}
    path = save_results("web_load", results)
    print(json.dumps(results, indent=2))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
