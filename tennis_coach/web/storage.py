"""The data folder (`--data`) and uploads: files named by content, accepted by content.

Layout: `tennis-coach.db` (the database), `serve.lock` (one server per folder), `clips/` (the
uploaded clips as `<sha256>.<kind's suffix>`), `results/.clips/` (the evaluation engine's clip
store: each analysis's record and report page by key), `videos/<key>.mp4` (the browser video),
`classes/<id>/` (the class report and its tables), `uploads/` (uploads being received). Every
file is written atomically (a temporary name, then a rename), so a killed server leaves no half
file under a final name; names never come from the client.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import AsyncIterator
from dataclasses import dataclass
from pathlib import Path

from tennis_coach.errors import InputError
from tennis_coach.files import remove_stale_temp_files, temp_path

DEFAULT_MAX_UPLOAD_MB = 500
TEXT_SNIFF_BYTES = 1 << 16
SNIFF_SIDE_PX = 160  # frames are decoded this small to check a video end to end
# PyAV's container names -> the stored clip's suffix (anything else decodable: .mp4)
CONTAINER_SUFFIXES = {"matroska,webm": ".mkv", "avi": ".avi"}


class UploadRejected(Exception):
    """An upload the site refuses: HTTP status and one line for the teacher."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status
        self.message = message


@dataclass(frozen=True)
class DataFolder:
    """The paths of a data folder."""

    root: Path

    @property
    def database(self) -> Path:
        return self.root / "tennis-coach.db"

    @property
    def lock(self) -> Path:
        return self.root / "serve.lock"

    @property
    def results(self) -> Path:
        return self.root / "results"

    def clip(self, blob: str) -> Path:
        return self.root / "clips" / blob

    def video(self, key: str) -> Path:
        return self.root / "videos" / f"{key}.mp4"

    def class_folder(self, class_id: int) -> Path:
        return self.root / "classes" / str(int(class_id))

    def prepare(self) -> DataFolder:
        """Create the folders; remove temporary files that a killed server left."""
        for name in ("clips", "videos", "uploads", "classes", "results"):
            (self.root / name).mkdir(parents=True, exist_ok=True)
            remove_stale_temp_files(self.root / name)
        return self


@dataclass(frozen=True)
class StoredClip:
    """An accepted upload: its file name under clips/, kind and size."""

    blob: str
    kind: str  # video or keypoints
    size: int


async def receive(chunks: AsyncIterator[bytes], data: DataFolder, declared: int | None,
                  limit: int) -> tuple[Path, str, int]:
    """Stream an upload to a temporary file: (path, sha256, size); 413 past `limit` bytes,
    refused from the declared length before reading when it is larger."""
    if declared is not None and declared > limit:
        raise UploadRejected(413, f"the file is {declared / 2**20:.0f} MB, larger than the "
                                  f"limit of {limit / 2**20:.0f} MB")
    tmp = temp_path(data.root / "uploads" / "upload")
    digest, size = hashlib.sha256(), 0
    try:
        with open(tmp, "wb") as out:
            async for chunk in chunks:
                size += len(chunk)
                if size > limit:
                    raise UploadRejected(413, f"the file is larger than the limit of "
                                              f"{limit / 2**20:.0f} MB")
                digest.update(chunk)
                out.write(chunk)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if size == 0:
        tmp.unlink(missing_ok=True)
        raise UploadRejected(400, "the file is empty")
    return tmp, digest.hexdigest(), size


def accept(tmp: Path, sha256: str, size: int, data: DataFolder, name: str) -> StoredClip:
    """Check the received file by its content (a video that decodes to the end, or a keypoint
    file that parses) and move it to clips/<sha256><suffix>; UploadRejected otherwise."""
    try:
        kind, suffix = sniff(tmp, name)
        blob = f"{sha256}{suffix}"
        final = data.clip(blob)
        if final.exists():
            tmp.unlink()
        else:
            os.replace(tmp, final)
        return StoredClip(blob, kind, size)
    finally:
        tmp.unlink(missing_ok=True)


def sniff(path: Path, name: str) -> tuple[str, str]:
    """("video" or "keypoints", suffix to store it under) from the file's content."""
    with open(path, "rb") as handle:
        head = handle.read(TEXT_SNIFF_BYTES)
    text = _as_text(head)
    if text is not None:
        suffix = ".json" if text.lstrip().startswith(("{", "[")) else ".csv"
        _check_keypoints(path, suffix, name)
        return "keypoints", suffix
    return "video", _check_video(path, name)


def _as_text(head: bytes) -> str | None:
    """The start of the file as text, or None for binary content."""
    if b"\0" in head:
        return None
    try:
        return head.decode("utf-8")
    except UnicodeDecodeError as error:  # a multi-byte character cut at the end is still text
        return head[:error.start].decode("utf-8") if error.start > len(head) - 4 else None


def _check_keypoints(path: Path, suffix: str, name: str) -> None:
    """The keypoint readers of `tennis-coach analyze` must read a skeleton from it."""
    from tennis_coach.pose.sequence import load_keypoints

    named = path.with_name(path.name + suffix)
    os.link(path, named)
    try:
        sequence = load_keypoints(named)
        if not sequence.detected().any():
            raise UploadRejected(415, f"{name}: no frame with a skeleton in the keypoint file")
    except InputError as error:
        raise UploadRejected(415, f"{name}: not a video, and not a keypoint file: "
                                  f"{error.problem}") from None
    finally:
        named.unlink(missing_ok=True)


def _check_video(path: Path, name: str) -> str:
    """Decode every frame (small) as `tennis-coach analyze` reads them; the stored suffix."""
    from tennis_coach.video import iter_frames

    try:
        frames = sum(1 for _ in iter_frames(path, max_side_px=SNIFF_SIDE_PX))
    except InputError as error:
        raise UploadRejected(415, f"{name}: not a video or keypoint file that can be read "
                                  f"({error.problem})") from None
    if frames == 0:
        raise UploadRejected(415, f"{name}: the video has no frame")
    return _container_suffix(path)


def _container_suffix(path: Path) -> str:
    import av

    try:
        with av.open(str(path)) as container:
            return CONTAINER_SUFFIXES.get(container.format.name, ".mp4")
    except (av.FFmpegError, OSError):
        return ".mp4"


def display_name(raw: str | None) -> str:
    """The client's file name, for display only: its last part, printable, at most 120 chars."""
    base = (raw or "").replace("\\", "/").rsplit("/", 1)[-1]
    clean = "".join(c for c in base if c.isprintable()).strip()
    return clean[:120] or "clip"

