"""What a worker process runs for one clip: its analysis, its report page, or its error.

Each worker process loads the pose model once and reuses it for every clip, restarting its
graph between clips so that each clip is seen as by a freshly loaded model (the results equal
`tennis-coach analyze`'s); the stroke, hand and contact models are loaded once per process
too. The clip's warnings go to its record (`warnings`), not to the worker's stderr.
"""

from __future__ import annotations

import contextlib
import logging
import os
import time
from collections.abc import Callable, Iterator
from functools import lru_cache
from pathlib import Path
from typing import Any

from tennis_coach.errors import LOGGER, InputError
from tennis_coach.evaluation.tasks import ClipTask

_POSE_MODELS: dict[float, Any] = {}  # this process's loaded pose models, by detection confidence
POSE_LOADS = {"count": 0}


def analyze_clip(task: ClipTask, on_result: Callable[[Any], None] | None = None
                 ) -> dict[str, Any]:
    """The record of one clip (JSON-ready) with its report page under `report_html`.

    `status` is "ok" or the clip's one-line error; `warnings` the clip's warnings; `cacheable`
    is False for errors that are not the clip's (a bug), which a rerun tries again.
    `on_result(result)` runs on the `AnalysisResult` in the worker (the web app writes the
    clip's browser video there); its failure is the clip's."""
    from tennis_coach import pipeline

    _one_opencv_thread()
    started = time.perf_counter()
    record: dict[str, Any] = {"key": task.key, "clip": task.clip, "analysis": None,
                              "report_html": None, "cacheable": True}
    fresh_model, pipeline.pose_model = pipeline.pose_model, reused_pose_model
    try:
        with kept_warnings() as warnings:
            record["warnings"] = warnings
            result = _analyze(task)
        record["analysis"] = result.to_dict()
        record["report_html"] = _report_html(result)
        if on_result is not None:
            on_result(result)
        record["status"] = "ok"
    except InputError as error:
        record["status"] = str(error)
    except Exception as error:  # one bad clip never stops the batch
        record.update(status=f"internal error: {type(error).__name__}: {error}",
                      cacheable=False)
    finally:
        pipeline.pose_model = fresh_model
    record["elapsed_s"] = round(time.perf_counter() - started, 3)
    record["worker_pid"] = os.getpid()
    record["pose_models_loaded"] = POSE_LOADS["count"]
    return record


class _Messages(logging.Handler):
    """Keeps the messages of the records it is given."""

    def __init__(self) -> None:
        super().__init__()
        self.messages: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.messages.append(record.getMessage())


@contextlib.contextmanager
def kept_warnings() -> Iterator[list[str]]:
    """The `tennis_coach` warnings given meanwhile, in a list instead of on stderr (a worker's
    stderr is not the user's terminal, and the clip's row carries its reason)."""
    handler = _Messages()
    saved = LOGGER.handlers[:], LOGGER.propagate
    LOGGER.handlers[:], LOGGER.propagate = [handler], False
    try:
        yield handler.messages
    finally:
        LOGGER.handlers[:], LOGGER.propagate = saved


@lru_cache(maxsize=1)
def _one_opencv_thread() -> None:
    """OpenCV on one thread in a worker: the batch runs one worker per core, and OpenCV's own
    threads (the ball pass's colour conversions and optical flow) would fight over them."""
    import cv2

    cv2.setNumThreads(1)


def _analyze(task: ClipTask) -> Any:
    """`tennis_coach.analyze` with the options `tennis-coach analyze` would give it."""
    from tennis_coach.analysis import analyze
    from tennis_coach.correction.config import load_correction_config
    from tennis_coach.pipeline import PoseOptions

    options = task.options
    # workers=1: a long clip's chunks one after the other, on this worker's core only
    pose_options = PoseOptions.from_config(options.config, handedness=task.handedness,
                                           workers=1)
    correction = load_correction_config(
        options.config, mode=options.mode,
        body_mass_kg=task.body_mass_kg if task.body_mass_kg is not None else options.body_mass_kg,
        body_height_m=task.body_height_m)
    return analyze(task.clip, stroke_model(options.model), pose_options.handedness,
                   task.slow_motion, pose_options=pose_options, reference=options.reference,
                   correction=correction, stroke_class=task.stroke, hand_model=helpers()[0],
                   contact_model=helpers()[1])


@lru_cache(maxsize=4)
def stroke_model(path: Path | None) -> Any:
    """The stroke model, loaded once per process."""
    from tennis_coach.classify.model_files import load_model

    return load_model(path)


@lru_cache(maxsize=1)
def helpers() -> tuple[Any, Any]:
    """The shipped hand and contact models, loaded once per process."""
    from tennis_coach.classify.helpers import helper_models

    return helper_models()


@contextlib.contextmanager
def reused_pose_model(min_detection_confidence: float) -> Iterator[Any]:
    """This process's pose model (loaded on first use), restarted for a new clip."""
    from tennis_coach.pipeline import new_pose_model

    model = _POSE_MODELS.get(min_detection_confidence)
    if model is None:
        model = _POSE_MODELS[min_detection_confidence] = new_pose_model(min_detection_confidence)
        POSE_LOADS["count"] += 1
    else:
        model.restart()
    yield model


def _report_html(result: Any) -> str:
    from tennis_coach.report.html_report import report_html

    return report_html(result)
