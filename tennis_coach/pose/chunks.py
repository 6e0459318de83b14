"""A long clip's pose in chunks: the plan, the raw pose of a frame range, stitching, the cache.

A clip longer than `ChunkOptions.chunk_frames` is split by frame range into chunks of equal
length, a multiple of `ChunkOptions.chunk_multiple` of them whatever the number of workers:
the skeleton does not depend on how many workers ran it, and 1, 2 or 4 workers get the same
share. Each chunk but the first also reads the `overlap_frames` before its own range, so that
the crop, the background model and BlazePose's tracking have settled when its own frames
begin; those warm-up frames are dropped when the chunks are stitched, where the earlier chunk
(which has followed the player since its own start) wins. Every frame is then taken from
exactly one chunk: none is duplicated or dropped.

Finished chunks are kept as `.npz` files under `ChunkCache.folder`, named by the clip's content
hash, the pose options and the chunk's frame range, so that a killed run computes only the
chunks still missing.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import shutil
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from tennis_coach.files import file_digest, remove_stale_temp_files, write_atomic

CACHE_FORMAT = 1  # bump when a chunk file's content changes meaning
# Options that do not change the raw pose (cleaning, side, timing, range, chunking)
NOT_POSE_OPTIONS = ("kinematics", "handedness", "slow_motion", "start_frame", "end_frame",
                    "chunks")


@dataclass(frozen=True)
class ChunkOptions:
    """How a long clip's pose is split and run (see the module docstring)."""

    chunk_frames: int = 900  # longest chunk; a clip up to this long is not split
    overlap_frames: int = 45  # warm-up read before each chunk but the first, then dropped
    # a split clip's chunks come in a multiple of this, whatever the workers (the same plan on
    # 1, 2 or 4 workers: the same skeleton, an even share)
    chunk_multiple: int = 4
    workers: int | None = None  # worker processes (None: one per core)
    # run the chunks as tasks on the Dask cluster at this address instead (its workers read
    # the clip by the same path); None: worker processes here
    scheduler: str | None = None
    keep_cache: bool = False  # keep the finished chunks after the run
    cache_dir: Path | None = None  # None: $XDG_CACHE_HOME/tennis_coach/chunks

    def cache_root(self) -> Path:
        """The folder that holds every clip's chunk folder."""
        if self.cache_dir is not None:
            return Path(self.cache_dir)
        base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
        return Path(base) / "tennis_coach" / "chunks"


@dataclass(frozen=True)
class Chunk:
    """Frames [start, end) are this chunk's own; it reads from `read_from` (<= start)."""

    index: int
    read_from: int
    start: int
    end: int
    last: bool = False  # the clip's last chunk: read to the end of the clip

    @property
    def name(self) -> str:
        return f"{self.read_from}-{self.start}-{self.end}"

    @property
    def warmup_frames(self) -> int:
        return self.start - self.read_from


@dataclass(frozen=True)
class RawPose:
    """BlazePose's raw output over a run of frames, before it becomes a `SkeletonSequence`."""

    landmarks: np.ndarray  # (T, 33, 3) x, y in full-frame pixels, visibility (NaN: no pose)
    world_xyz: np.ndarray  # (T, 33, 3) metres from the hips (NaN: none)
    times_s: np.ndarray  # (T,) container times
    frame_index: np.ndarray  # (T,) source frame numbers
    boxes_px: np.ndarray  # (T, 4) player box in full-frame pixels (NaN: not found or no crop)
    used_crop: np.ndarray  # (T,) the pose came from the player crop
    foreground_ms: np.ndarray  # time of each region-growing call
    elapsed_s: float
    player: str = ""  # the small player followed and why (`small_player`; "": full-size path)

    def to_bytes(self) -> bytes:
        """The arrays as an `.npz` file's bytes."""
        buffer = io.BytesIO()
        np.savez(buffer, **{f.name: np.asarray(getattr(self, f.name)) for f in fields(self)})
        return buffer.getvalue()

    @classmethod
    def from_file(cls, path: Path) -> "RawPose":
        with np.load(path) as data:
            return cls(**{f.name: data[f.name] for f in fields(cls)
                           if f.name not in ("elapsed_s", "player")},
                       elapsed_s=float(data["elapsed_s"]),
                       player=str(data["player"]) if "player" in data else "")


def plan_chunks(start: int, end: int, options: ChunkOptions, to_end: bool = True
                ) -> list[Chunk]:
    """The chunks of frames [start, end): one when the range fits in a chunk, else a multiple
    of `chunk_multiple` chunks of equal length (at most `chunk_frames`); with `to_end` (`end`
    is the clip's end) the last reads to the end of the clip."""
    n_frames = end - start
    if n_frames <= options.chunk_frames:
        return [Chunk(0, start, start, end)]
    group = options.chunk_multiple
    count = group * math.ceil(n_frames / (group * options.chunk_frames))
    edges = [start + round(k * n_frames / count) for k in range(count + 1)]
    return [Chunk(k, max(start, a - options.overlap_frames) if k else a, a, b,
                  last=k == count - 1 and to_end)
            for k, (a, b) in enumerate(zip(edges[:-1], edges[1:]))]


def stitch(parts: list[RawPose], chunks: list[Chunk]) -> RawPose:
    """One `RawPose` of the chunks' own frames, in order, numbered from the first chunk's
    first frame; ValueError when two chunks do not meet.

    Chunks are joined by the frames' container times, not by the frame numbers a seek gives
    (a seek by frame number can land a frame or two off): a chunk's own frames start after its
    warm-up, or sooner when the chunk before ended sooner; the chunk before keeps its frames
    before that.
    """
    starts_s = [-np.inf] + [_own_start_s(before, part, chunk) for before, part, chunk
                            in zip(parts[:-1], parts[1:], chunks[1:])] + [np.inf]
    kept = [(part.times_s >= starts_s[k]) & (part.times_s < starts_s[k + 1])
            for k, part in enumerate(parts)]

    def joined(name: str) -> np.ndarray:
        return np.concatenate([getattr(part, name)[rows] for part, rows in zip(parts, kept)])

    landmarks = joined("landmarks")
    return RawPose(landmarks, joined("world_xyz"), joined("times_s"),
                   parts[0].frame_index[0] + np.arange(len(landmarks)), joined("boxes_px"),
                   joined("used_crop"), np.concatenate([part.foreground_ms for part in parts]),
                   float(sum(part.elapsed_s for part in parts)),
                   next((part.player for part in parts if part.player), ""))


def _own_start_s(before: RawPose, part: RawPose, chunk: Chunk) -> float:
    """The time a chunk's own frames start: after its warm-up, or at its first frame after
    the last of the chunk before; ValueError when it begins after that chunk's end."""
    times_s = part.times_s
    if not len(times_s) or times_s[0] > before.times_s[-1]:
        raise ValueError(f"chunk {chunk.name} begins after the end of the chunk before")
    after = times_s[times_s > before.times_s[-1]]
    return float(min(times_s[min(chunk.warmup_frames, len(times_s) - 1)],
                     after[0] if len(after) else np.inf))


def pose_options_key(options: Any) -> str:
    """A digest of the pose options that change the raw pose (`NOT_POSE_OPTIONS` left out)."""
    values = {k: v for k, v in asdict(options).items() if k not in NOT_POSE_OPTIONS}
    text = json.dumps({"format": CACHE_FORMAT, "options": values}, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class ChunkCache:
    """The finished chunks of one clip with one set of pose options."""

    def __init__(self, root: Path, clip: str | Path, options: Any):
        self.folder = Path(root) / f"{file_digest(clip)[:24]}-{pose_options_key(options)}"

    def path(self, chunk: Chunk) -> Path:
        return self.folder / f"{chunk.name}.npz"

    def has(self, chunk: Chunk) -> bool:
        return self.path(chunk).is_file()

    def save(self, chunk: Chunk, raw: RawPose) -> None:
        """Store a finished chunk, atomically (a killed run leaves no partial chunk)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        write_atomic(self.path(chunk), raw.to_bytes())

    def load(self, chunk: Chunk) -> RawPose | None:
        """A stored chunk, or None (also for an unreadable file: computed again)."""
        try:
            return RawPose.from_file(self.path(chunk))
        except (OSError, ValueError, KeyError, EOFError):
            return None

    def open(self) -> None:
        """Make the folder and remove what a killed run left half-written."""
        self.folder.mkdir(parents=True, exist_ok=True)
        remove_stale_temp_files(self.folder)

    def remove(self) -> None:
        """Delete this clip's chunks (the run is complete)."""
        shutil.rmtree(self.folder, ignore_errors=True)
