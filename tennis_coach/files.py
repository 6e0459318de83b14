"""Output files: atomic writes, one run's outputs replaced together, checked output folders.

Every temporary file of ours is named `.<stem>.tmp.<pid>.<random><suffix>` beside its target;
`check_output_dir` removes those left by a killed process before a command writes in a folder.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import signal
import tempfile
import threading
from collections.abc import Iterable, Iterator
from pathlib import Path
from types import TracebackType

from tennis_coach.errors import InputError

# The middle suffixes of what `pose` and `analyze` write (`serve.keypoints.json` -> `serve`).
OUTPUT_SUFFIXES = ("keypoints", "raw_keypoints", "angles", "annotated", "summary", "analysis",
                   "report")
FORBIDDEN_ROOTS = (Path("/proc"), Path("/sys"), Path("/dev"))
DIGEST_BLOCK_BYTES = 1 << 20
# mkstemp's 8 random characters; names without a pid come from earlier versions: stale.
TEMP_NAME = re.compile(r"^\..*\.tmp\.(?:(?P<pid>\d+)\.)?[a-z0-9_]{8}(\.[^.]+)?$")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _umask()


def temp_path(path: str | Path) -> Path:
    """A new empty temporary file beside `path`, with its suffix (writers pick the format)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.tmp.{os.getpid()}.",
                               suffix=path.suffix)
    os.close(fd)
    return Path(tmp)


def _publish(tmp: Path, path: Path) -> None:
    os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp creates 0600 files
    os.replace(tmp, path)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside `path`; on success it replaces `path`, on any error it is
    removed."""
    path = Path(path)
    tmp = temp_path(path)
    try:
        yield tmp
        _publish(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Write text or bytes to `path` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data.encode() if isinstance(data, str) else data)


class OutputSet:
    """The files of one run, replaced together.

    ```
    with OutputSet(outdir, replaces=[f"{stem}.annotated.mp4"]) as outputs:
        write_something(outputs.path(f"{stem}.keypoints.json"))   # a temporary path
    ```
    `path(name)` gives a temporary file to write `outdir/name` to. When the block ends without
    error, every temporary file is renamed to its final name (SIGINT and SIGTERM held off while
    renaming) and the files named in `replaces` that this run did not write are removed (an
    old run's outputs never stay beside the new ones); on any error every temporary file is
    removed and the folder keeps the previous run's files. `final(name)` is the final path.
    """

    def __init__(self, folder: str | Path, replaces: Iterable[str] = ()):
        self.folder = Path(folder)
        self.replaces = tuple(replaces)
        self._temps: dict[str, Path] = {}

    def path(self, name: str) -> Path:
        if name not in self._temps:
            self._temps[name] = temp_path(self.folder / name)
        return self._temps[name]

    def final(self, name: str) -> Path:
        return self.folder / name

    def __enter__(self) -> "OutputSet":
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 traceback: TracebackType | None) -> None:
        if kind is not None:
            self.discard()
            return
        try:
            with _signals_held():
                for name, tmp in self._temps.items():
                    _publish(tmp, self.final(name))
                for name in set(self.replaces) - set(self._temps):
                    self.final(name).unlink(missing_ok=True)
        finally:
            self.discard()

    def discard(self) -> None:
        """Remove the temporary files not yet renamed."""
        for tmp in self._temps.values():
            tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """Delay SIGINT and SIGTERM (main thread only) until the block is done."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, held)


def output_stem(path: str | Path) -> str:
    """A clip's name without its extension and our output suffixes (`x.keypoints.json` -> `x`)."""
    stem = Path(path).stem
    while True:
        base, dot, last = stem.rpartition(".")
        if not (dot and base and last in OUTPUT_SUFFIXES):
            return stem
        stem = base


def check_output_dir(path: str | Path) -> Path:
    """InputError unless `path` is, or can be made, a writable folder outside /proc, /sys and
    /dev; then remove our temporary files that killed runs left in it. Creates nothing."""
    path = Path(path)
    resolved = path.resolve()
    if any(resolved.is_relative_to(root) for root in FORBIDDEN_ROOTS):
        raise InputError(path, "output folder cannot be under /proc, /sys or /dev")
    existing = resolved
    while not existing.exists():
        existing = existing.parent
    if not existing.is_dir():
        what = "output path" if existing == resolved else f"{existing} in the output path"
        raise InputError(path, f"{what} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError(path, f"output folder {existing} is not writable")
    if existing == resolved:
        remove_stale_temp_files(resolved)
    return path


def remove_stale_temp_files(folder: Path) -> list[Path]:
    """Delete our temporary files in `folder` whose process is gone; returns them."""
    removed = []
    for entry in folder.iterdir():
        match = TEMP_NAME.match(entry.name)
        pid = match and match["pid"]
        if match and entry.is_file() and not (pid and _process_alive(int(pid))):
            entry.unlink(missing_ok=True)
            removed.append(entry)
    return removed


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def file_digest(path: str | Path) -> str:
    """sha256 of a file's bytes, read a block at a time."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while block := handle.read(DIGEST_BLOCK_BYTES):
            digest.update(block)
    return digest.hexdigest()
