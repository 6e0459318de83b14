"""BlazePose (MediaPipe Pose, legacy `solutions` API) on an image or on a crop of it.

Pinned to mediapipe 0.10.14: the last release whose wheel ships the BlazePose model files
(`pose_detection.tflite`, `pose_landmark_full.tflite`) and works with numpy 2, so the model runs
offline; only `model_complexity=1` is in the wheel (0 and 2 download files at run time).
"""

from __future__ import annotations

import contextlib
import os
import sys
import warnings
from collections.abc import Iterator
from dataclasses import dataclass

import cv2
import numpy as np

from tennis_coach.errors import InputError
from tennis_coach.pose.skeleton import BLAZEPOSE_LANDMARKS

MEDIAPIPE_VERSION = "0.10.14"
INSTALL_HINT = f"pip install --no-deps mediapipe=={MEDIAPIPE_VERSION}"


@contextlib.contextmanager
def _quiet_native_stderr() -> Iterator[None]:
    """Silence what MediaPipe's C++ side prints on start-up (absl/TFLite info lines)."""
    sys.stderr.flush()
    saved = os.dup(2)
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def _import_mediapipe():
    os.environ.setdefault("GLOG_minloglevel", "2")
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "3")
    warnings.filterwarnings("ignore", message="SymbolDatabase.GetPrototype", category=UserWarning)
    try:
        import mediapipe as mp
    except ImportError:
        raise InputError(None, f"the pose model needs mediapipe: run `{INSTALL_HINT}`") from None
    return mp


@dataclass(frozen=True)
class Landmarks:
    """BlazePose output for one image: (33, 3) x, y in full-frame pixels, visibility; and the
    world landmarks, (33, 3) metres from the hips' midpoint (None when the graph gives none)."""

    points: np.ndarray
    world_xyz: np.ndarray | None = None


class BlazePose:
    """One MediaPipe Pose graph in video (tracking) mode; feed it a clip's frames in order."""

    def __init__(self, min_detection_confidence: float = 0.5, min_tracking_confidence: float = 0.5,
                 enable_segmentation: bool = False):
        mp = _import_mediapipe()
        with _quiet_native_stderr():
            self._pose = mp.solutions.pose.Pose(
                static_image_mode=False, model_complexity=1, smooth_landmarks=True,
                enable_segmentation=enable_segmentation,
                min_detection_confidence=min_detection_confidence,
                min_tracking_confidence=min_tracking_confidence)
            # The graph's threads load the models (and log) asynchronously; one blank frame
            # makes that happen now, while stderr is silenced.
            self._pose.process(np.zeros((64, 64, 3), np.uint8))
        self.segmentation: np.ndarray | None = None  # last segmentation mask (full image)

    def process(self, image_bgr: np.ndarray, crop: tuple[int, int, int, int] | None = None
                ) -> Landmarks | None:
        """Landmarks of the person in `image_bgr`, or in its `crop` (x0, y0, x1, y1) px."""
        x0, y0 = (crop[0], crop[1]) if crop else (0, 0)
        part = image_bgr[crop[1]:crop[3], crop[0]:crop[2]] if crop else image_bgr
        rgb = cv2.cvtColor(part, cv2.COLOR_BGR2RGB)
        with _quiet_native_stderr():  # each sub-model logs when it first runs
            result = self._pose.process(rgb)
        self.segmentation = getattr(result, "segmentation_mask", None)
        if result.pose_landmarks is None:
            return None
        h, w = part.shape[:2]
        points = np.array([[lm.x * w + x0, lm.y * h + y0, lm.visibility]
                           for lm in result.pose_landmarks.landmark])
        world = getattr(result, "pose_world_landmarks", None)
        return Landmarks(points, None if world is None else np.array(
            [[lm.x, lm.y, lm.z] for lm in world.landmark]))

    def restart(self) -> None:
        """Forget the frames seen so far (tracking, smoothing), as a newly loaded model would."""
        with _quiet_native_stderr():
            self._pose.reset()
            self._pose.process(np.zeros((64, 64, 3), np.uint8))

    def close(self) -> None:
        with _quiet_native_stderr():  # a graph closed before its first frame still logs
            self._pose.close()

    def __enter__(self) -> "BlazePose":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = ["BLAZEPOSE_LANDMARKS", "BlazePose", "INSTALL_HINT", "Landmarks", "MEDIAPIPE_VERSION"]
