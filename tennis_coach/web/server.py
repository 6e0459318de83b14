"""`tennis-coach serve`: one server per data folder (a lock), the database migrated, the job
runner started, the site on 127.0.0.1 (or `--host` with a `--token`), stopped by Ctrl-C."""

from __future__ import annotations

import contextlib
import fcntl
import secrets
import socket
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from tennis_coach.errors import InputError

LOOPBACK = ("127.0.0.1", "localhost", "::1")
DEFAULT_DATA = Path("tennis-coach-data")


@dataclass(frozen=True)
class ServeOptions:
    """The command's options."""

    data: Path = DEFAULT_DATA
    port: int = 8000
    host: str = "127.0.0.1"
    workers: int | None = None
    scheduler: str | None = None
    token: str | None = None
    max_upload_mb: int = 500
    demo: bool = False


def serve(options: ServeOptions) -> None:
    """Run the site until interrupted."""
    import uvicorn

    _check(options)
    with data_lock(options.data) as data, _listening(options) as sock:
        context = build_context(data, options)
        runner = context.runner.start()
        try:
            if options.demo:
                from tennis_coach.web.demo import install_demo

                install_demo(context)
            from tennis_coach.web.app import create_app

            server = uvicorn.Server(uvicorn.Config(create_app(context), log_level="warning",
                                                   access_log=False))
            print(f"tennis-coach: serving {_address(sock, options)} (data in {options.data}); "
                  "Ctrl-C stops", flush=True)
            with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C is how it stops
                server.run(sockets=[sock])
        finally:
            runner.stop()
    print("tennis-coach: stopped", flush=True)


def _check(options: ServeOptions) -> None:
    if options.host not in LOOPBACK and not options.token:
        raise InputError("--host", f"serving on {options.host} opens the site to the network: "
                                   "give a --token (e.g. --token "
                                   f"{secrets.token_urlsafe(16)}) that the link must carry")
    if options.token is not None and len(options.token) < 12:
        raise InputError("--token", "must be at least 12 characters")
    if options.workers is not None and options.workers < 1:
        raise InputError("--workers", f"must be at least 1, got {options.workers}")
    if not 1 <= options.max_upload_mb <= 1 << 20:
        raise InputError("--max-upload-mb", f"must be at least 1, got {options.max_upload_mb}")
    if not 0 <= options.port <= 65535:
        raise InputError("--port", f"must be within 0-65535, got {options.port}")


@contextlib.contextmanager
def data_lock(folder: Path) -> Iterator[object]:
    """The data folder, prepared and locked for this process (released when it ends, even
    killed); InputError when another server holds it."""
    from tennis_coach.files import check_output_dir
    from tennis_coach.web.storage import DataFolder

    check_output_dir(folder)
    data = DataFolder(Path(folder))
    data.root.mkdir(parents=True, exist_ok=True)
    handle = open(data.lock, "a+")
    try:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(folder, "another `tennis-coach serve` is using this data folder"
                             ) from None
        yield data.prepare()
    finally:
        handle.close()


@contextlib.contextmanager
def _listening(options: ServeOptions) -> Iterator[socket.socket]:
    family = socket.AF_INET6 if ":" in options.host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((options.host, options.port))
    except OSError as error:
        sock.close()
        raise InputError(f"{options.host}:{options.port}", f"cannot listen there: "
                                                           f"{error.strerror}") from None
    sock.listen(128)
    try:
        yield sock
    finally:
        sock.close()


def _address(sock: socket.socket, options: ServeOptions) -> str:
    host, port = sock.getsockname()[:2]
    shown = f"[{host}]" if ":" in host else host
    return f"http://{shown}:{port}/" + (f"?token={options.token}" if options.token else "")


def build_context(data, options: ServeOptions):
    """The app's context: database, job runner (not started), limits."""
    from tennis_coach.evaluation.tasks import BatchOptions
    from tennis_coach.web.context import Context
    from tennis_coach.web.db import open_database
    from tennis_coach.web.jobs import JobRunner

    sessions = open_database(data.database)
    batch = BatchOptions()
    runner = JobRunner(data, sessions, batch, options.workers, options.scheduler)
    return Context(data, sessions, runner, batch, batch.fingerprint(),
                   max_upload_bytes=options.max_upload_mb << 20, token=options.token)

