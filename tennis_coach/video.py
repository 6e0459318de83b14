"""Video stage: open a clip with OpenCV, read its metadata, iterate frames with timestamps.

Timestamps come from the container (`CAP_PROP_POS_MSEC`), so a variable-frame-rate clip keeps its
true timing; `VideoInfo.fps` is the container's nominal rate. Frames larger than `max_side_px`
are downscaled on reading (a 4K clip is processed at 1280 px); `Frame.scale` maps back to the
original pixels.
"""

from __future__ import annotations

import os
import queue
import threading
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # FFmpeg quiet: we report errors ourselves
import cv2  # noqa: E402
import numpy as np  # noqa: E402

from tennis_coach.errors import InputError  # noqa: E402

DEFAULT_MAX_SIDE_PX = 1280
MIN_DECODED_FRACTION = 0.9  # fewer decodable frames than this share of the header: truncated


@dataclass(frozen=True)
class VideoInfo:
    """Container metadata; `n_frames` is the header's count (may be an estimate)."""

    path: Path
    fps: float
    n_frames: int
    width: int
    height: int

    @property
    def duration_s(self) -> float:
        return self.n_frames / self.fps


@dataclass(frozen=True)
class Frame:
    """One decoded frame (BGR, possibly downscaled by `scale` from the original)."""

    index: int
    time_s: float
    image: np.ndarray
    scale: float = 1.0


def open_video(path: str | Path) -> tuple[cv2.VideoCapture, VideoInfo]:
    """Open a clip and read its metadata; InputError if it is not a decodable video."""
    path = Path(path)
    if not path.exists():
        raise InputError(path, "file not found")
    if path.is_dir():
        raise InputError(path, "is a directory, expected a video file")
    if path.stat().st_size == 0:
        raise InputError(path, "file is empty")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise InputError(path, "not a video OpenCV can decode (unknown format or corrupt)")
    width = int(capture.get(cv2.CAP_PROP_FRAME_WIDTH))
    height = int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT))
    n_frames = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    fps = float(capture.get(cv2.CAP_PROP_FPS))
    if width <= 0 or height <= 0:
        capture.release()
        raise InputError(path, "video stream has no picture size (corrupt header)")
    if not (np.isfinite(fps) and 1.0 <= fps <= 1000.0):
        fps = 30.0
    return capture, VideoInfo(path, fps, max(n_frames, 0), width, height)


def probe(path: str | Path) -> VideoInfo:
    """Metadata of a clip without reading its frames."""
    capture, info = open_video(path)
    capture.release()
    return info


def iter_frames(path: str | Path, start_frame: int = 0, end_frame: int | None = None,
                max_side_px: int = DEFAULT_MAX_SIDE_PX) -> Iterator[Frame]:
    """Decoded frames [start_frame, end_frame) with container timestamps in seconds.

    Raises InputError when the clip yields no frame in the range, or when it stops decoding
    well before the frame count its header gives (a truncated or corrupt file).
    """
    capture, info = open_video(path)
    scale = min(1.0, max_side_px / max(info.width, info.height))
    if start_frame > 0:
        capture.set(cv2.CAP_PROP_POS_FRAMES, start_frame)
    index, n_read, time_s = start_frame, 0, 0.0
    try:
        while end_frame is None or index < end_frame:
            ok, image = capture.read()
            if not ok or image is None:
                break
            time_s = capture.get(cv2.CAP_PROP_POS_MSEC) / 1000.0
            if scale < 1.0:
                image = cv2.resize(image, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
            yield Frame(index, time_s, image, scale)
            index += 1
            n_read += 1
    finally:
        capture.release()
    _check_complete(info, start_frame, end_frame, n_read, time_s)


_END = object()


def prefetch(frames: Iterable[Frame], depth: int = 8) -> Iterator[Frame]:
    """Decode ahead in a background thread, so decoding overlaps the pose model.

    OpenCV releases the GIL while decoding. An exception raised by the reader (e.g. a
    truncated clip) is raised again here, in the consumer, after the frames before it.
    """
    buffer: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def produce() -> None:
        try:
            for frame in frames:
                if stop.is_set():
                    return
                buffer.put(frame)
            buffer.put(_END)
        except BaseException as error:  # handed to the consumer
            buffer.put(error)

    thread = threading.Thread(target=produce, daemon=True, name="frame-reader")
    thread.start()
    try:
        while (item := buffer.get()) is not _END:
            if isinstance(item, BaseException):
                raise item
            yield item
    finally:
        stop.set()
        while thread.is_alive():  # unblock a producer waiting on a full buffer
            try:
                buffer.get_nowait()
            except queue.Empty:
                thread.join(timeout=0.01)


def _check_complete(info: VideoInfo, start_frame: int, end_frame: int | None, n_read: int,
                    last_time_s: float) -> None:
    """Refuse a clip that decoded nothing, or that stopped well before its header's end.

    The header's frame count is an estimate for variable-frame-rate clips, so a clip is only
    truncated when both the frames and the time decoded fall short of it.
    """
    if n_read == 0:
        what = "no frame could be decoded" if start_frame == 0 else f"no frame from {start_frame}"
        raise InputError(info.path, f"{what} (zero-length, truncated or corrupt video)")
    if end_frame is not None and end_frame < info.n_frames:
        return
    expected = info.n_frames - start_frame
    short_in_time = last_time_s < MIN_DECODED_FRACTION * (info.n_frames - 1) / info.fps
    if expected > 0 and n_read < MIN_DECODED_FRACTION * expected and short_in_time:
        raise InputError(info.path, f"truncated or corrupt video: decoded {n_read} of "
                                    f"{expected} frames")
