"""Helpers of the web app's tests: tiny generated clips, free ports, a real server process."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

from tennis_coach.synth import StrokeParams, render_stroke, write_clip

KEYPOINT_SIZE = (160, 120)  # keypoint files: the frames are never read, render them small
VIDEO_SIZE = (320, 240)  # big enough for the pose model to find the rendered player


def keypoint_clip(folder: Path, name: str, knee_scale: float = 1.0, seed: int = 0) -> Path:
    """A rendered forehand's exact skeleton as our keypoint JSON (analyzed without pose)."""
    clip = render_stroke(StrokeParams(size=KEYPOINT_SIZE, knee_scale=knee_scale, seed=seed))
    path = folder / f"{name}.keypoints.json"
    clip.truth.save(path)
    return path


def video_clip(folder: Path, name: str, knee_scale: float = 1.0, seed: int = 0) -> Path:
    """A rendered forehand as an MP4 (2 s at 30 fps)."""
    return write_clip(render_stroke(StrokeParams(size=VIDEO_SIZE, knee_scale=knee_scale,
                                                 seed=seed)), folder / name)["video"]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class Server:
    """`tennis-coach serve` in its own process group, on a free port."""

    def __init__(self, data: Path, *args: str):
        self.port = free_port()
        env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONUNBUFFERED": "1"}
        self.process = subprocess.Popen(
            [sys.executable, "-m", "tennis_coach.cli", "serve", "--data", str(data), "--port",
             str(self.port), "--workers", "1", *args], stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True, env=env, start_new_session=True)
        line = self.process.stdout.readline()
        if "serving" not in line:
            self.kill()
            raise RuntimeError(f"the server did not start: {line}{self.process.stdout.read()}")
        self.url = re.search(r"http://\S+", line)[0].split("?")[0].rstrip("/")
        self.client = httpx.Client(base_url=self.url, timeout=30)

    def kill(self) -> None:
        """SIGKILL the whole process group (the server and its Dask workers)."""
        if self.process.poll() is None:
            os.killpg(self.process.pid, signal.SIGKILL)
        self.process.wait(10)

    def stop(self) -> int:
        """Ctrl-C, as a teacher stops it; the exit code."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                return self.process.wait(30)
            except subprocess.TimeoutExpired:
                self.kill()
        return self.process.returncode


def make_class(client: httpx.Client, name: str = "Class", student: str = "Ana",
               sessions: tuple[str, ...] = ("before",)) -> tuple[int, int, list[int]]:
    """(class id, student id, session ids) made through the forms."""
    made = client.post("/classes", data={"name": name})
    class_id = int(made.headers["location"].rsplit("/", 1)[1])
    added = client.post(f"/classes/{class_id}/students", data={"name": student})
    student_id = int(added.headers["location"].rsplit("/", 1)[1])
    for k, label in enumerate(sessions):
        client.post(f"/classes/{class_id}/sessions", data={"date": f"2026-0{k + 1}-01",
                                                           "label": label})
    ids = sorted(int(i) for i in re.findall(r'/sessions/(\d+)/clips',
                                            client.get(f"/classes/{class_id}/students/"
                                                       f"{student_id}").text))
    return class_id, student_id, ids


def upload(client: httpx.Client, class_id: int, student_id: int, session_id: int, path: Path,
           name: str | None = None) -> httpx.Response:
    return client.post(f"/api/classes/{class_id}/students/{student_id}/sessions/{session_id}"
                       "/clips", content=path.read_bytes(),
                       headers={"X-File-Name": name or path.name})


def wait_done(client: httpx.Client, class_id: int, clip_id: int, timeout: float = 120,
              seen: list | None = None) -> dict:
    """The clip's status once done or failed (every status polled appended to `seen`)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        status = client.get(f"/api/classes/{class_id}/clips/{clip_id}").json()
        if seen is not None:
            seen.append(status)
        if status["status"] in ("done", "failed"):
            return status
        time.sleep(0.2)
    raise TimeoutError(f"clip {clip_id} not finished in {timeout} s")
