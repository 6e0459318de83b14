"""Values read from keypoint files, checked: frame numbers, frame rates, image sizes, positions
(absurd ones become missing), and the files themselves (JSON, CSV), each failure one `InputError`."""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tennis_coach.errors import InputError

DEFAULT_KEYPOINT_FPS = 30.0
MAX_FPS = 10_000.0  # frame rates read from files
MAX_FRAME = 1e9  # frame numbers read from files
MAX_IMAGE_SIDE_PX = 100_000
MAX_ABS_COORDINATE = 1e6  # positions beyond this (pixels or normalised) are treated as missing
MAX_WORLD_M = 100.0  # 3D joint positions farther than this from the hips are treated as missing
PARSE_ERRORS = (KeyError, IndexError, TypeError, ValueError, AttributeError, OverflowError)


def frame_numbers_of(values: Any) -> np.ndarray:
    """Frame numbers as ints; ValueError unless whole, increasing and in [0, MAX_FRAME]."""
    frames = np.asarray(values, dtype=float)
    if frames.ndim != 1:
        raise ValueError("frame numbers must be a flat list")
    if not (np.isfinite(frames).all() and (frames >= 0).all() and (frames <= MAX_FRAME).all()
            and (frames == np.round(frames)).all()):
        raise ValueError(f"frame numbers must be whole numbers in [0, {MAX_FRAME:.0e}]")
    if (np.diff(frames) <= 0).any():
        raise ValueError("frame numbers must increase")
    return frames.astype(int)


def file_fps(value: Any) -> float:
    """A frame rate read from a file; ValueError unless a number in (0, MAX_FPS]."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= MAX_FPS:
        raise ValueError(f"fps must be a number in (0, {MAX_FPS:g}], got {value!r}")
    return float(value)


def image_size_of(value: Any) -> tuple[int, int] | None:
    """(width, height) from a file, or None; ValueError unless two whole positive numbers."""
    if value is None:
        return None
    if not (isinstance(value, list) and len(value) == 2
            and all(isinstance(v, int) and not isinstance(v, bool) and 0 < v <= MAX_IMAGE_SIDE_PX
                    for v in value)):
        raise ValueError(f"image_size must be [width, height] in pixels, got {value!r}")
    return int(value[0]), int(value[1])


def fps_from_times(time_s: np.ndarray, frames: np.ndarray) -> float:
    """Frame rate from a time column: the median frame spacing."""
    if len(frames) < 2:
        return DEFAULT_KEYPOINT_FPS
    spans = np.diff(time_s) / np.diff(frames)
    span = float(np.median(spans))
    if not (np.isfinite(span) and span > 1.0 / MAX_FPS):
        raise ValueError("column time_s does not increase with the frame numbers")
    return round(1.0 / span, 3)


@contextlib.contextmanager
def reading(path: str | Path, what: str) -> Iterator[None]:
    """Turn the errors malformed content raises while parsing into one InputError."""
    try:
        yield
    except PARSE_ERRORS as error:
        raise InputError(path, f"{what} ({_describe(error)})") from None


def _describe(error: Exception) -> str:
    if isinstance(error, KeyError):
        return f"missing key {error}"
    return str(error).splitlines()[0][:200] if str(error) else type(error).__name__


def sanitised(points: np.ndarray) -> np.ndarray:
    """Non-finite or absurd positions become missing (NaN, confidence 0); confidences in [0, 1]."""
    missing = ~(np.abs(points[..., :2]) <= MAX_ABS_COORDINATE).all(axis=-1)
    conf = points[..., 2]
    if not missing.any() and ((conf >= 0) & (conf <= 1)).all():
        return points
    points = points.copy()
    points[missing, :2] = np.nan
    points[..., 2] = np.where(missing, 0.0, np.clip(np.nan_to_num(conf, nan=0.0), 0.0, 1.0))
    return points


def sanitised_world(world: np.ndarray) -> np.ndarray:
    """3D joints with a non-finite or absurd (beyond `MAX_WORLD_M`) coordinate become NaN."""
    missing = ~(np.abs(world) <= MAX_WORLD_M).all(axis=-1)
    if not missing.any():
        return world
    world = world.copy()
    world[missing] = np.nan
    return world


def scaled(xy: np.ndarray, image_size: tuple[int, int] | None) -> np.ndarray:
    return xy if image_size is None else xy * np.asarray(image_size, dtype=float)


def frame_number(image_id: Any) -> int:
    """COCO image id: a frame number, or an image file name like `000042.jpg`."""
    number = image_id if isinstance(image_id, int) else int(Path(str(image_id)).stem)
    return int(frame_numbers_of([number])[0])


def check_file(path: Path) -> None:
    if not path.exists():
        raise InputError(path, "file not found")
    if path.is_dir():
        raise InputError(path, "is a directory, expected a file")


def read_json(path: str | Path) -> Any:
    path = Path(path)
    check_file(path)
    try:
        return json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
        raise InputError(path, f"not valid JSON ({error})") from None


def read_csv(path: str | Path) -> pd.DataFrame:
    path = Path(path)
    check_file(path)
    try:
        table = pd.read_csv(path)
    except (UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        raise InputError(path, f"not a readable CSV ({error})") from None
    if table.empty:
        raise InputError(path, "CSV has no rows")
    return table
