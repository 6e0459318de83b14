"""Stroke segmentation on synthetic sequences whose strokes are known."""

from __future__ import annotations

import numpy as np
import pytest

from tennis_coach.features import body_frame, prepare
from tennis_coach.kinematics import mirror
from conftest import STANDING_BODY as STILL
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.pose.skeleton import COCO17_JOINTS, JOINT_INDEX
from tennis_coach.segment import (PHASES, SegmentConfig, find_strokes, moved_contacts,
                                  search_spans, strokes_in)

FPS = 30.0
CONTACTS_S = (1.5, 4.0, 6.5)


def rally(contacts_s: tuple[float, ...] = CONTACTS_S, duration_s: float = 8.5,
          slow_motion: float = 1.0) -> SkeletonSequence:
    """Right arm: a slow take-back, a fast swing through contact, a slow return, per stroke.

    With `slow_motion`, the same motion filmed at `slow_motion` x FPS (played back at FPS).
    """
    t = np.arange(int(duration_s * FPS * slow_motion)) / (FPS * slow_motion)  # real seconds

    def ramp(x: np.ndarray) -> np.ndarray:  # smooth 0 -> 1 over x in [0, 1]
        x = np.clip(x, 0, 1)
        return x * x * (3 - 2 * x)

    angle = np.full_like(t, -0.3)
    for c in contacts_s:
        angle += 0.8 * ramp((t - (c - 1.0)) / 0.8)  # backswing: arm goes back and up
        angle -= 3.0 / (1 + np.exp(-(t - c) / 0.05))  # forward swing, fastest at contact
        angle += 2.2 * ramp((t - (c + 0.3)) / 1.4)  # slow recovery to the ready position
    shoulder = np.array(STILL["right_shoulder"])
    arm = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    uv = {name: np.tile(xy, (len(t), 1)) for name, xy in STILL.items()}
    uv["right_elbow"], uv["right_wrist"] = shoulder + 0.45 * arm, shoulder + 0.9 * arm
    xy = np.stack([uv[name] for name in COCO17_JOINTS], axis=1) * 90.0
    xy[..., 0] += 400
    xy[..., 1] = 300 - xy[..., 1]
    return SkeletonSequence.from_joint_arrays(xy, np.ones(xy.shape[:2]), COCO17_JOINTS, FPS,
                                              image_size=(852, 480))


def at_real_time(sequence: SkeletonSequence, slow_motion: float) -> SkeletonSequence:
    """What `pipeline.load_skeleton` gives for a slow-motion clip: the real-time frame rate."""
    return sequence.replace(fps=sequence.fps * slow_motion)


def test_finds_each_stroke_at_its_contact():
    strokes = find_strokes(rally(), "right")
    assert len(strokes) == len(CONTACTS_S)
    for found, contact_s in zip(strokes, CONTACTS_S):
        assert abs(found.contact - contact_s * FPS) <= 2


def test_phases_are_ordered_contiguous_and_cover_the_stroke():
    for stroke in find_strokes(rally(), "right"):
        assert [p.name for p in stroke.phases] == list(PHASES)
        assert stroke.phases[0].start == stroke.start and stroke.phases[-1].end == stroke.end
        for before, after in zip(stroke.phases, stroke.phases[1:]):
            assert before.end == after.start and before.start <= before.end
        contact = stroke.phases[PHASES.index("contact")]
        assert (contact.start, contact.end) == (stroke.contact, stroke.contact + 1)
        assert stroke.start < stroke.contact < stroke.end


def test_backswing_ends_where_the_wrist_is_farthest_from_contact():
    sequence = rally()
    wrist = body_frame(prepare(sequence, "right"))[:, JOINT_INDEX["right_wrist"]]
    for stroke in find_strokes(sequence, "right"):
        backswing = stroke.phases[PHASES.index("backswing")]
        forward = stroke.phases[PHASES.index("forward_swing")]
        span = np.arange(backswing.start, stroke.contact + 1)
        distance = np.linalg.norm(wrist[span] - wrist[stroke.contact], axis=1)
        assert forward.start == span[np.argmax(distance)]
        assert forward.end - forward.start < 0.5 * FPS  # the forward swing is the fast part


def test_strokes_do_not_overlap():
    strokes = find_strokes(rally(contacts_s=(1.5, 3.0, 4.5), duration_s=6.0), "right")
    assert len(strokes) == 3
    for before, after in zip(strokes, strokes[1:]):
        assert before.end <= after.start


@pytest.mark.parametrize("slow_motion", [3.0, 5.0])
def test_slow_motion_clip_at_its_real_time_rate_gives_the_same_strokes(slow_motion):
    clip = rally(slow_motion=slow_motion)
    strokes = find_strokes(at_real_time(clip, slow_motion), "right")
    assert len(strokes) == len(CONTACTS_S)
    for found, contact_s in zip(strokes, CONTACTS_S):
        assert abs(found.contact - contact_s * FPS * slow_motion) <= 2 * slow_motion


def test_left_hander_mirrored_gives_the_same_strokes():
    right = find_strokes(rally(), "right")
    left = find_strokes(mirror(rally()), "left")
    assert [s.contact for s in left] == [s.contact for s in right]


def test_a_still_player_has_no_stroke():
    assert find_strokes(rally(contacts_s=()), "right") == []


def test_to_dict_reports_frames_and_times():
    sequence = rally()
    first = find_strokes(sequence, "right")[0].to_dict(sequence)
    assert first["contact_frame"] == round(first["contact_s"] * FPS)
    assert [p["name"] for p in first["phases"]] == list(PHASES)
    assert first["start_s"] <= first["contact_s"] <= first["end_s"]


def test_analyze_finds_and_names_strokes_of_a_keypoint_file(tmp_path):
    from tennis_coach.analysis import analyze
    from tennis_coach.classify.model_files import DEFAULT_MODEL

    if not DEFAULT_MODEL.is_file():
        pytest.skip(f"shipped model {DEFAULT_MODEL} absent")
    path = rally().save(tmp_path / "rally.json")
    result = analyze(path)
    assert [s.contact_frame for s in result.strokes] == \
        [s.contact for s in find_strokes(rally(), "right")]
    for stroke in result.to_dict()["strokes"]:
        assert set(stroke["probabilities"]) == set(result.to_dict()["strokes"][0]["probabilities"])
        assert stroke["label"] == max(stroke["probabilities"], key=stroke["probabilities"].get)
        assert sum(stroke["probabilities"].values()) == pytest.approx(1.0, abs=1e-3)


@pytest.mark.parametrize("args, message", [
    (["missing.json"], "file not found"),
    (["{clip}", "--slow-motion", "0"], "--slow-motion: must be positive"),
    (["{clip}", "--model", "{bad_model}"], "not a readable model file"),
])
def test_analyze_errors_are_one_line_and_exit_2(tmp_path, capsys, args, message):
    from tennis_coach.cli import main

    clip = rally().save(tmp_path / "rally.json")
    bad_model = tmp_path / "model.joblib"
    bad_model.write_text("not a model")
    argv = [a.format(clip=clip, bad_model=bad_model) for a in args]
    assert main(["analyze", *argv, "-o", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1


@pytest.mark.parametrize("name, content, problem", [
    ("missing.mp4", None, "file not found"),
    ("text.mp4", "not a video", "not a video OpenCV can decode (unknown format or corrupt)"),
    ("missing.json", None, "file not found"),
])
def test_a_bad_clip_is_reported_before_any_model_loads(tmp_path, capsys, monkeypatch, name,
                                                       content, problem):
    from tennis_coach import analysis
    from tennis_coach.cli import main

    def no_loading(*args):
        raise AssertionError("a model was loaded for a clip that cannot be read")
    monkeypatch.setattr(analysis, "_load_models", no_loading)
    monkeypatch.setattr(analysis, "_library", no_loading)
    clip = tmp_path / name
    if content is not None:
        clip.write_text(content)
    assert main(["analyze", str(clip), "-o", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip() == f"tennis-coach: error: {clip}: {problem}"


def test_a_slow_volley_like_stroke_is_found():
    """A stroke four times slower than the rally's (peak wrist speed near 2 torso lengths/s,
    a volley's) is found; the fixed 4 torso lengths/s threshold of before missed it."""
    slow = rally(contacts_s=(2.0,), duration_s=4.0)
    slowed = slow.replace(fps=slow.fps / 4)  # the same motion, four times slower
    strokes = find_strokes(slowed, "right")
    assert len(strokes) == 1
    assert strokes[0].peak_speed < 4.0


def test_a_hidden_hitting_wrist_falls_back_to_the_other_wrist():
    from tennis_coach.segment import SegmentConfig, tracked_wrist

    seq = rally()
    points = seq.points.copy()
    points[:, JOINT_INDEX["right_wrist"], 2] = 0.1  # hidden behind the body
    hidden = seq.replace(points=points)
    assert tracked_wrist(hidden, SegmentConfig()) == "left_wrist"
    assert tracked_wrist(seq, SegmentConfig()) == "right_wrist"


def test_a_small_bump_next_to_a_stroke_is_not_a_stroke():
    seq = rally(contacts_s=(2.0,), duration_s=4.0)
    points = seq.points.copy()
    t = np.arange(seq.n_frames) / FPS
    bump = 25.0 * np.exp(-((t - 3.4) / 0.06) ** 2)  # a quick 25 px twitch of the wrist
    points[:, JOINT_INDEX["right_wrist"], 1] += bump
    strokes = find_strokes(seq.replace(points=points), "right")
    assert len(strokes) == 1 and abs(strokes[0].contact - 2.0 * FPS) <= 2


def test_search_spans_reach_halfway_to_the_neighbours_and_stay_off_the_ends():
    prepared = prepare(rally(contacts_s=(1.0, 3.0, 4.5), duration_s=6.0), "right")
    strokes = strokes_in(prepared)
    assert len(strokes) == 3
    spans = search_spans(strokes, prepared.n_frames, FPS)
    contacts = [s.contact for s in strokes]
    margin = int(SegmentConfig().edge_margin_s * FPS)
    assert spans[0][0] == max(margin, contacts[0] - int(1.5 * FPS))
    assert spans[0][1] == (contacts[0] + contacts[1]) // 2
    assert spans[1] == ((contacts[0] + contacts[1]) // 2 + 1, (contacts[1] + contacts[2]) // 2)
    assert spans[2][1] == min(prepared.n_frames - 1 - margin, contacts[2] + int(1.5 * FPS))
    assert all(first <= contact <= last for (first, last), contact in zip(spans, contacts))


def test_a_moved_contact_rebuilds_the_phases_around_it():
    prepared = prepare(rally(), "right")
    stroke = strokes_in(prepared)[0]
    span = search_spans([stroke], prepared.n_frames, FPS)[0]
    moved = moved_contacts(prepared, [stroke], [stroke.contact - 6], [span])[0]
    assert moved.contact == stroke.contact - 6
    assert moved.peak_speed == stroke.peak_speed
    assert [p.name for p in moved.phases] == list(PHASES)
    contact_phase = next(p for p in moved.phases if p.name == "contact")
    assert (contact_phase.start, contact_phase.end) == (moved.contact, moved.contact + 1)
    assert moved.start <= moved.contact < moved.end

def _classified(labels_and_contacts_s: list[tuple[str, float]]):
    """StrokeResults and Strokes at the given contacts (s at FPS) with the given labels."""
    from tennis_coach.analysis import StrokeResult
    from tennis_coach.segment import Stroke

    strokes = [Stroke(int(c * FPS) - 10, int(c * FPS), int(c * FPS) + 10, 5.0, ())
               for _, c in labels_and_contacts_s]
    results = [StrokeResult(k, s.start, s.contact, s.end, s.start / FPS, s.contact / FPS,
                            s.end / FPS, label, 0.9, {label: 0.9}, 5.0, [])
               for k, ((label, _), s) in enumerate(zip(labels_and_contacts_s, strokes))]
    return results, strokes


@pytest.mark.parametrize("found, kept", [
    ([("serve", 1.5), ("serve", 3.4)], [3.4]),  # toss and take-back, then the hit
    ([("smash", 0.7), ("serve", 3.0)], [3.0]),
    ([("serve", 1.0), ("serve", 4.0)], [1.0, 4.0]),  # 3 s apart: two serves
    ([("forehand", 1.0), ("serve", 2.0)], [1.0, 2.0]),  # only overheads are merged
    ([("serve", 1.0), ("forehand", 2.0)], [1.0, 2.0]),
])
def test_of_two_close_overheads_only_the_hit_is_kept(found, kept):
    """A slow-motion serve played at the clip's rate shows its toss as a stroke 1-2 s before
    the hit; nobody hits two overheads within 2.5 s."""
    from tennis_coach.analysis import one_hit_per_overhead

    results, strokes = one_hit_per_overhead(*_classified(found), FPS)
    assert [s.contact / FPS for s in strokes] == kept
    assert [r.contact_s for r in results] == kept and [r.index for r in results] == \
        list(range(len(kept)))


@pytest.mark.parametrize("apart_s, expected", [(1.22, 1), (1.35, 2)])
def test_two_swings_closer_than_the_separation_are_one_stroke(apart_s, expected):
    """A one-stroke clip that opens on the end of an earlier swing 1.20-1.23 s before the
    stroke (strokes7 backhand1, smash19) holds one stroke; swings farther apart are two."""
    strokes = find_strokes(rally(contacts_s=(1.0, 1.0 + apart_s), duration_s=4.0), "right")
    assert len(strokes) == expected
