"""The web app through the framework's test client: every page and endpoint, bad uploads,
concurrent and repeated uploads, escaping, 404 across classes, the token, the schema, and the
class tables against `tennis_coach.evaluate` on the same clips.

The site's analyses run on an in-process Dask cluster (its `--scheduler` path), so the models
load once for the module; the real server process is tested in test_web_server.py."""

from __future__ import annotations

import io
import json
import sqlite3
import threading
from pathlib import Path

import pandas as pd
import pytest

pytest.importorskip("fastapi")
from fastapi.testclient import TestClient  # noqa: E402

from tennis_coach.errors import InputError  # noqa: E402
from tennis_coach.web import db as webdb  # noqa: E402
from tennis_coach.web.app import create_app  # noqa: E402
from tennis_coach.web.server import ServeOptions, build_context, data_lock  # noqa: E402

from web_support import keypoint_clip, make_class, upload, video_clip, wait_done  # noqa: E402

SCRIPT = "<script>alert(1)</script>"


@pytest.fixture(scope="module")
def cluster():
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=":0") as local:
        yield local


@pytest.fixture(scope="module")
def site(tmp_path_factory, cluster):
    """(test client, context) of a site on its own data folder."""
    folder = tmp_path_factory.mktemp("site")
    with data_lock(folder / "data") as data:
        context = build_context(data, ServeOptions(scheduler=cluster.scheduler_address,
                                                   max_upload_mb=5))
        context.runner.start()
        try:
            with TestClient(create_app(context), follow_redirects=False) as client:
                yield client, context
        finally:
            context.runner.stop()


@pytest.fixture(scope="module")
def clips(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("clips")
    return {"good": keypoint_clip(folder, "good", 1.0, 1),
            "stiff": keypoint_clip(folder, "stiff", 0.2, 2),
            "mid": keypoint_clip(folder, "mid", 0.6, 3),
            "video": video_clip(folder, "forehand", 1.0, 4)}


def test_pages_exports_and_video(site, clips):
    client, context = site
    class_id, student_id, (before, after) = make_class(client, "Pages", "Ana",
                                                      ("before", "after"))
    first = upload(client, class_id, student_id, before, clips["video"]).json()
    second = upload(client, class_id, student_id, after, clips["good"]).json()
    seen: list = []
    for made in (first, second):
        assert wait_done(client, class_id, made["clip"], seen=seen)["status"] == "done"
    frames = [s for s in seen if s["status"] == "running" and s["frames_total"]]
    assert frames and all(s["frames_total"] == 60 and 0 < s["frames_done"] <= 60
                          for s in frames)  # the pose stage's progress reached the page
    assert client.get("/").status_code == 200
    page = client.get(f"/classes/{class_id}").text
    assert 'id="table1"' in page and 'id="table2"' in page
    student = client.get(f"/classes/{class_id}/students/{student_id}").text
    assert "score per session" in student and "teaching effect" in student.lower()
    chosen = client.get(f"/classes/{class_id}/students/{student_id}",
                        params={"before": after, "after": before}).text  # any two, any order
    assert ("after → before" in chosen and "teaching effect " in chosen) or (
        "scored in both sessions (after:" in chosen)
    clip = client.get(first["url"]).text
    assert 'id="video"' in clip and "score-value" in clip and 'data-seek="' in clip
    video = client.get(f"{first['url']}/video")
    assert video.status_code == 200 and video.headers["content-type"] == "video/mp4"
    assert b"ftyp" in video.content[:16] and b"avc1" in video.content  # H.264 in MP4
    ranged = client.get(f"{first['url']}/video", headers={"Range": "bytes=0-99"})
    assert ranged.status_code == 206 and len(ranged.content) == 100  # the browser can seek
    assert "<html" in client.get(f"{first['url']}/report").text.lower()
    assert "<html" in client.get(f"/classes/{class_id}/report").text.lower()
    for name in ("table1", "table2", "clips", "summary"):
        table = client.get(f"/classes/{class_id}/export/{name}.csv")
        assert table.status_code == 200 and table.text.count("\n") >= 2
    assert set(client.get(f"/classes/{class_id}/export/class.json").json()) == {
        "table1", "table2", "clips", "summary"}
    exported = client.get(f"/classes/{class_id}/students/{student_id}/export.json").json()
    assert [s["label"] for s in exported["sessions"]] == ["before", "after"]
    assert exported["clips"][0]["analysis"]["strokes"]
    assert "score" in client.get(f"/classes/{class_id}/students/{student_id}/export.csv").text


def test_bad_uploads_are_refused_with_one_line(site, clips, tmp_path):
    client, context = site
    class_id, student_id, (session,) = make_class(client, "Bad uploads")
    text = tmp_path / "notes.mp4"
    text.write_text("these are my notes, not a video\n" * 20)
    truncated = tmp_path / "cut.mp4"
    truncated.write_bytes(clips["video"].read_bytes()[: clips["video"].stat().st_size // 2])
    for path, status, words in ((text, 415, "not a video"), (truncated, 415, "not a video")):
        refused = upload(client, class_id, student_id, session, path)
        assert refused.status_code == status and words in refused.text
        assert "\n" not in refused.text.strip() and "Traceback" not in refused.text
    huge = client.post(f"/api/classes/{class_id}/students/{student_id}/sessions/{session}/clips",
                       content=b"x" * 100, headers={"Content-Length": str(2 << 30)})
    assert huge.status_code == 413 and "larger than the limit" in huge.text
    over = tmp_path / "big.bin"
    over.write_bytes(b"\0" * (6 << 20))  # over the site's 5 MB limit, with a true length
    assert upload(client, class_id, student_id, session, over).status_code == 413
    assert not any(context.data.root.joinpath("uploads").iterdir())  # nothing left behind
    assert not any(p.name.startswith(("notes", "cut", "big")) for p in
                   context.data.root.joinpath("clips").iterdir())


def test_failed_clip_shows_the_command_line_reason(site, tmp_path):
    """A video without a player fails with analyze's one line, naming the uploaded file."""
    import cv2

    from tennis_coach import analyze
    from tennis_coach.synth import render_background

    empty = tmp_path / "empty court.mp4"
    writer = cv2.VideoWriter(str(empty), cv2.VideoWriter_fourcc(*"mp4v"), 30, (320, 240))
    for _ in range(10):
        writer.write(render_background((320, 240), 7))
    writer.release()
    with pytest.raises(InputError) as expected:
        analyze(empty)
    client, _ = site
    class_id, student_id, (session,) = make_class(client, "Failing")
    made = upload(client, class_id, student_id, session, empty).json()
    status = wait_done(client, class_id, made["clip"])
    line = f"empty court.mp4: {expected.value.problem}"  # as the command, run in its folder
    assert status["status"] == "failed" and status["error"] == line
    assert line in client.get(made["url"]).text.replace("&#39;", "'")


def test_client_file_name_is_never_a_path(site, clips):
    client, context = site
    class_id, student_id, (session,) = make_class(client, "Traversal")
    made = upload(client, class_id, student_id, session, clips["stiff"],
                  name="../../../etc/evil.json").json()
    with context.sessions() as db:
        clip = db.get(webdb.Clip, made["clip"])
        assert clip.upload_name == "evil.json"
        stored = context.data.clip(clip.analysis.blob)
    assert stored.parent == context.data.root / "clips" and stored.exists()
    assert stored.name.split(".")[0] == __import__("hashlib").sha256(
        clips["stiff"].read_bytes()).hexdigest()
    assert not (context.data.root.parent / "etc").exists()


def test_concurrent_and_repeated_uploads(site, clips, tmp_path):
    client, context = site
    class_id, student_id, (session,) = make_class(client, "Concurrent")
    paths = []
    for k in range(3):  # three different contents (indentation differs, the skeleton not)
        path = tmp_path / f"copy{k}.json"
        path.write_text(json.dumps(json.loads(clips["mid"].read_text()), indent=k))
        paths.append(path)
    answers: list = [None] * len(paths)

    def send(k: int) -> None:
        answers[k] = upload(client, class_id, student_id, session, paths[k])

    threads = [threading.Thread(target=send, args=(k,)) for k in range(len(paths))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert all(a.status_code == 200 and a.json()["new_analysis"] for a in answers)
    ids = {a.json()["clip"] for a in answers}
    statuses = [wait_done(client, class_id, i) for i in ids]
    assert len(ids) == 3 and all(s["status"] == "done" for s in statuses)
    assert len({tuple(s["scores"]) for s in statuses}) == 1  # the same skeleton, same scores
    again = upload(client, class_id, student_id, session, paths[0]).json()
    assert again["new_analysis"] is False and again["clip"] in ids  # same content: once
    with context.sessions() as db:
        own = {db.get(webdb.Clip, i).analysis_key for i in ids}
    computed = context.runner.store.computed_keys()
    assert all(computed.count(key) == 1 for key in own)  # nothing computed twice


def test_user_text_is_escaped(site, clips):
    client, _ = site
    class_id, student_id, (session,) = make_class(client, SCRIPT, SCRIPT, (SCRIPT,))
    made = upload(client, class_id, student_id, session, clips["good"], name=SCRIPT).json()
    wait_done(client, class_id, made["clip"])
    for url in ("/", f"/classes/{class_id}", f"/classes/{class_id}/students/{student_id}",
                made["url"]):
        body = client.get(url).text
        assert SCRIPT not in body and "&lt;script&gt;alert(1)&lt;/script&gt;" in body, url


def test_other_class_files_are_404(site, clips):
    client, _ = site
    class_a, student_a, (session_a,) = make_class(client, "A")
    class_b, student_b, (session_b,) = make_class(client, "B")
    made = upload(client, class_a, student_a, session_a, clips["good"]).json()
    wait_done(client, class_a, made["clip"])
    clip = made["clip"]
    for url in (f"/classes/{class_b}/clips/{clip}", f"/classes/{class_b}/clips/{clip}/video",
                f"/classes/{class_b}/clips/{clip}/report", f"/api/classes/{class_b}/clips/{clip}",
                f"/classes/{class_b}/students/{student_a}",
                f"/classes/{class_b}/students/{student_a}/export.json",
                f"/classes/{class_b}/export/nothing.csv", "/classes/999999",
                "/classes/1/clips/../../tennis-coach.db", "/static/../tennis-coach.db"):
        assert client.get(url).status_code == 404, url
    stolen = upload(client, class_b, student_a, session_a, clips["good"])
    assert stolen.status_code == 404
    assert upload(client, class_a, student_a, session_b, clips["good"]).status_code == 404


def test_forms_refuse_bad_values_in_one_line(site):
    client, _ = site
    class_id, _, _ = make_class(client, "Forms")
    for form in ({"name": ""}, {"name": "Zed", "mass_kg": "heavy"},
                 {"name": "Zed", "height_m": "7"}, {"name": "Zed", "handedness": "both"}):
        refused = client.post(f"/classes/{class_id}/students", data=form)
        assert refused.status_code == 400 and 'id="error"' in refused.text
    assert client.post(f"/classes/{class_id}/sessions",
                       data={"date": "soon", "label": "x"}).status_code == 400
    assert client.post("/classes", data={"name": "x"},
                       headers={"Origin": "http://evil.example"}).status_code == 403


def test_token_is_required_when_set(site):
    client, context = site
    context.token = "a-long-enough-secret"
    try:
        assert client.get("/").status_code == 401
        assert client.get("/?token=wrong-token-guess").status_code == 401
        opened = client.get("/?token=a-long-enough-secret")
        assert opened.status_code == 200 and "tennis_coach_token" in opened.headers["set-cookie"]
        assert client.get("/").status_code == 200  # the cookie carries it now
        client.cookies.clear()
        assert client.get("/", headers={"Authorization": "Bearer a-long-enough-secret"}
                          ).status_code == 200
    finally:
        context.token = None
        client.cookies.clear()


def test_schema_version_and_migrations(tmp_path):
    path = tmp_path / "new.db"
    webdb.open_database(path)
    with sqlite3.connect(path) as connection:
        assert connection.execute("PRAGMA user_version").fetchone()[0] == webdb.SCHEMA_VERSION
        assert connection.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    webdb.open_database(path)  # opening again migrates nothing
    with sqlite3.connect(path) as connection:
        connection.execute(f"PRAGMA user_version = {webdb.SCHEMA_VERSION + 1}")
    with pytest.raises(InputError, match="newer than this tennis_coach"):
        webdb.open_database(path)


def test_class_tables_equal_evaluate(site, clips, cluster, tmp_path):
    """Table 1, Table 2 and the summary of the site equal those of `tennis_coach.evaluate` on
    a roster of the same clips (same students and sessions), computed by evaluate anew."""
    from tennis_coach import evaluate

    client, _ = site
    class_id, ana, (before, after) = make_class(client, "Equal", "Ana", ("before", "after"))
    ben = int(client.post(f"/classes/{class_id}/students", data={"name": "Ben"}
                          ).headers["location"].rsplit("/")[-1])
    plan = [(ana, before, "stiff", "Ana"), (ana, after, "good", "Ana"),
            (ben, before, "mid", "Ben"), (ben, after, "good", "Ben")]
    rows = []
    for student, session, clip, name in plan:
        made = upload(client, class_id, student, session, clips[clip]).json()
        assert wait_done(client, class_id, made["clip"])["status"] == "done"
        rows.append({"student": name, "session": "before" if session == before else "after",
                     "clip": str(clips[clip])})
    roster = tmp_path / "roster.csv"
    pd.DataFrame(rows).to_csv(roster, index=False)
    result = evaluate(roster, tmp_path / "out", scheduler=cluster.scheduler_address)
    assert len(result.computed) == 3  # evaluate's own analyses, none taken from the site
    for name, expected in (("table1", result.table1), ("table2", result.table2),
                           ("summary", result.summary)):
        got = pd.read_csv(io.StringIO(client.get(f"/classes/{class_id}/export/{name}.csv").text),
                          keep_default_na=False)
        want = pd.read_csv(io.StringIO(expected.to_csv(index=False)), keep_default_na=False)
        pd.testing.assert_frame_equal(got, want, check_exact=True)


def test_demo_class_is_installed_once(tmp_path):
    """`serve --demo`: three students, two sessions, six rendered clips queued (not run here)."""
    from tennis_coach.web.demo import DEMO_CLASS, install_demo

    with data_lock(tmp_path / "data") as data:
        context = build_context(data, ServeOptions())
        assert install_demo(context) is True
        with context.sessions() as db:
            (demo,) = [c for c in db.query(webdb.SchoolClass)]
            assert demo.name == DEMO_CLASS and len(demo.sessions) == 2
            assert [len(s.clips) for s in demo.students] == [2, 2, 2]
            analyses = db.query(webdb.Analysis).all()
            assert len(analyses) == 6 and {a.status for a in analyses} == {"queued"}
            assert {a.kind for a in analyses} == {"video"}
        assert install_demo(context) is False  # started again: the class is there already


def test_a_worker_failure_is_tried_again(site, clips, tmp_path):
    """An analysis that failed without a record (its worker died) runs again when the clip is
    uploaded again (and at the next start)."""
    client, context = site
    class_id, student_id, (session,) = make_class(client, "Retry")
    path = tmp_path / "again.json"
    path.write_text(json.dumps(json.loads(clips["good"].read_text()), indent=7))
    made = upload(client, class_id, student_id, session, path).json()
    assert wait_done(client, class_id, made["clip"])["status"] == "done"
    with context.sessions.begin() as db:
        analysis = db.get(webdb.Clip, made["clip"]).analysis
        analysis.status, analysis.error = "failed", "worker failed: KilledWorker: died"
        key = analysis.key
    (context.runner.store.folder / f"{key}.json").unlink()
    again = upload(client, class_id, student_id, session, path).json()
    assert again["new_analysis"] is True and again["clip"] == made["clip"]
    assert wait_done(client, class_id, made["clip"])["status"] == "done"
    assert context.runner.store.computed_keys().count(key) == 2
