"""The options of the video-to-angles stages (`PoseOptions`), read and checked.

Packaged defaults (`defaults.toml`), then a user's TOML file, then the options given on the
command line; a bad value raises `InputError` naming the file or the option.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from tennis_coach import kinematics
from tennis_coach.config import build, load_toml, override
from tennis_coach.errors import InputError
from tennis_coach.foreground import ForegroundConfig
from tennis_coach.pose.chunks import ChunkOptions
from tennis_coach.small_player import PLAYERS


@dataclass(frozen=True)
class PoseOptions:
    """Options of the video-to-angles stages (see `defaults.toml`)."""

    use_crop: bool = True
    foreground_every: int = 5  # region growing on every n-th frame; the skeleton moves the crop
    crop_margin: float = 0.3
    min_crop_px: int = 96
    max_side_px: int = 1280
    min_detection_confidence: float = 0.5
    handedness: str = "auto"
    slow_motion: float = 1.0  # the clip plays this many times slower than real time
    start_frame: int = 0
    end_frame: int | None = None
    player: str = "auto"  # near|far: follow that player on an upscaled crop (not in the cache key)
    foreground: ForegroundConfig = field(default_factory=ForegroundConfig)
    kinematics: kinematics.KinematicsConfig = field(default_factory=kinematics.KinematicsConfig)
    chunks: ChunkOptions = field(default_factory=ChunkOptions)  # a long clip's chunks

    @classmethod
    def from_config(cls, path: Path | None = None, *, cutoff_hz: float | None = None,
                    workers: int | None = None, keep_cache: bool | None = None,
                    scheduler: str | None = None, **changes: Any) -> "PoseOptions":
        """Packaged defaults, then the TOML file at `path`, then the given non-None options.

        Values from the file are checked naming the file, options naming the option
        (`--cutoff-hz`, `--slow-motion`, `--start`, `--end`, `--workers`); InputError on the
        first problem.
        """
        config = load_toml(path)
        options = override(
            build(cls, config["pose"]), foreground=build(ForegroundConfig, config["foreground"]),
            kinematics=build(kinematics.KinematicsConfig, config["kinematics"]),
            chunks=build(ChunkOptions, config["chunks"]))
        _check_values(options, path)
        given = {k: v for k, v in changes.items() if v is not None}
        options = override(options, **given)
        if cutoff_hz is not None:
            options = replace(options, kinematics=replace(options.kinematics, cutoff_hz=cutoff_hz))
            given["cutoff_hz"] = cutoff_hz
        chunking = {k: v for k, v in (("workers", workers), ("keep_cache", keep_cache),
                                      ("scheduler", scheduler)) if v is not None}
        options = replace(options, chunks=replace(options.chunks, **chunking))
        given.update(chunking)
        _check_values(options, None, given)
        return options


# Option checks: field -> (command-line option, test, what the value must be).
OPTION_CHECKS: dict[str, tuple[str, Any, str]] = {
    "cutoff_hz": ("--cutoff-hz", lambda v: math.isfinite(v) and v > 0,
                  "positive and finite (Hz)"),
    "slow_motion": ("--slow-motion", lambda v: math.isfinite(v) and v > 0,
                    "positive and finite"),
    "handedness": ("--left-handed/--right-handed", lambda v: v in ("auto", "right", "left"),
                   '"auto", "right" or "left"'),
    "start_frame": ("--start", lambda v: v >= 0, "a frame number >= 0"),
    "player": ("--player", lambda v: v in PLAYERS, '"auto", "near" or "far"'),
    "min_detection_confidence": ("", lambda v: 0 <= v <= 1, "in [0, 1]"),
    "min_confidence": ("", lambda v: 0 <= v <= 1, "in [0, 1]"),
    "crop_margin": ("", lambda v: v >= 0, ">= 0"),
    "foreground_every": ("", lambda v: v >= 1, ">= 1"),
    "min_crop_px": ("", lambda v: v > 0, "> 0"),
    "max_side_px": ("", lambda v: v >= 64, ">= 64"),
    "hampel_window": ("", lambda v: v >= 1, ">= 1"),
    "max_gap_frames": ("", lambda v: v >= 0, ">= 0"),
    "filter_order": ("", lambda v: 1 <= v <= 8, "in [1, 8]"),
    "workers": ("--workers", lambda v: v is None or v >= 1, "at least 1"),
    "chunk_frames": ("", lambda v: v >= 1, ">= 1"),
    "overlap_frames": ("", lambda v: v >= 0, ">= 0"),
    "chunk_multiple": ("", lambda v: v >= 1, ">= 1"),
}


def _check_values(options: PoseOptions, path: Path | None,
                  given: dict[str, Any] | None = None) -> None:
    """InputError naming the file (`given` None) or the option of the first bad value."""
    values = {**asdict(options.chunks), **asdict(options.kinematics), **asdict(options)}
    for name, (option, test, must_be) in OPTION_CHECKS.items():
        if given is None and not test(values[name]):
            raise InputError(path, f"{name} must be {must_be}, got {values[name]!r}")
        if given is not None and name in given and not test(values[name]):
            raise InputError(option, f"must be {must_be}, got {values[name]!r}")
    end = options.end_frame
    if given is not None and end is not None and end <= options.start_frame:
        raise InputError("--end", f"must be after --start ({options.start_frame}), got {end}")


def check_cutoff(options: PoseOptions, fps: float, path: str | Path) -> None:
    """InputError unless the low-pass cutoff is below the Nyquist frequency of `fps`."""
    nyquist_hz = fps / 2
    if options.kinematics.cutoff_hz >= nyquist_hz:
        real = " in real time" if options.slow_motion != 1 else ""
        raise InputError(path, f"cutoff_hz {options.kinematics.cutoff_hz:g} Hz is at or above "
                               f"the Nyquist frequency {nyquist_hz:g} Hz of this clip "
                               f"({fps:g} fps{real}): give a lower --cutoff-hz or "
                               f"[kinematics] cutoff_hz")
