"""The analysis queue: queued analyses from the database, run on the evaluation engine's Dask
client (a LocalCluster of `--workers` processes, or the cluster at `--scheduler`), their
records kept in the engine's clip store as `tennis-coach evaluate` keeps them.

The database is the queue: an upload adds a `queued` analysis and wakes the runner, which
submits it (videos' larger files first, as `evaluate` orders them); a finished one is stored
(record and report page, then the database row), so after a kill every `queued` row is simply
submitted again at the next start, and one whose record was stored before the kill is marked
done without computing it again. The cluster starts with the first job.
"""

from __future__ import annotations

import contextlib
import json
import logging
import threading
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import sessionmaker

from tennis_coach.evaluation.store import ClipStore
from tennis_coach.evaluation.tasks import BatchOptions, ClipTask
from tennis_coach.web.db import Analysis, now
from tennis_coach.web.storage import DataFolder
from tennis_coach.web.task import PROGRESS_TOPIC, web_clip

LOG = logging.getLogger("tennis_coach.web")
POLL_S = 0.2


class JobRunner:
    """A background thread that feeds queued analyses to Dask and stores what comes back."""

    def __init__(self, data: DataFolder, sessions: sessionmaker, options: BatchOptions,
                 workers: int | None = None, scheduler: str | None = None):
        self.data, self.sessions, self.options = data, sessions, options
        self.workers, self.scheduler = workers, scheduler
        self.store = ClipStore(data.results)
        self.progress: dict[str, tuple[int, int | None]] = {}
        self.error = ""  # why the cluster could not start ("" while it is fine)
        self._wake, self._stop = threading.Event(), threading.Event()
        self._thread = threading.Thread(target=self._run, name="tennis_coach-jobs", daemon=True)

    def start(self) -> JobRunner:
        self._thread.start()
        return self

    def wake(self) -> None:
        """A new analysis is queued."""
        self._wake.set()

    def stop(self, timeout: float = 30.0) -> None:
        """Stop submitting, close the cluster (running clips are queued again next start)."""
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join(timeout)

    def _run(self) -> None:
        from tennis_coach.evaluation.engine import dask_client

        self._mark_stored()
        while not self._stop.is_set() and not self._queued(set()):
            self._wait()
        if self._stop.is_set():
            return
        try:
            with dask_client(self.workers, self.scheduler) as client:
                client.subscribe_topic(PROGRESS_TOPIC, self._on_progress)
                self._serve(client)
        except Exception as error:  # the cluster failed: say so on the pages
            self.error = f"the analysis cluster stopped: {type(error).__name__}: {error}"
            LOG.error(self.error)

    def _serve(self, client: Any) -> None:
        """Submit and collect until stopped."""
        running: dict[Any, ClipTask] = {}
        while not self._stop.is_set():
            for task in self._queued({t.key for t in running.values()}):
                video = (str(self.data.video(task.key))
                         if not task.clip.endswith((".json", ".csv")) else None)
                future = client.submit(web_clip, task, video, key=f"web-clip-{task.key}",
                                       pure=False, priority=_priority(task))
                running[future] = task
            for future in [f for f in running if f.done()]:
                self._finish(future, running.pop(future))
            self._wait()
        for future in running:
            with contextlib.suppress(Exception):
                future.cancel()

    def _wait(self) -> None:
        self._wake.wait(POLL_S)
        self._wake.clear()

    def _queued(self, submitted: set[str]) -> list[ClipTask]:
        """Tasks of the queued analyses not submitted yet."""
        with self.sessions() as db:
            rows = db.scalars(select(Analysis).where(Analysis.status == "queued")).all()
        return [task_of(row, self.data, self.options) for row in rows if row.key not in submitted]

    def _finish(self, future: Any, task: ClipTask) -> None:
        """Store the record (and page) as `evaluate` does, then the analysis's status."""
        from tennis_coach.evaluation.engine import task_record

        record = dict(task_record(future, task))  # in-process workers share the object
        report = record.pop("report_html", None)
        if record.pop("cacheable"):
            self.store.put(record, report)
        self.progress.pop(task.key, None)
        self._set_status(task.key, record["status"])

    def _set_status(self, key: str, status: str) -> None:
        with self.sessions.begin() as db:
            row = db.get(Analysis, key)
            if row is not None:
                row.status = "done" if status == "ok" else "failed"
                row.error = "" if status == "ok" else status
                row.finished_at = now()

    def _mark_stored(self) -> None:
        """At start: queued analyses whose record was stored before a kill are done, not
        computed again; failed ones without a record (a worker died: not the clip's error)
        are queued again, as a rerun of `evaluate` tries them again."""
        with self.sessions.begin() as db:
            rows = db.scalars(select(Analysis).where(Analysis.status.in_(("queued",
                                                                          "failed")))).all()
            for row in rows:
                record = self.store.get(row.key)
                if record is not None:
                    row.status = "done" if record["status"] == "ok" else "failed"
                    row.error = "" if record["status"] == "ok" else record["status"]
                    row.finished_at = row.finished_at or now()
                elif row.status == "failed":
                    row.status, row.error = "queued", ""

    def _on_progress(self, event: Any) -> None:
        """A worker's frame count (Dask calls this with (time, message))."""
        message = event[1] if isinstance(event, tuple) else event
        self.progress[message["key"]] = (int(message["done"]), message["total"])


def task_of(row: Analysis, data: DataFolder, options: BatchOptions) -> ClipTask:
    """The engine's task of a stored analysis."""
    own = json.loads(row.options)
    return ClipTask(row.key, str(data.clip(row.blob)), options, own.get("stroke"),
                    own.get("handedness"), own.get("slow_motion"), own.get("body_mass_kg"),
                    own.get("body_height_m"))


def _priority(task: ClipTask) -> int:
    """Dask runs higher first: videos before keypoint files, larger first (as `evaluate`)."""
    from tennis_coach.evaluation.engine import expected_cost

    is_video, size = expected_cost(task)
    return int(is_video) * (1 << 40) + size
