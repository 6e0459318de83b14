"""What a Dask worker runs for one upload: the evaluation engine's `analyze_clip`, with the
pose stage's frame count sent to the web server as it goes and the browser video written.

Progress goes through Dask's event log (`Worker.log_event` on topic `PROGRESS_TOPIC`, which
the server's client subscribes to), so it reaches the server from a remote cluster too; the
video is written beside the clips (on a remote cluster the data folder must be shared, as the
clips are read by path).
"""

from __future__ import annotations

import time
from functools import partial
from typing import Any

from tennis_coach.evaluation.tasks import ClipTask

PROGRESS_TOPIC = "tennis_coach.progress"
PROGRESS_EVERY_S = 0.25


class FrameEvents:
    """Sends (key, frames done, total) to the scheduler's event log, at most every
    `PROGRESS_EVERY_S` and at the last frame; nothing outside a Dask worker."""

    def __init__(self, key: str):
        self.key = key
        self.last = 0.0
        try:
            from distributed import get_worker

            self.worker: Any = get_worker()
        except ValueError:  # not in a worker (a test calling the function directly)
            self.worker = None

    def __call__(self, done: int, total: int | None) -> None:
        now = time.monotonic()
        if self.worker is None or (now - self.last < PROGRESS_EVERY_S and done != total):
            return
        self.last = now
        self.worker.log_event(PROGRESS_TOPIC, {"key": self.key, "done": done, "total": total})


def web_clip(task: ClipTask, video_path: str | None) -> dict[str, Any]:
    """`analyze_clip(task)` with progress events; a video's browser video at `video_path`."""
    from tennis_coach import pipeline
    from tennis_coach.evaluation.worker import analyze_clip

    listener = FrameEvents(task.key)
    pipeline.FRAME_LISTENERS.append(listener)
    try:
        hook = None if video_path is None else partial(write_video, task.clip, video_path)
        return analyze_clip(task, on_result=hook)
    finally:
        pipeline.FRAME_LISTENERS.remove(listener)


def write_video(clip: str, path: str, result: Any) -> None:
    """The correction video in H.264 (browsers play it), atomically."""
    from tennis_coach.report.annotated_video import write_browser_video

    write_browser_video(clip, result, path)
