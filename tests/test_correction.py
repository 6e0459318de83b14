"""Correction: the convention bridge, alignment, targets, advice directions, scores, bad inputs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import run_cli
from tennis_coach.correction.chains import CHANNELS, StrokeAngles, body_side
from tennis_coach.correction.compare import Deviation
from tennis_coach.correction.correct import correct_stroke
from tennis_coach.correction.reference import build_library, ReferenceLibrary, StrokeWindow
from tennis_coach.correction.warping import align, CONTACT_INDEX, GRID_S
from tennis_coach.correction.scoring import assess
from tennis_coach.correction.target import CorrectionConfig, reachable_targets
from tennis_coach.errors import InputError
from tennis_coach.kinematics import mirror, to_right_handed
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.segment import stroke_at
from tennis_coach.synth import StrokeParams, render_stroke, stroke_truth

N, C = len(GRID_S), len(CHANNELS)


def skeleton_with(angles_deg: dict[str, float]) -> SkeletonSequence:
    """One standing frame (image y down) with the right knee, elbow, hip, shoulder bent."""
    joints = {"nose": (100, 20), "left_shoulder": (120, 50), "right_shoulder": (80, 50),
              "left_hip": (112, 130), "right_hip": (88, 130), "left_knee": (112, 180),
              "left_ankle": (112, 230), "left_elbow": (120, 90), "left_wrist": (120, 130)}
    hip = np.array([88.0, 130.0])
    thigh = np.radians(angles_deg.get("hip", 0.0))
    knee = hip + 50 * np.array([np.sin(thigh), np.cos(thigh)])
    shank = thigh - np.radians(angles_deg.get("knee", 0.0))
    ankle = knee + 50 * np.array([np.sin(shank), np.cos(shank)])
    shoulder = np.array([80.0, 50.0])
    upper = -np.radians(angles_deg.get("shoulder", 0.0))
    elbow = shoulder + 40 * np.array([np.sin(upper), np.cos(upper)])
    fore = upper - np.radians(angles_deg.get("elbow", 0.0))
    wrist = elbow + 40 * np.array([np.sin(fore), np.cos(fore)])
    joints.update(right_knee=knee, right_ankle=ankle, right_elbow=elbow, right_wrist=wrist)
    names = tuple(joints)
    xy = np.array([[joints[n] for n in names]], dtype=float)
    return SkeletonSequence.from_joint_arrays(xy, None, names, 30.0, image_size=(200, 250))


def test_control_convention_signs_and_values():
    seq = skeleton_with({"knee": 30, "elbow": 90, "hip": 20, "shoulder": 45})
    angles = StrokeAngles.from_skeleton(seq, "right")
    row = dict(zip(CHANNELS, angles.angle_deg[0]))
    assert row["right_knee"] == pytest.approx(-30)  # knee flexion negative (the paper's)
    assert row["elbow"] == pytest.approx(90)
    assert row["right_hip"] == pytest.approx(20)
    assert row["shoulder"] == pytest.approx(45)
    assert angles.valid[0, CHANNELS.index("right_knee")]
    theta, valid = angles.chain_rad("right_leg")
    np.testing.assert_allclose(theta[0], np.radians([20, -30]))


def test_left_hander_after_mirroring_reads_like_the_right_hander():
    clip = render_stroke(StrokeParams(duration_s=1.0))
    right = StrokeAngles.from_skeleton(clip.truth, "right")
    mirrored, side = to_right_handed(mirror(clip.truth), "left")
    left = StrokeAngles.from_skeleton(mirrored, side)
    np.testing.assert_allclose(left.angle_deg, right.angle_deg, atol=1e-6, equal_nan=True)
    assert body_side("right_knee", "left") == "left knee"
    assert body_side("elbow", "left") == "left elbow"
    assert body_side("right_knee", "right") == "right knee"


def test_missing_keypoints_make_samples_invalid():
    seq = skeleton_with({"knee": 30})
    points = seq.points.copy()
    points[0, seq.joint_names.index("right_ankle")] = [np.nan, np.nan, 0.0]
    angles = StrokeAngles.from_skeleton(seq.replace(points=points), "right")
    assert not angles.valid[0, CHANNELS.index("right_knee")]
    assert angles.valid[0, CHANNELS.index("right_hip")]


def smooth_window(shift_deg: float = 0.0, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = GRID_S
    base = np.column_stack([40 * np.sin(2 * np.pi * (t + 0.1 * c) / 1.6) + 5 * c
                            for c in range(C)])
    return base + shift_deg + rng.normal(0, 1.0, size=(N, C))


def test_dtw_recovers_a_time_stretched_copy():
    template = smooth_window()
    # the student's backswing comes later: sample i of the student = template at warp(i)
    i = np.arange(N, dtype=float)
    before = i <= CONTACT_INDEX
    warped_index = np.where(before, CONTACT_INDEX * (i / CONTACT_INDEX) ** 1.4, i)
    student = np.column_stack([np.interp(warped_index, i, template[:, c]) for c in range(C)])
    mapping = align(template, student, np.full(C, 10.0))
    truth = np.interp(i, warped_index, i)  # student sample matched to each template sample
    assert mapping[CONTACT_INDEX] == pytest.approx(CONTACT_INDEX)
    assert np.abs(mapping[before] - truth[before]).max() <= 2.0
    assert np.abs(mapping - i).max() >= 3  # it did warp


def deviation_with(channel: str, phase_span: tuple[int, int], offset_deg: float) -> Deviation:
    target = smooth_window()
    student = target.copy()
    c = CHANNELS.index(channel)
    student[phase_span[0]:phase_span[1], c] += offset_deg
    spread = np.full((N, C), 8.0)
    phases = {"backswing": (5, 20), "forward_swing": (20, CONTACT_INDEX - 1),
              "contact": (CONTACT_INDEX - 1, CONTACT_INDEX + 2),
              "follow_through": (CONTACT_INDEX + 2, N)}
    return Deviation(student, target, target, spread, student - target, phases, {}, {},
                     np.full(C, 8.0))


@pytest.mark.parametrize("channel, offset, words", [
    ("right_knee", +20, "straighter than the target, bend it more"),
    ("right_knee", -20, "more bent than the target, straighten it"),
    ("elbow", +20, "more bent than the target, straighten it"),
    ("elbow", -20, "straighter than the target, bend it more"),
    ("shoulder", +20, "higher than the target, lower the arm"),
    ("shoulder", -20, "lower than the target, raise the arm"),
    ("right_hip", +20, "more flexed"),
    ("right_hip", -20, "straighter than the target, flex the hip more"),
])
def test_advice_names_joint_phase_and_direction(channel, offset, words):
    assessment = assess(deviation_with(channel, (20, CONTACT_INDEX - 1), offset), "right")
    top = assessment.advice[0]
    assert (top.channel, top.phase) == (channel, "forward_swing")
    assert np.sign(top.deviation) == np.sign(offset)
    assert words in top.message and "20 deg" in top.message


def test_left_hander_advice_names_his_own_side():
    assessment = assess(deviation_with("right_knee", (5, 20), 25), "left")
    assert assessment.advice[0].message.startswith("backswing: left knee 25 deg straighter")


def test_score_falls_monotonically_with_the_fault_and_stays_in_range():
    scores = [assess(deviation_with("right_knee", (5, 20), size), "right").score
              for size in (0, 10, 20, 40, 80, 200)]
    assert all(0 <= s <= 100 for s in scores)
    assert all(a >= b for a, b in zip(scores, scores[1:])) and scores[0] > scores[-1]
    assert scores == [assess(deviation_with("right_knee", (5, 20), size), "right").score
                      for size in (0, 10, 20, 40, 80, 200)]  # deterministic


def test_passive_target_stays_nearer_the_reference_than_active():
    clip = render_stroke(StrokeParams())
    reference = smooth_window() * 0.3 + np.array([20, -30, 20, -30, 40, 60, 0, 0])
    student = reference.copy()
    student[:, CHANNELS.index("right_knee")] -= 20  # the student bends 20 deg more
    targets = reachable_targets(reference, student, clip.truth, CorrectionConfig())
    k = CHANNELS.index("right_knee")
    passive = np.abs(targets.target_deg["passive"][:, k] - reference[:, k])
    active = np.abs(targets.target_deg["active"][:, k] - reference[:, k])
    assert passive[-10:].mean() < 1.0  # stiff: led along the reference
    assert active[-10:].mean() > 5 * passive[-10:].mean()  # compliant: yields to the student
    assert (np.sign(targets.target_deg["active"][-10:, k] - reference[-10:, k]) == -1).all()


def synthetic_library(n: int = 5) -> ReferenceLibrary:
    windows = []
    for k in range(n):
        clip = render_stroke(StrokeParams(swing_scale=0.9 + 0.05 * k, knee_scale=0.9 + 0.05 * k))
        windows.append(_window(clip.truth))
    return build_library({"forehand": windows})


def _window(skeleton: SkeletonSequence) -> StrokeWindow:
    from tennis_coach.correction.build import expert_windows

    return expert_windows(skeleton, "", "right")["image"]


def test_a_stroke_scores_lower_with_straight_knees():
    library = synthetic_library()
    scores = []
    for knee_scale in (1.0, 0.5, 0.0):
        truth = stroke_truth(StrokeParams(knee_scale=knee_scale, seed=3))
        prepared, side = to_right_handed(truth, "right")
        stroke = stroke_at(prepared, int(np.argmin(np.abs(prepared.time_s - 1.16))))
        result = correct_stroke(prepared, stroke, "forehand", side, library)
        scores.append(result.assessment.score)
        if knee_scale == 0.0:
            knees = [a for a in result.assessment.advice if "knee" in a.joint]
            assert knees and all("bend it more" in a.message for a in knees)
    assert scores[0] > scores[1] > scores[2]


def test_unknown_class_and_short_stroke_are_not_scored_with_a_reason():
    library = synthetic_library(3)
    truth = stroke_truth(StrokeParams())
    prepared, side = to_right_handed(truth, "right")
    stroke = stroke_at(prepared, 35)
    missing = correct_stroke(prepared, stroke, "smash", side, library)
    assert not missing.scored and "no reference for class 'smash'" in missing.reason
    short = prepared.slice_frames(30, 40)
    result = correct_stroke(short, stroke_at(short, 5), "forehand", side, library)
    assert not result.scored and "too short to align" in result.reason


def test_library_round_trip_and_bad_files(tmp_path):
    library = synthetic_library(3)
    path = library.save(tmp_path / "lib.json")
    again = ReferenceLibrary.load(path)
    np.testing.assert_allclose(again.references["forehand"].median_deg,
                               library.references["forehand"].median_deg, atol=1e-3)
    data = json.loads(path.read_text())
    data["format"] = "tennis_coach.references/0"
    (tmp_path / "old.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="not a reference library of this version"):
        ReferenceLibrary.load(tmp_path / "old.json")
    data["format"] = "tennis_coach.references/1"
    data["references"]["forehand"]["median_deg"] = [[1.0, 2.0]]
    (tmp_path / "bad.json").write_text(json.dumps(data))
    with pytest.raises(InputError, match="malformed reference library"):
        ReferenceLibrary.load(tmp_path / "bad.json")
    (tmp_path / "text.json").write_text("not json")
    with pytest.raises(InputError, match="not valid JSON"):
        ReferenceLibrary.load(tmp_path / "text.json")


@pytest.fixture(scope="module")
def keypoint_clip(tmp_path_factory):
    folder = tmp_path_factory.mktemp("clip")
    path = folder / "forehand.json"
    stroke_truth(StrokeParams()).save(path)
    return path


def test_analyze_scores_a_keypoint_file_and_is_deterministic(keypoint_clip, tmp_path):
    """The same JSON from a new interpreter and from this process (its models read before)."""
    first = run_cli("analyze", str(keypoint_clip), "-o", str(tmp_path / "a"), "--stroke",
                    "forehand", fresh=True)
    assert first.returncode == 0, first.stderr
    assert "score" in first.stdout
    second = run_cli("analyze", str(keypoint_clip), "-o", str(tmp_path / "b"), "--stroke",
                     "forehand")
    a = (tmp_path / "a" / "forehand.analysis.json").read_text()
    assert a == (tmp_path / "b" / "forehand.analysis.json").read_text()
    stroke = json.loads(a)["strokes"][0]["correction"]
    assert stroke["status"] == "scored" and 0 <= stroke["score"] <= 100
    assert stroke["mode"] == "passive" and stroke["reference"] == "shipped strokes7 experts"
    assert set(stroke["curves"]) >= {"time_norm", *CHANNELS}
    assert second.returncode == 0


@pytest.mark.parametrize("content, message", [
    ('{"format": "tennis_coach.references/0"}', "not a reference library of this version"),
    ("][", "not valid JSON"),
])
def test_analyze_refuses_a_bad_reference_file_in_one_line(keypoint_clip, tmp_path, content,
                                                          message):
    bad = tmp_path / "lib.json"
    bad.write_text(content)
    result = run_cli("analyze", str(keypoint_clip), "-o", str(tmp_path), "--reference", str(bad))
    assert result.returncode == 2
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.stderr


def test_analyze_refuses_a_stroke_class_missing_from_the_library(keypoint_clip, tmp_path):
    result = run_cli("analyze", str(keypoint_clip), "-o", str(tmp_path), "--stroke", "lob")
    assert result.returncode == 2 and "no reference for stroke class 'lob'" in result.stderr


def test_shipped_library_has_every_strokes7_class():
    from tennis_coach.correction.reference import load_library

    library = load_library()
    assert library.classes == ["b_slice", "b_volley", "backhand", "f_volley", "forehand",
                               "serve", "smash"]
    assert all(len(r.sources) == 35 for r in library.references.values())  # n = 1..35
    assert all(r.cell_scale and r.key_ranges for r in library.references.values())
    assert sorted(library.world) == library.classes  # and the 3D references the scores use
    assert all(len(r.sources) == 35 and r.cell_scale and r.angle_source == "world"
               for r in library.world.values())


def test_a_fast_swing_is_kept_and_a_spike_or_a_flip_is_left_out():
    from tennis_coach.correction.compare import unreliable_channels

    angles = np.tile(np.linspace(0, 40, N)[:, None], (1, C))
    elbow, knee, tilt = (CHANNELS.index(c) for c in ("elbow", "right_knee", "shoulder_tilt"))
    angles[20:24, elbow] = [60, 130, 170, 175]  # extends by 70 then 40 deg in 1/30 s: a serve
    angles[24:, elbow] = 175
    angles[30, knee] += 60  # one frame off and back: a pose glitch
    angles[35:, tilt] -= 170  # the shoulder line flips through the vertical
    reasons = unreliable_channels(angles)
    assert "elbow" not in reasons
    assert "a spike of" in reasons["right_knee"]
    assert "a jump of 1" in reasons["shoulder_tilt"]
    assert set(reasons) == {"right_knee", "shoulder_tilt"}
