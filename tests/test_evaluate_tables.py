"""Class tables and the teaching-effect formula (tennis_coach/evaluation/tables.py,
teaching.py) on hand-made clip records: no clip is analyzed here."""

import math

import numpy as np
import pandas as pd
import pytest

from tennis_coach.evaluation import tables
from tennis_coach.evaluation.api import ClassEvaluation
from tennis_coach.evaluation.roster import Roster, RosterEntry, session_order
from tennis_coach.evaluation.teaching import session_change, teaching_effect


def test_teaching_effect_formula():
    assert teaching_effect(0.0) == 50.0  # no change
    assert teaching_effect(20.0) == round(50 + 50 * math.tanh(1.0), 1) == 88.1
    assert teaching_effect(-20.0) == 11.9
    values = [teaching_effect(d) for d in np.linspace(-100, 100, 41)]
    assert values == sorted(values)  # more improvement, higher
    assert 0 <= min(values) and max(values) <= 100


def _strokes(rows):
    return pd.DataFrame(rows, columns=["label", "score"])


def test_session_change_uses_the_classes_of_both_sessions():
    before = _strokes([("forehand", 60.0), ("forehand", 70.0), ("serve", 40.0)])
    after = _strokes([("forehand", 85.0), ("backhand", 99.0)])
    change = session_change(before, after, ("before", "after"))
    assert change.classes == ("forehand",)
    assert (change.before, change.after, change.change) == (65.0, 85.0, 20.0)
    assert change.effect == 88.1


def test_session_change_without_a_shared_class_has_a_reason_not_a_number():
    change = session_change(_strokes([("serve", 50.0)]), _strokes([("forehand", 80.0)]),
                            ("pre", "post"))
    assert change.effect is None and "no stroke class scored in both" in change.reason
    empty = session_change(_strokes([]), _strokes([("forehand", 80.0)]), ("pre", "post"))
    assert empty.effect is None and "no stroke scored in session 'pre'" in empty.reason


def test_classes_that_differ_show_the_models_probabilities_and_a_hint(tmp_path):
    before = _strokes([("b_slice", 50.0), ("b_slice", 60.0)]).assign(probability=[0.55, 0.65])
    after = _strokes([("forehand", 80.0)]).assign(probability=[0.81])
    change = session_change(before, after, ("before", "after"))
    assert change.reason == ("no stroke class scored in both sessions (before: b_slice 60%; "
                             "after: forehand 81%)")
    table2 = pd.DataFrame({"reason": [change.reason, ""]})
    clips = pd.DataFrame({"status": ["ok"], "line": [2], "clip": ["a.mp4"]})
    run = ClassEvaluation(pd.DataFrame({"student": ["ann", "bob"]}), table2, clips,
                          pd.DataFrame(columns=["quantity", "n", "mean", "sd", "min", "max"]),
                          pd.DataFrame(), tmp_path)
    hint = [line for line in run.describe().splitlines() if line.startswith("hint:")]
    assert len(hint) == 1 and "1 student(s)" in hint[0] and "`stroke` column" in hint[0]
    table2.loc[0, "reason"] = ""
    assert "hint:" not in run.describe()


def _advice(phase, joint, deviation, z, message):
    return {"priority": 1, "joint": joint, "channel": joint.replace(" ", "_"), "phase": phase,
            "kind": "angle", "deviation": deviation, "unit": "deg", "z": z, "message": message}


def _record(key, scores):
    """A clip record as the worker gives it: one scored stroke per (score, advice)."""
    strokes = [{"label": "forehand", "correction": {
        "status": "scored", "reason": "", "label": "forehand", "score": score,
        "joint_scores": {"right knee": score - 10, "right elbow": score}, "advice": advice}}
        for score, advice in scores]
    return {"key": key, "status": "ok", "elapsed_s": 1.0, "analysis": {"strokes": strokes}}


KNEE = _advice("whole_stroke", "right knee", 20.0, 4.0, "whole stroke: right knee 20 deg")
KNEE_MORE = _advice("whole_stroke", "right knee", 30.0, 6.0, "whole stroke: right knee 30 deg")
ELBOW = _advice("backswing", "right elbow", -12.0, -2.0, "backswing: right elbow 12 deg")


@pytest.fixture
def roster_and_records(tmp_path):
    entries = (RosterEntry("line 2", "ann", "before", tmp_path / "a1.json"),
               RosterEntry("line 3", "ann", "after", tmp_path / "a2.json"),
               RosterEntry("line 4", "bob", "after", tmp_path / "b1.json"),
               RosterEntry("line 5", "cid", "before", tmp_path / "c1.json"),
               RosterEntry("line 6", "cid", "after", tmp_path / "gone.json"))
    roster = Roster("roster.csv", entries, session_order([e.session for e in entries]))
    records = [_record("a1", [(60.0, [KNEE]), (70.0, [KNEE, ELBOW])]),
               _record("a2", [(80.0, [KNEE, ELBOW]), (90.0, [KNEE_MORE]), (85.0, [ELBOW])]),
               _record("b1", [(75.0, [])]),
               _record("c1", [(50.0, [ELBOW])]),
               None]
    return roster, records


def test_table1_last_session_means_and_most_frequent_advice(roster_and_records):
    roster, records = roster_and_records
    t1 = tables.table1(roster, tables.stroke_table(roster, records)).set_index("student")
    assert t1.loc["ann", "action_correction_score"] == 85.0
    assert t1.loc["ann", "score_right_knee"] == 75.0
    assert t1.loc["ann", "strokes_scored"] == 3
    # knee and elbow advice both reach 2 of 3 strokes; the knee's is the larger deviation
    assert t1.loc["ann", "most_frequent_advice"] == KNEE_MORE["message"]
    assert t1.loc["ann", "advice_strokes"] == "2 of 3"
    assert t1.loc["bob", "most_frequent_advice"] == ""
    assert np.isnan(t1.loc["cid", "action_correction_score"])
    assert "no stroke scored in session 'after'" in t1.loc["cid", "reason"]


def test_table2_and_summary(roster_and_records):
    roster, records = roster_and_records
    strokes = tables.stroke_table(roster, records)
    t2 = tables.table2(roster, strokes).set_index("student")
    assert (t2.loc["ann", "score_before"], t2.loc["ann", "score_after"]) == (65.0, 85.0)
    assert t2.loc["ann", "teaching_effect"] == teaching_effect(20.0)
    assert "one session only" in t2.loc["bob", "reason"]
    assert "no stroke scored in session 'after'" in t2.loc["cid", "reason"]
    summary = tables.summary_table(tables.table1(roster, strokes),
                                   t2.reset_index()).set_index("quantity")
    assert summary.loc["action_correction_score", "n"] == 2
    assert summary.loc["action_correction_score", "mean"] == 80.0
    assert summary.loc["action_correction_score", "sd"] == round(np.std([85, 75], ddof=1), 1)
    assert summary.loc["teaching_effect", "n"] == 1


def test_clips_table_rows_and_fault_counts(roster_and_records):
    roster, records = roster_and_records
    clips = tables.clips_table(roster, records, ["r1", "r2", "r3", "r4", None])
    assert list(clips.status[:4]) == ["ok"] * 4 and "not found" in clips.status[4]
    assert clips.scores[1] == "80.0;90.0;85.0" and clips.labels[2] == "forehand"
    assert clips.report[4] == ""
    assert list(clips.not_scored) == [""] * 5
    unscored = {"key": "x", "status": "ok", "analysis": {"strokes": [
        {"label": "serve", "correction": {"status": "not scored", "label": "serve",
                                          "reason": "no reference for class 'serve'"}}]}}
    empty = {"key": "y", "status": "ok", "analysis": {"strokes": []}}
    no_joint = _record("z", [(float("nan"), [])])
    clips = tables.clips_table(roster, [unscored, empty, no_joint, None, None], [None] * 5)
    assert list(clips.not_scored[:3]) == ["no reference for class 'serve'", "no stroke found",
                                          tables.NO_JOINT]
    assert list(clips.scored[:3]) == [0, 0, 0] and clips.labels[0] == "serve"
    counts = tables.fault_counts(tables.stroke_table(roster, records))
    assert counts.loc["right knee", "whole_stroke"] == 4
    assert counts.loc["right elbow", "backswing"] == 4


def test_clips_table_names_why_a_too_short_clip_has_no_stroke(roster_and_records):
    roster, _ = roster_and_records
    reason = "1 frame: too short to hold a stroke (at least 9 frames at 30 fps)"
    short = {"key": "s", "status": "ok", "analysis": {"strokes": [], "no_stroke_reason": reason}}
    clips = tables.clips_table(roster, [short, None, None, None, None], [None] * 5)
    assert (clips.strokes[0], clips.not_scored[0]) == (0, reason)
