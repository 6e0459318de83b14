"""The batch on Dask: a LocalCluster of worker processes, or an existing cluster's scheduler.

Each clip is one task (`worker.analyze_clip`), submitted longest first (`expected_cost`) so
that no worker is left with a long clip while the others idle at the end; results are stored by the client as they come
(`ClipStore`), so an interrupted run keeps every clip finished so far. Workers read the clips
by path: on a remote cluster they must see the same files (a shared folder) and have
tennis_coach installed.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from tennis_coach.evaluation.store import ClipStore
from tennis_coach.evaluation.tasks import ClipTask
from tennis_coach.evaluation.worker import analyze_clip
from tennis_coach.pose.chunked import scheduler_client


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A client of the cluster at `scheduler` (InputError when none answers), or of a new
    local cluster of `workers` single-threaded worker processes (default: one per core; its
    HTTP server on a free port, so that batches can run side by side), closed at the end."""
    from dask.distributed import Client, LocalCluster

    if scheduler is not None:
        with scheduler_client(scheduler) as client:
            yield client
        return
    n_workers = workers or os.cpu_count() or 1
    with LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client


def run_tasks(tasks: Iterable[ClipTask], store: ClipStore, client: Any,
              progress: bool = False) -> dict[str, dict[str, Any]]:
    """Analyze the clips on the cluster; each finished one is stored as soon as it arrives.
    Returns the records by key (those of clips that failed outside `analyze` too)."""
    from dask.distributed import as_completed
    from tqdm import tqdm

    pending = sorted(tasks, key=expected_cost, reverse=True)  # longest first: a short tail
    if not pending:
        return {}
    futures = client.map(analyze_clip, pending, key=[f"clip-{t.key}" for t in pending],
                         pure=False)
    by_future = dict(zip(futures, pending))
    records = {}
    with tqdm(total=len(pending), unit="clip", desc="evaluate", disable=None if progress
              else True) as bar:
        for future in as_completed(futures):
            record = task_record(future, by_future[future])
            report = record.pop("report_html", None)
            if record.pop("cacheable"):
                store.put(record, report)
            records[record["key"]] = record
            bar.update(1)
    return records


def expected_cost(task: ClipTask) -> tuple[bool, int]:
    """Videos before keypoint files (no pose model to run), larger files first."""
    from tennis_coach.pipeline import KEYPOINT_SUFFIXES

    path = Path(task.clip)
    size = path.stat().st_size if path.is_file() else 0
    return path.suffix.lower() not in KEYPOINT_SUFFIXES, size


def task_record(future: Any, task: ClipTask) -> dict[str, Any]:
    """The future's record, or one saying why its worker gave none (died, lost)."""
    try:
        return future.result()
    except Exception as error:
        return {"key": task.key, "clip": task.clip, "analysis": None, "cacheable": False,
                "status": f"worker failed: {type(error).__name__}: {error}", "elapsed_s": None}
