"""`tennis-coach serve` as a real process: one server per data folder, --host needs a token,
Ctrl-C stops it, and a SIGKILL with jobs pending loses nothing (restart-after-kill)."""

from __future__ import annotations

import sqlite3

import pytest

pytest.importorskip("fastapi")

from conftest import run_cli  # noqa: E402
from web_support import Server, keypoint_clip, make_class, upload, wait_done  # noqa: E402


def test_host_needs_a_token(tmp_path):
    refused = run_cli("serve", "--data", str(tmp_path / "d"), "--host", "0.0.0.0",
                      fresh=True)
    assert refused.returncode == 2
    assert refused.stderr.count("\n") == 1 and "--token" in refused.stderr
    assert not (tmp_path / "d").exists()


def test_kill_with_jobs_pending_then_restart(tmp_path):
    clips = [keypoint_clip(tmp_path, f"c{k}", knee_scale=0.3 + 0.2 * k, seed=k)
             for k in range(4)]
    data = tmp_path / "data"
    server = Server(data)
    try:
        second = run_cli("serve", "--data", str(data), "--port", "0", fresh=True)
        assert second.returncode == 2 and second.stderr.count("\n") == 1
        assert "another `tennis-coach serve` is using this data folder" in second.stderr
        class_id, student_id, (session,) = make_class(server.client)
        first = upload(server.client, class_id, student_id, session, clips[0]).json()
        assert wait_done(server.client, class_id, first["clip"])["status"] == "done"
        pending = [upload(server.client, class_id, student_id, session, c).json()["clip"]
                   for c in clips[1:]]
    finally:
        server.kill()  # SIGKILL, right after the uploads: their jobs are pending or running
    with sqlite3.connect(data / "tennis-coach.db") as connection:
        states = dict(connection.execute("SELECT status, count(*) FROM analyses "
                                          "GROUP BY status").fetchall())
    assert states.get("queued", 0) >= 1  # killed with jobs still to do
    computed_before = (data / "results" / ".clips" / "computed.log").read_text().split()
    restarted = Server(data)
    try:
        done = [wait_done(restarted.client, class_id, i) for i in [first["clip"], *pending]]
        assert all(s["status"] == "done" and s["scores"] for s in done)
        page = restarted.client.get(f"/classes/{class_id}").text
        assert 'id="table1"' in page and "still being analyzed" not in page
        assert restarted.stop() == 0  # Ctrl-C: a clean stop
    finally:
        restarted.kill()
    computed = (data / "results" / ".clips" / "computed.log").read_text().split()
    assert computed[:len(computed_before)] == computed_before
    assert computed.count(computed_before[0]) == 1  # the finished clip was not computed again
    assert len(set(computed)) == 4
    leftovers = [p for p in data.rglob("*") if ".tmp." in p.name]
    assert leftovers == []  # no half-written file under any name
