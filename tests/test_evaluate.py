"""`tennis_coach.evaluate` end to end on Dask (two local worker processes): a synthetic class of
keypoint files plus a corrupt clip, a missing clip and a video with nobody in it; the other rows
match `analyze` on each clip alone, the bad rows carry their reasons, a rerun computes nothing
again, and the files are all there."""

import json
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

import tennis_coach
from tennis_coach.evaluation.store import ClipStore
from tennis_coach.evaluation.synthetic import LIBRARY_NAME, write_roster, write_synthetic_class
from tennis_coach.synth import render_background

N_STUDENTS = 4  # three with before and after, one with after only


def _empty_court_video(path: Path) -> Path:
    background = render_background((320, 240), seed=3)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (320, 240))
    for _ in range(20):
        writer.write(background)
    writer.release()
    return path


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    folder = tmp_path_factory.mktemp("class")
    roster = pd.read_csv(write_synthetic_class(folder, N_STUDENTS), dtype=str,
                         keep_default_na=False)
    (folder / "corrupt.mp4").write_bytes(np.random.default_rng(0).bytes(5000))
    _empty_court_video(folder / "empty_court.mp4")
    bad = [{"student": "student01", "clip": "corrupt.mp4", "session": "after"},
           {"student": "student02", "clip": "gone.json", "session": "after"},
           {"student": "student03", "clip": "empty_court.mp4", "session": "after"}]
    rows = roster.to_dict("records") + [{**row, "stroke": "forehand", "handedness": "right"}
                                        for row in bad]
    path = write_roster(folder / "with_faults.csv", rows)
    outdir = folder / "out"
    options = dict(workers=2, reference=folder / LIBRARY_NAME, missing_ok=True)
    first = tennis_coach.evaluate(path, outdir, **options)
    second = tennis_coach.evaluate(path, outdir, **options)
    return folder, path, outdir, first, second


def test_bad_clips_carry_their_reasons_and_do_not_stop_the_batch(batch):
    _, _, _, first, _ = batch
    clips = first.clips.set_index(first.clips["clip"].map(lambda c: Path(c).name))
    assert "corrupt.mp4" in clips.status["corrupt.mp4"]
    assert clips.status["corrupt.mp4"] != "ok"
    assert "not found" in clips.status["gone.json"]
    assert "no person detected" in clips.status["empty_court.mp4"]
    good = clips.drop(["corrupt.mp4", "gone.json", "empty_court.mp4"])
    assert len(good) == 2 * N_STUDENTS - 1 and (good.status == "ok").all()
    assert (good.scored == 1).all()


def test_scores_equal_analyze_on_each_clip_alone(batch):
    folder, _, _, first, _ = batch
    library = folder / LIBRARY_NAME
    for row in first.clips[first.clips.status == "ok"].itertuples():
        alone = tennis_coach.analyze(row.clip, handedness="right", reference=library,
                                     stroke_class="forehand")
        assert row.scores == ";".join(f"{s.correction.assessment.score:.1f}"
                                      for s in alone.strokes)
        stroke = first.strokes[first.strokes["clip"] == row.clip].iloc[0]
        expected = alone.strokes[0].correction.assessment
        assert stroke.score == expected.score
        assert stroke.joint_scores == expected.joint_scores
        assert [a["message"] for a in stroke.advice] == [a.message for a in expected.advice]


def test_table1_and_table2(batch):
    _, _, _, first, _ = batch
    t1, t2 = first.table1, first.table2
    assert list(t1.student) == [f"student{k:02d}" for k in range(1, N_STUDENTS + 1)]
    assert list(t1.number) == [1, 2, 3, 4]
    after = first.strokes[first.strokes.session == "after"]
    for row in t1.itertuples():
        own = after[after.student == row.student]
        assert row.strokes_scored == len(own)
        assert row.action_correction_score == pytest.approx(own.score.mean(), abs=0.05)
        messages = {a["message"] for advice in own.advice for a in advice}
        assert (row.most_frequent_advice in messages) if messages else \
            row.most_frequent_advice == ""
    assert {"score_left_knee", "score_right_elbow"} <= set(t1.columns)
    two = t2[t2.session_before == "before"]
    assert len(two) == N_STUDENTS - 1
    assert (two.score_after > two.score_before).all()  # the injected faults were corrected
    assert (two.teaching_effect > 50).all() and (two.teaching_effect < 100).all()
    assert (two.change == (two.score_after - two.score_before).round(1)).all()
    lone = t2[t2.student == f"student{N_STUDENTS:02d}"].iloc[0]
    assert np.isnan(lone.teaching_effect) and "one session only" in lone.reason


def test_summary_statistics(batch):
    _, _, _, first, _ = batch
    summary = first.summary.set_index("quantity")
    effect = first.table2.teaching_effect.dropna()
    assert summary.loc["teaching_effect", "n"] == len(effect)
    assert summary.loc["teaching_effect", "mean"] == pytest.approx(effect.mean(), abs=0.05)
    assert summary.loc["teaching_effect", "sd"] == pytest.approx(effect.std(ddof=1), abs=0.05)
    assert summary.loc["action_correction_score", "max"] == first.table1[
        "action_correction_score"].max()


def test_rerun_computes_nothing_again_and_gives_the_same_tables(batch):
    _, _, outdir, first, second = batch
    assert second.computed == [] and sorted(second.reused) == sorted(first.computed)
    keys = ClipStore(outdir).computed_keys()
    assert sorted(keys) == sorted(set(keys)) == sorted(first.computed)
    for name in ("table1", "table2", "summary"):
        pd.testing.assert_frame_equal(getattr(first, name), getattr(second, name))
    pd.testing.assert_frame_equal(first.clips, second.clips)  # times are the computing run's


def test_outputs_on_disk(batch):
    _, _, outdir, first, _ = batch
    for name in ("table1_action_correction.csv", "table2_teaching_effect.csv", "clips.csv",
                 "summary.csv", "report.html", "evaluation.json"):
        assert (outdir / name).is_file(), name
    for name in ("scores.png", "before_after.png", "faults.png"):
        assert (outdir / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table1 = pd.read_csv(outdir / "table1_action_correction.csv")
    assert list(table1.student) == list(first.table1.student)
    reports = first.clips.report[first.clips.report != ""]
    assert len(reports) == (first.clips.status == "ok").sum()
    for name in reports:
        assert "Stroke report" in (outdir / name).read_text()
    html = (outdir / "report.html").read_text()
    assert all(f'href="{name}"' in html for name in reports)
    run = json.loads((outdir / "evaluation.json").read_text())
    assert set(run["files"]) >= set(reports)
    assert not [p for p in outdir.rglob(".*.tmp.*")]


def test_changed_options_or_program_are_new_keys(batch, monkeypatch):
    folder, path, outdir, first, _ = batch
    from tennis_coach.evaluation import tasks
    from tennis_coach.evaluation.roster import load_roster
    from tennis_coach.evaluation.tasks import BatchOptions, clip_task

    entry = load_roster(path, missing_ok=True).entries[0]
    passive = BatchOptions(reference=folder / LIBRARY_NAME)
    active = BatchOptions(reference=folder / LIBRARY_NAME, mode="active")
    key = clip_task(entry, passive, passive.fingerprint()).key
    assert key in first.computed
    assert clip_task(entry, active, active.fingerprint()).key != key
    copy = folder / "copy_of_first.json"
    copy.write_bytes(entry.clip.read_bytes())
    moved = type(entry)(entry.line, entry.student, entry.session, copy, entry.stroke,
                        entry.handedness)
    assert clip_task(moved, passive, passive.fingerprint()).key == key  # content, not path
    monkeypatch.setattr(tasks, "code_digest", lambda: "an edited program")
    assert clip_task(entry, passive, passive.fingerprint()).key != key
