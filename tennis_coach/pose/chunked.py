"""A long clip's chunks (`pose.chunks`) on every core, or on a Dask cluster; one progress bar.

`run_chunks` computes the chunks still missing from the cache (`ChunkCache`) with `read` (the
pipeline's `read_raw_pose`):
- with `ChunkOptions.scheduler`, as tasks on the Dask cluster at that address: each worker
  reads its chunk of the clip by path (a shared folder on a remote cluster) and returns its raw
  pose, which is stored in this machine's cache as it arrives; progress comes through Dask's
  event log (`CHUNK_TOPIC`);
- else on `workers` forked processes (spawned beside other threads);
- with one worker, or inside a daemonic process such as a batch worker (which may not start
  processes and has one core of its own), in this process one after the other.
It shows one bar over the whole clip and returns the stitched `RawPose` of every chunk.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import pickle
import queue
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

from tennis_coach.errors import InputError
from tennis_coach.pose.chunks import Chunk, ChunkCache, RawPose, stitch

REPORT_EVERY_FRAMES = 10  # a worker reports its progress every this many frames
POLL_S = 0.5
CHUNK_TOPIC = "tennis_coach.chunks"  # Dask event log topic of the chunks' progress
CONNECT_TIMEOUT_S = 10  # how long a scheduler has to answer
# read(path, info, options, progress, listeners) -> RawPose of options' frame range
Reader = Callable[..., RawPose]
Listener = Callable[[int, "int | None"], None]


def effective_workers(workers: int | None) -> int:
    """The processes a clip's chunks run on: one inside a daemonic process (it may not start
    processes), else `workers` or one per core."""
    if multiprocessing.current_process().daemon:
        return 1
    return max(1, workers or os.cpu_count() or 1)


def run_chunks(path: str | Path, info: Any, options: Any, chunks: list[Chunk], workers: int,
               read: Reader, progress: bool = False,
               listeners: list[Listener] | None = None) -> RawPose:
    """The stitched raw pose of the clip's chunks: those in the cache, the others computed."""
    started = time.perf_counter()
    cache = ChunkCache(options.chunks.cache_root(), path, options)
    cache.open()
    missing = [chunk for chunk in chunks if cache.load(chunk) is None]

    def tracker() -> _Progress:  # made after the workers are forked: tqdm starts a thread
        return _Progress(chunks, missing, progress, Path(path).name, listeners or [])

    job = (path, info, options, cache, read)
    if options.chunks.scheduler is not None and missing:
        _run_on_dask(job, missing, tracker(), options.chunks.scheduler)
    elif workers > 1 and len(missing) > 1:
        _run_on_workers(job, missing, tracker, workers)
    else:
        _run_here(job, missing, tracker())
    parts = [cache.load(chunk) for chunk in chunks]
    if any(part is None for part in parts):
        raise RuntimeError(f"a finished chunk of {path} is gone from {cache.folder}")
    return replace(stitch(parts, chunks), elapsed_s=time.perf_counter() - started)


def _compute(job: tuple, chunk: Chunk, listener: Listener) -> None:
    """Read one chunk and store it in the cache."""
    path, info, options, cache, read = job
    cache.save(chunk, read(path, info, _chunk_options(options, chunk), False, [listener]))


def _chunk_options(options: Any, chunk: Chunk) -> Any:
    """The pose options of one chunk's frames: its warm-up, then its own frames."""
    return replace(options, start_frame=chunk.read_from,
                   end_frame=None if chunk.last else chunk.end)


@contextlib.contextmanager
def scheduler_client(address: str) -> Iterator[Any]:
    """A Dask client of the scheduler at `address`, closed at the end; InputError naming
    `--scheduler` when the address is malformed or no scheduler answers there."""
    from distributed import Client

    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S)
    except (OSError, ValueError) as error:
        raise InputError("--scheduler", f"no Dask scheduler at {address!r}: {error}") from None
    with client:
        yield client


def _run_on_dask(job: tuple, missing: list[Chunk], tracker: "_Progress", address: str) -> None:
    """The missing chunks as tasks on the cluster at `address`, each stored here as it
    arrives (a killed run keeps them); the first failed chunk's error is raised here."""
    from distributed import as_completed

    path, info, options, cache, read = job
    run = uuid.uuid4().hex  # this run's events, among other runs' on the same cluster

    def heard(event: tuple) -> None:  # on the client's thread
        message = event[1]
        if message.get("run") == run:
            tracker.frames(message["index"], message["read"])

    try:
        with scheduler_client(address) as client:
            client.subscribe_topic(CHUNK_TOPIC, heard)
            futures = {client.submit(_dask_chunk, path, info, _chunk_options(options, chunk),
                                     read, run, chunk.index, pure=False,
                                     key=f"pose-chunk-{run}-{chunk.name}"): chunk
                       for chunk in missing}
            for future in as_completed(futures):
                chunk = futures[future]
                cache.save(chunk, _worker_result(future, address))
                tracker.done(chunk.index)
            client.unsubscribe_topic(CHUNK_TOPIC)
    finally:
        tracker.close()


def _worker_result(future: Any, address: str) -> RawPose:
    """A chunk task's raw pose; its InputError says the cluster's worker read the clip (a
    remote worker must see it at the same path)."""
    try:
        return future.result()
    except InputError as error:
        raise InputError(error.path, f"{error.problem} (as read by a worker of the cluster at "
                                     f"{address})") from None


def _dask_chunk(path: str | Path, info: Any, options: Any, read: Reader, run: str,
                index: int) -> RawPose:
    """A Dask task: one chunk's raw pose, its progress sent to the event log."""
    import cv2
    from distributed import get_worker

    cv2.setNumThreads(1)  # as in a worker process: each worker's chunk on one core
    worker = get_worker()

    def report(n_read: int, total: int | None) -> None:
        if n_read % REPORT_EVERY_FRAMES == 0 or n_read == total:
            worker.log_event(CHUNK_TOPIC, {"run": run, "index": index, "read": n_read})
    return read(path, info, options, False, [report])


def _run_here(job: tuple, missing: list[Chunk], tracker: "_Progress") -> None:
    """The missing chunks in this process, one after the other."""
    try:
        for chunk in missing:
            _compute(job, chunk, lambda n, _total, c=chunk: tracker.frames(c.index, n))
            tracker.done(chunk.index)
    finally:
        tracker.close()


def _run_on_workers(job: tuple, missing: list[Chunk], tracker: Callable[[], "_Progress"],
                    workers: int) -> None:
    """The missing chunks on `workers` processes; the first worker's error is raised here."""
    context = multiprocessing.get_context(
        "fork" if threading.active_count() == 1 else "spawn")  # no fork beside other threads
    tasks, events = context.Queue(), context.Queue()
    processes = [context.Process(target=_worker, args=(tasks, events, job, os.getpid()),
                                 daemon=True, name=f"tennis_coach-pose-{k}")
                 for k in range(min(workers, len(missing)))]
    for chunk in missing:
        tasks.put(chunk)
    for process in processes:
        tasks.put(None)
        process.start()
    bar = tracker()
    try:
        _collect(events, processes, {chunk.index for chunk in missing}, bar)
    finally:
        bar.close()
        for process in processes:
            if process.is_alive():
                process.terminate()
            process.join()


def _collect(events: Any, processes: list[Any], pending: set[int], tracker: "_Progress") -> None:
    """Follow the workers' events until every pending chunk is done."""
    while pending:
        try:
            kind, index, value = events.get(timeout=POLL_S)
        except queue.Empty:
            stopped = [p.exitcode for p in processes if p.exitcode not in (None, 0)]
            if stopped:
                raise RuntimeError(f"a pose worker stopped (exit code {stopped[0]})") from None
            continue
        if kind == "error":
            raise value
        if kind == "frames":
            tracker.frames(index, value)
        else:
            tracker.done(index)
            pending.discard(index)


def _worker(tasks: Any, events: Any, job: tuple, parent_pid: int) -> None:
    """A worker process: chunks from `tasks` until None, each stored in the cache."""
    import cv2

    cv2.setNumThreads(1)  # one core per worker: OpenCV's own threads would fight over them
    while (chunk := tasks.get()) is not None:
        try:
            _compute(job, chunk, _reporter(events, chunk, parent_pid))
        except BaseException as error:  # handed to the parent, which raises it
            events.put(("error", chunk.index, _picklable(error)))
            return
        events.put(("done", chunk.index, None))


def _reporter(events: Any, chunk: Chunk, parent_pid: int) -> Listener:
    """A worker's frame listener: progress to the parent; exit when the parent is gone."""
    def report(n_read: int, total: int | None) -> None:
        if os.getppid() != parent_pid:  # the parent was killed: nobody waits for this chunk
            os._exit(1)
        if n_read % REPORT_EVERY_FRAMES == 0 or n_read == total:
            events.put(("frames", chunk.index, n_read))
    return report


def _picklable(error: BaseException) -> BaseException:
    """`error` if it crosses a process boundary, else a RuntimeError with its text."""
    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:
        return RuntimeError(f"{type(error).__name__}: {error}")


class _Progress:
    """One bar over the whole clip: the chunks' own frames done, all workers together, with
    the rate and the time left; `listeners` (the web app's bars) hear the same counts."""

    def __init__(self, chunks: list[Chunk], missing: list[Chunk], enabled: bool, name: str,
                 listeners: list[Listener]):
        from tqdm import tqdm

        self.chunks = {chunk.index: chunk for chunk in chunks}
        self.read = {chunk.index: 0 for chunk in missing}
        self.total = sum(chunk.end - chunk.start for chunk in chunks)
        self.n_done = self.total - sum(chunk.end - chunk.start for chunk in missing)
        self.listeners = listeners
        self.lock = threading.Lock()  # a Dask client's thread reports too
        # disable=None: a bar on a terminal, none in logs or CI (as the one-process bar)
        self.bar = tqdm(total=self.total, initial=self.n_done, unit="frame", desc=name,
                        disable=None if enabled else True, leave=False)

    def frames(self, index: int, n_read: int) -> None:
        """Chunk `index` has read `n_read` frames (its warm-up first); from any thread."""
        with self.lock:
            self._frames(index, n_read)

    def _frames(self, index: int, n_read: int) -> None:
        chunk = self.chunks[index]
        size = chunk.end - chunk.start
        before = min(max(0, self.read[index] - chunk.warmup_frames), size)
        self.read[index] = max(self.read[index], n_read)
        own = min(max(0, self.read[index] - chunk.warmup_frames), size)
        if own > before:
            self.n_done += own - before
            self.bar.update(own - before)
            for listener in self.listeners:
                listener(self.n_done, self.total)

    def done(self, index: int) -> None:
        chunk = self.chunks[index]
        self.frames(index, chunk.end - chunk.read_from)

    def close(self) -> None:
        self.bar.close()
