"""Scores and advice from one z per cell, the worst-cell rule, the camera view, the class fallback."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tennis_coach.correction.chains import CHANNELS
from tennis_coach.correction.compare import Deviation
from tennis_coach.classify.confidence import is_uncertain, likely_classes, uncertain_text
from tennis_coach.correction.correct import correct_stroke, correction_dict
from tennis_coach.correction.reference import build_library, ReferenceLibrary
from tennis_coach.correction.warping import CONTACT_INDEX, GRID_S
from tennis_coach.correction.scoring import HALF_SCORE_Z, assess, score_of, soft_max
from tennis_coach.correction.view import stroke_view, view_of
from tennis_coach.kinematics import to_right_handed
from tennis_coach.pose.skeleton import CANONICAL_JOINTS, JOINT_INDEX
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.segment import stroke_at
from tennis_coach.synth import StrokeParams, stroke_truth

N, C = len(GRID_S), len(CHANNELS)
PHASES = {"backswing": (5, 20), "forward_swing": (20, CONTACT_INDEX - 1),
          "contact": (CONTACT_INDEX - 1, CONTACT_INDEX + 2),
          "follow_through": (CONTACT_INDEX + 2, N)}


def deviation(faults: dict[tuple[str, str], float], noise_deg: float = 0.0) -> Deviation:
    """Deviations of `noise_deg` (a fixed pattern) plus a fault (deg) per (channel, phase)."""
    rng = np.random.default_rng(7)
    dev = rng.normal(0.0, noise_deg, (N, C)) if noise_deg else np.zeros((N, C))
    for (channel, phase), size in faults.items():
        start, stop = PHASES[phase]
        dev[start:stop, CHANNELS.index(channel)] += size
    target = np.zeros((N, C))
    spread = np.full((N, C), 10.0)
    return Deviation(dev, target, target, spread, dev, PHASES, {}, {}, np.full(C, 10.0))


def test_score_and_advice_read_the_same_z():
    assessment = assess(deviation({("right_knee", "forward_swing"): 35.0}, 3.0), "right")
    first = assessment.advice[0]
    cell = next(c for c in assessment.cells
                if (c.channel, c.phase) == (first.channel, first.phase))
    assert (first.channel, first.phase) == ("right_knee", "forward_swing")
    assert first.z == cell.z == max((c.z for c in assessment.cells), key=abs)
    assert assessment.score == score_of(soft_max([c.z for c in assessment.cells]))


def test_one_joint_far_out_costs_points_however_good_the_rest_is():
    good = assess(deviation({}, 3.0), "right").score
    one_bad = assess(deviation({("elbow", "follow_through"): 60.0}, 3.0), "right")
    assert good - one_bad.score >= 15  # one cell of 40 is not averaged away
    assert abs(one_bad.advice[0].z) > 4 and one_bad.score < 75  # the consistency rule
    # a second bad cell costs more still, and no deviation ever raises the score
    two_bad = assess(deviation({("elbow", "follow_through"): 60.0,
                                ("left_knee", "backswing"): 60.0}, 3.0), "right").score
    assert two_bad < one_bad.score


@pytest.mark.parametrize("channel, phase", [("right_knee", "backswing"),
                                            ("shoulder", "follow_through")])
def test_score_never_rises_as_a_fault_grows_and_has_no_dead_zone(channel, phase):
    scores = [assess(deviation({(channel, phase): size}), "right").score
              for size in (0.0, 6.0, 12.0, 25.0, 50.0, 100.0, 300.0)]
    assert scores[0] == 100.0
    assert all(0 <= s <= 100 for s in scores)
    assert all(a > b for a, b in zip(scores, scores[1:]))  # strictly: even a small one counts


def test_half_score_is_where_the_formula_says():
    assert score_of(0.0) == 100.0
    assert score_of(HALF_SCORE_Z) == 50.0
    assert soft_max([3.0]) == 3.0 and soft_max([3.0, 1.0]) > 3.0


def skeleton_turned(azimuth_deg: float, frames: int = 40) -> SkeletonSequence:
    """A standing skeleton in 3D (metres, y down, z away from the camera) facing the camera,
    turned about the vertical axis so that it faces `azimuth_deg` (+90: its right side to
    the camera); its image points are the 3D points' x, y in pixels."""
    body = {"left_hip": (0.12, 0.0, 0.0), "right_hip": (-0.12, 0.0, 0.0),
            "left_shoulder": (0.2, -0.5, 0.0), "right_shoulder": (-0.2, -0.5, 0.0),
            "left_knee": (0.12, 0.45, 0.0), "right_knee": (-0.12, 0.45, 0.0),
            "nose": (0.0, -0.7, -0.1)}
    turn = np.radians(azimuth_deg)
    # facing the camera is forward = -z; turning by +azimuth brings the forward towards +x
    rotation = np.array([[np.cos(turn), 0.0, -np.sin(turn)], [0.0, 1.0, 0.0],
                         [np.sin(turn), 0.0, np.cos(turn)]])
    world = np.full((frames, len(CANONICAL_JOINTS), 3), np.nan)
    for name, point in body.items():
        world[:, JOINT_INDEX[name]] = rotation @ np.array(point)
    points = np.full((frames, len(CANONICAL_JOINTS), 3), np.nan)
    points[..., :2] = 300 + 200 * world[..., :2]
    points[..., 2] = np.where(np.isfinite(world[..., 0]), 0.9, 0.0)
    return SkeletonSequence(points, 30.0, world_xyz=world)


@pytest.mark.parametrize("azimuth, view", [(0, "front"), (30, "front"), (90, "side_hitting"),
                                           (-100, "side_away"), (180, "behind"),
                                           (-150, "behind")])
def test_view_from_3d_points_of_known_azimuth(azimuth, view):
    estimate = stroke_view(skeleton_turned(azimuth), 20)
    assert estimate.view == view
    assert abs((estimate.azimuth_deg - azimuth + 180) % 360 - 180) < 1.0


def test_view_is_unknown_without_3d_points():
    flat = skeleton_turned(0).replace(world_xyz=None)
    assert stroke_view(flat, 20).view == "unknown" and view_of(float("nan")) == "unknown"


def _windows(knee_scale: float, swing_scale: float, n: int = 4) -> list:
    from tennis_coach.correction.build import expert_windows

    return [expert_windows(stroke_truth(StrokeParams(
        knee_scale=knee_scale + 0.04 * k, swing_scale=swing_scale + 0.04 * k)), "",
        "right")["image"] for k in range(n)]


@pytest.fixture(scope="module")
def two_class_library() -> ReferenceLibrary:
    return build_library({"forehand": _windows(1.0, 1.0), "b_slice": _windows(0.0, 0.4)})


def test_unsure_stroke_is_scored_against_the_class_it_matches_best(two_class_library):
    truth = stroke_truth(StrokeParams(seed=3))
    prepared, side = to_right_handed(truth, "right")
    stroke = stroke_at(prepared, int(np.argmin(np.abs(prepared.time_s - 1.16))))
    unsure = {"b_slice": 0.5, "forehand": 0.4, "serve": 0.1}
    result = correct_stroke(prepared, stroke, "b_slice", side, two_class_library,
                            probabilities=unsure)
    assert result.label == "forehand" and result.class_choice["chosen"] == "forehand"
    tried = result.class_choice["candidates"]
    assert set(tried) == {"b_slice", "forehand"}  # serve has no reference here
    assert tried["forehand"]["distance"] < tried["b_slice"]["distance"]
    assert "unsure" in correction_dict(result)["class_choice"]["why"]
    sure = correct_stroke(prepared, stroke, "b_slice", side, two_class_library,
                          probabilities={"b_slice": 0.9, "forehand": 0.1})
    assert sure.label == "b_slice" and sure.class_choice is None


def test_likely_classes_follow_the_thresholds(two_class_library):
    allowed = two_class_library.classes
    assert likely_classes({"forehand": 0.65, "b_slice": 0.35}, allowed) == ["forehand"]
    assert likely_classes({"forehand": 0.7, "b_slice": 0.55}, allowed) == [
        "forehand", "b_slice"]  # within the margin
    assert likely_classes({"forehand": 0.55, "b_slice": 0.1}, allowed) == [
        "forehand", "b_slice"]  # unsure: the two likeliest
    # a class without a reference is never tried
    assert likely_classes({"serve": 0.5, "forehand": 0.45, "b_slice": 0.05}, allowed) == [
        "forehand", "b_slice"]


def test_one_uncertainty_rule_for_every_output():
    assert not is_uncertain({"forehand": 0.65, "b_slice": 0.35})
    assert is_uncertain({"forehand": 0.59, "b_slice": 0.1})  # top under 0.6
    assert is_uncertain({"forehand": 0.62, "b_slice": 0.45})  # second within 0.2
    assert uncertain_text({"forehand": 0.62, "b_slice": 0.45, "serve": 0.03}) == \
        "uncertain: forehand 62% or b_slice 45%"


def test_view_references_are_built_used_and_saved(tmp_path):
    from tennis_coach.correction.build import expert_windows

    windows = [expert_windows(stroke_truth(StrokeParams(knee_scale=0.8 + 0.03 * k)), "",
                              "right")["image"] for k in range(10)]
    behind = [replace(w, view="behind") for w in windows[:8]] + windows[8:]
    library = build_library({"forehand": behind}, min_view_experts=8)
    assert set(library.views["forehand"]) == {"behind"}
    reference, why = library.for_view("forehand", "behind")
    assert reference.view == "behind" and "8 experts of that view" in why
    pooled, why = library.for_view("forehand", "front")
    assert pooled.view == "" and "too few experts filmed from the front view" in why
    again = ReferenceLibrary.load(library.save(tmp_path / "lib.json"))
    assert again.views["forehand"]["behind"].sources == reference.sources
    assert again.references["forehand"].cell_scale == library.references["forehand"].cell_scale
    assert again.references["forehand"].key_ranges == library.references["forehand"].key_ranges
    assert not build_library({"forehand": behind}).views  # views only when asked
    with pytest.raises(ValueError):
        build_library({"forehand": behind}, min_view_experts=3)


def test_grades_say_what_the_score_means():
    from tennis_coach.correction.scoring import grade_of

    assert grade_of(95).startswith("excellent") and grade_of(90).startswith("excellent")
    assert grade_of(80).startswith("good") and grade_of(60).startswith("needs work")
    assert grade_of(20).startswith("major fault")
    assert score_of(1.63) >= 90 > score_of(1.7)  # the table of docs/correction.md
    assert score_of(4.0) < 75 <= score_of(3.9)
