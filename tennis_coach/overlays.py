"""Screen recordings: frames a video player's overlay darkens, and a paused frame repeated.

A clip recorded from a screen can hold stretches where the player was paused: the video
player dims the picture and draws its controls over it, and the same frame is repeated for as
long as the pause lasts. Those frames show no motion of the player; the pose stage drops them
as gaps (`OverlayScan.dropped`) and warns, instead of analysing a frozen or dimmed picture.

Per frame, on a small grey copy: the mean grey level (a frame darker than `dim_ratio` x the
clip's bright level, its 90th percentile, is dimmed) and whether the frame repeats the one
before (`repeat_level`: nearly every pixel within a grey level or two). A single repeat is
common (a 25 fps source stored at 50 fps repeats every other frame), and a player standing
still before a static camera can repeat a few frames; repeats in a row lasting `paused_s`
(by the frames' times) are a pause.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

SCAN_WIDTH_PX = 160  # frames are compared on a copy this wide
BRIGHT_PERCENTILE = 90  # the clip's bright level: this percentile of its frames' mean grey


@dataclass(frozen=True)
class OverlayConfig:
    dim_ratio: float = 0.85  # dimmed: mean grey below this share of the clip's bright level
    repeat_level: float = 2.0  # repeated: 99.5 % of pixels within this many grey levels
    paused_s: float = 1.0  # repeats in a row for this long: the recording was paused


@dataclass(frozen=True)
class OverlayScan:
    """Per frame: mean grey level, repeat of the previous frame; which frames to drop."""

    mean_grey: np.ndarray  # (T,)
    repeated: np.ndarray  # (T,) bool
    dimmed: np.ndarray  # (T,) bool
    paused: np.ndarray  # (T,) bool

    @property
    def dropped(self) -> np.ndarray:
        return self.dimmed | self.paused

    def warning(self) -> str | None:
        """One line saying which frames were dropped, or None when none was."""
        if not self.dropped.any():
            return None
        return (f"{int(self.dropped.sum())} of {len(self.dropped)} frames dropped as gaps: "
                f"{int(self.dimmed.sum())} dimmed by a video player's overlay, "
                f"{int(self.paused.sum())} a paused frame repeated (a screen recording)")


class OverlayScanner:
    """Feed a clip's frames in order with `add`, then read the scan with `result`."""

    def __init__(self, config: OverlayConfig = OverlayConfig()):
        self.config = config
        self._previous: np.ndarray | None = None
        self._means: list[float] = []
        self._repeats: list[bool] = []
        self._times_s: list[float] = []

    def add(self, image_bgr: np.ndarray, time_s: float) -> None:
        """Measure one frame, shown at `time_s`."""
        self._times_s.append(time_s)
        height = max(1, round(image_bgr.shape[0] * SCAN_WIDTH_PX / image_bgr.shape[1]))
        small = cv2.cvtColor(cv2.resize(image_bgr, (SCAN_WIDTH_PX, height),
                                        interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2GRAY)
        grey = small.astype(np.float32)
        self._means.append(float(grey.mean()))
        self._repeats.append(self._previous is not None and float(
            np.percentile(np.abs(grey - self._previous), 99.5)) < self.config.repeat_level)
        self._previous = grey

    def result(self) -> OverlayScan:
        """The scan of the frames added so far."""
        means = np.array(self._means, float)
        repeated = np.array(self._repeats, bool)
        bright = np.percentile(means, BRIGHT_PERCENTILE) if len(means) else 0.0
        dimmed = means < self.config.dim_ratio * bright
        paused = paused_runs(repeated, np.array(self._times_s, float), self.config.paused_s)
        return OverlayScan(means, repeated, dimmed, paused)


def paused_runs(repeated: np.ndarray, times_s: np.ndarray, min_s: float) -> np.ndarray:
    """True over every run of repeated frames (with the frame they repeat) lasting `min_s`."""
    paused = np.zeros(len(repeated), bool)
    start = None
    for k, value in enumerate(np.append(repeated, False)):
        if value and start is None:
            start = max(k - 1, 0)
        elif not value and start is not None:
            if times_s[k - 1] - times_s[start] >= min_s:
                paused[start:k] = True
            start = None
    return paused
