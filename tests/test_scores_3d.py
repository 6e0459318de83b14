"""3D angles as the scores' angles, one advice line per joint, the degree floor of a cell's z."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tennis_coach.correction.chains import CHANNELS, StrokeAngles
from tennis_coach.correction.compare import Deviation
from tennis_coach.correction.correct import correct_stroke, correction_dict
from tennis_coach.correction.reference import ReferenceLibrary
from tennis_coach.correction.warping import CONTACT_INDEX, GRID_S
from tennis_coach.correction.scoring import MAX_DEG_PER_Z, assess
from tennis_coach.kinematics import joint_angles
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.pose.skeleton import CANONICAL_JOINTS, JOINT_INDEX
from tennis_coach.report.annotated_video import ghost_goals_deg
from tennis_coach.segment import stroke_at
from tennis_coach.synth import StrokeParams, stroke_truth

N, C = len(GRID_S), len(CHANNELS)
PHASES = {"backswing": (5, 20), "forward_swing": (20, CONTACT_INDEX - 1),
          "contact": (CONTACT_INDEX - 1, CONTACT_INDEX + 2),
          "follow_through": (CONTACT_INDEX + 2, N)}
# metres, x to the player's left as seen by a camera he faces, y down, z away from the camera:
# upright trunk; right knee bent 90 deg (shank pointing backwards); right elbow bent 60 deg
# with the upper arm 30 deg forward of the trunk line; the left leg and arm straight down
BODY = {"nose": (0.0, -0.65, -0.1), "left_eye": (0.03, -0.68, -0.08),
        "right_eye": (-0.03, -0.68, -0.08), "left_ear": (0.07, -0.66, 0.0),
        "right_ear": (-0.07, -0.66, 0.0), "left_shoulder": (0.2, -0.5, 0.0),
        "right_shoulder": (-0.2, -0.5, 0.0), "left_hip": (0.12, 0.0, 0.0),
        "right_hip": (-0.12, 0.0, 0.0), "left_elbow": (0.2, -0.2, 0.0),
        "left_wrist": (0.2, 0.05, 0.0), "left_index": (0.2, 0.12, 0.0),
        "left_knee": (0.12, 0.45, 0.0), "left_ankle": (0.12, 0.9, 0.0),
        "left_heel": (0.12, 0.95, 0.04), "left_foot_index": (0.12, 0.95, -0.1),
        "right_knee": (-0.12, 0.45, 0.0), "right_ankle": (-0.12, 0.45, 0.45),
        "right_heel": (-0.12, 0.5, 0.5), "right_foot_index": (-0.12, 0.4, 0.55)}
ELBOW_DEG, UPPER_ARM_DEG = 60.0, 30.0


def _arm() -> dict[str, np.ndarray]:
    """Right elbow and wrist: the upper arm turned forward (-z) from straight down."""
    shoulder = np.array(BODY["right_shoulder"])
    up = np.radians(UPPER_ARM_DEG)
    elbow = shoulder + 0.3 * np.array([0.0, np.cos(up), -np.sin(up)])
    fore = np.radians(UPPER_ARM_DEG + ELBOW_DEG)
    wrist = elbow + 0.25 * np.array([0.0, np.cos(fore), -np.sin(fore)])
    return {"right_elbow": elbow, "right_wrist": wrist,
            "right_index": wrist + 0.05 * (wrist - elbow) / 0.25}


def body_turned(azimuth_deg: float, frames: int = 40) -> SkeletonSequence:
    """The posture of `BODY` turned about the vertical axis by `azimuth_deg`, image points its
    orthographic projection (x, y) in pixels."""
    turn = np.radians(azimuth_deg)
    rotation = np.array([[np.cos(turn), 0.0, -np.sin(turn)], [0.0, 1.0, 0.0],
                         [np.sin(turn), 0.0, np.cos(turn)]])
    joints = {name: np.array(p) for name, p in BODY.items()} | _arm()
    joints["neck"] = (joints["left_shoulder"] + joints["right_shoulder"]) / 2
    joints["pelvis"] = (joints["left_hip"] + joints["right_hip"]) / 2
    world = np.full((frames, len(CANONICAL_JOINTS), 3), np.nan)
    for name, point in joints.items():
        world[:, JOINT_INDEX[name]] = rotation @ point
    points = np.zeros((frames, len(CANONICAL_JOINTS), 3))
    points[..., :2] = 300 + 200 * world[..., :2]
    points[..., 2] = 0.9
    return SkeletonSequence(points, 30.0, world_xyz=world)


@pytest.mark.parametrize("azimuth", [0.0, 40.0, 90.0, 135.0, 180.0, -70.0])
def test_3d_angles_of_a_known_posture_are_the_same_from_every_azimuth(azimuth):
    skeleton = body_turned(azimuth)
    angles = StrokeAngles.from_skeleton(skeleton, "right")
    assert angles.source == "world" and angles.valid.all()
    value = {c: float(np.median(angles.channel(c))) for c in CHANNELS}
    assert value["right_knee"] == pytest.approx(-90.0, abs=0.5)
    assert value["left_knee"] == pytest.approx(0.0, abs=0.5)
    assert value["elbow"] == pytest.approx(ELBOW_DEG, abs=0.5)
    assert value["shoulder"] == pytest.approx(UPPER_ARM_DEG, abs=0.5)
    assert value["right_hip"] == pytest.approx(0.0, abs=0.5)
    assert value["trunk_lean"] == pytest.approx(0.0, abs=0.5)
    assert value["shoulder_tilt"] == pytest.approx(0.0, abs=0.5)


def test_2d_angles_of_that_posture_depend_on_the_camera_and_are_kept_for_2d_skeletons():
    oblique = joint_angles(body_turned(45.0))["right_elbow_deg"].median()
    side = joint_angles(body_turned(90.0))["right_elbow_deg"].median()
    assert side == pytest.approx(ELBOW_DEG, abs=1.0) and abs(oblique - side) > 5.0
    flat = StrokeAngles.from_skeleton(body_turned(0.0).replace(world_xyz=None), "right")
    assert flat.source == "image"
    with pytest.raises(ValueError):
        StrokeAngles.from_skeleton(body_turned(0.0).replace(world_xyz=None), "right",
                                   source="world")


def _with_flat_world(skeleton: SkeletonSequence) -> SkeletonSequence:
    """The skeleton with world landmarks in the image plane (z = 0), metres of 300 px."""
    world = np.zeros(skeleton.points.shape)
    world[..., :2] = skeleton.xy / 300.0
    return skeleton.replace(world_xyz=world)


@pytest.fixture(scope="module")
def both_sources_library() -> ReferenceLibrary:
    from tennis_coach.correction.build import expert_windows
    from tennis_coach.correction.reference import build_library

    windows = [expert_windows(_with_flat_world(stroke_truth(StrokeParams(
        knee_scale=0.9 + 0.05 * k, swing_scale=0.9 + 0.05 * k))), "", "right",
        contact_model=False) for k in range(4)]
    assert all(set(w) == {"image", "world"} for w in windows)
    return build_library({"forehand": [w["image"] for w in windows]},
                         world_windows={"forehand": [w["world"] for w in windows]})


def test_library_holds_2d_and_3d_references_and_each_skeleton_meets_its_own(
        both_sources_library, tmp_path):
    library = ReferenceLibrary.load(both_sources_library.save(tmp_path / "lib.json"))
    assert library.world["forehand"].angle_source == "world"
    assert library.references["forehand"].angle_source == "image"
    np.testing.assert_allclose(library.world["forehand"].median_deg,
                               both_sources_library.world["forehand"].median_deg, atol=1e-3)
    assert library.angle_source("forehand", has_world=True) == "world"
    assert library.angle_source("forehand", has_world=False) == "image"
    assert library.angle_source("serve", has_world=True) == "image"
    truth = stroke_truth(StrokeParams(knee_scale=0.6))
    stroke = stroke_at(truth, int(np.argmax(truth.joint_xy("right_wrist")[:, 0])))
    for skeleton, source in ((truth, "image"), (_with_flat_world(truth), "world")):
        result = correct_stroke(skeleton, stroke, "forehand", "right", library)
        assert result.scored and result.window.angle_source == source
        assert correction_dict(result)["angles"] == source
        assert ("3D angles" in result.reference_view) == (source == "world")


def test_an_old_library_without_3d_references_scores_in_2d(both_sources_library):
    old = replace(both_sources_library, world={})
    truth = _with_flat_world(stroke_truth(StrokeParams()))
    stroke = stroke_at(truth, int(np.argmax(truth.joint_xy("right_wrist")[:, 0])))
    result = correct_stroke(truth, stroke, "forehand", "right", old)
    assert result.scored and result.window.angle_source == "image"


def cells_deviation(per_phase_deg: dict[str, float], channel: str = "elbow",
                    offset_spread_deg: float = 10.0, spread_deg: float = 10.0) -> Deviation:
    """A deviation of `channel` that is `per_phase_deg[phase]` in each phase (0 elsewhere)."""
    dev = np.zeros((N, C))
    for phase, size in per_phase_deg.items():
        start, stop = PHASES[phase]
        dev[start:stop, CHANNELS.index(channel)] = size
    target = np.zeros((N, C))
    return Deviation(dev, target, target, np.full((N, C), spread_deg), dev, PHASES, {}, {},
                     np.full(C, offset_spread_deg))


def _elbow_lines(assessment) -> list:
    return [a for a in assessment.advice if a.channel == "elbow"]


def test_an_offset_and_a_phase_of_one_joint_give_one_line_that_agrees_with_the_student():
    # 70 deg more bent all stroke, only 12 in the follow-through: the follow-through's own
    # deviation (-58 from the offset) is the largest z, yet the student is more bent there too
    assessment = assess(cells_deviation({"backswing": 70.0, "forward_swing": 70.0,
                                         "contact": 70.0, "follow_through": 12.0},
                                        offset_spread_deg=40.0, spread_deg=8.0), "right")
    worst = max(assessment.cells, key=lambda c: abs(c.z))
    assert (worst.channel, worst.phase) == ("elbow", "follow_through")
    (line,) = _elbow_lines(assessment)
    assert line.phase == "whole_stroke" and line.deviation == pytest.approx(70.0)
    assert line.z == worst.z
    assert "whole stroke: right elbow 70 deg more bent than the target" in line.message
    assert "straighter" not in line.message


def test_a_joint_off_both_ways_is_told_where_it_is_furthest_off():
    # the THETIS shape: the arm 100 deg higher early, 15 deg lower late; the largest z is a
    # late phase's own deviation (-85 from an offset of 70), the line the early phase
    dev = np.zeros((N, C))
    column = CHANNELS.index("shoulder")
    dev[:20, column], dev[20:29, column], dev[29:, column] = 100.0, 70.0, -15.0
    target = np.zeros((N, C))
    assessment = assess(Deviation(dev, target, target, np.full((N, C), 10.0), dev, PHASES, {},
                                  {}, np.full(C, 40.0)), "right")
    worst = max(assessment.cells, key=lambda c: abs(c.z))
    assert worst.channel == "shoulder" and worst.phase in ("contact", "follow_through")
    (line,) = [a for a in assessment.advice if a.channel == "shoulder"]
    assert line.phase == "backswing" and line.deviation == pytest.approx(100.0)
    assert "backswing: right shoulder 100 deg higher than the target, lower the arm" \
        in line.message


def test_a_phase_line_states_what_the_student_shows_in_that_phase():
    assessment = assess(cells_deviation({"backswing": 10.0, "forward_swing": 10.0,
                                         "contact": 10.0, "follow_through": -40.0}), "right")
    (line,) = _elbow_lines(assessment)
    assert line.phase == "follow_through"
    assert line.deviation == pytest.approx(-40.0, abs=0.5)  # offset 10 + own -50
    assert "follow-through: right elbow 40 deg straighter than the target" in line.message


@pytest.mark.parametrize("size_deg", [4 * MAX_DEG_PER_Z, 60.0, 90.0])
def test_a_line_of_many_degrees_never_sits_beside_a_good_score(size_deg):
    # professionals vary by 40 deg in this cell: the raw z of the fault is small
    assessment = assess(cells_deviation({"follow_through": size_deg}, spread_deg=40.0,
                                        offset_spread_deg=40.0), "right")
    assert abs(assessment.advice[0].deviation) >= 4 * MAX_DEG_PER_Z - 1e-6
    assert assessment.score < 75


def test_the_degree_floor_keeps_the_score_monotone():
    scores = [assess(cells_deviation({"follow_through": size}, spread_deg=40.0), "right").score
              for size in (0.0, 10.0, 30.0, 50.0, 80.0, 120.0)]
    assert all(a > b for a, b in zip(scores, scores[1:]))


def test_the_3d_ghost_is_the_3d_correction_applied_to_the_2d_limb():
    skeleton = body_turned(30.0)
    xy = skeleton.xy[0]
    names = skeleton.joint_names
    now = joint_angles(skeleton)["right_knee_deg"].iloc[0]  # 2D: foreshortened
    goals = ghost_goals_deg(xy, names, "right", {"right_knee": -60.0}, {"right_knee": -90.0},
                            "world")
    assert goals["right_knee"] == pytest.approx(max(now - 30.0, 0.0), abs=1e-6)
    side = body_turned(90.0).xy[0]
    goals = ghost_goals_deg(side, names, "right", {"right_knee": -60.0},
                            {"right_knee": -90.0}, "world")
    assert goals["right_knee"] == pytest.approx(60.0, abs=0.5)  # seen side-on, 3D = 2D
    assert ghost_goals_deg(xy, names, "right", {"elbow": 20.0}, {"elbow": 60.0},
                           "image") == {"elbow": 20.0}


@pytest.mark.parametrize("speed, side", [(2.0, "backhand"), (-2.0, "forehand"), (0.5, "")])
def test_swing_side_reads_which_way_the_hitting_hand_crosses_the_body(speed, side):
    from tennis_coach.correction.swing import swing_side

    skeleton = body_turned(35.0)
    world = skeleton.world_xyz.copy()
    right, left = (world[0, JOINT_INDEX[f"{s}_hip"]] for s in ("right", "left"))
    across = (right - left) / np.linalg.norm(right - left)
    torso_m = np.linalg.norm(world[0, JOINT_INDEX["neck"]] - world[0, JOINT_INDEX["pelvis"]])
    time_s = np.arange(skeleton.n_frames)[:, None] / skeleton.fps
    for joint in ("right_wrist", "right_index"):
        world[:, JOINT_INDEX[joint]] += across * speed * torso_m * time_s
    assert swing_side(skeleton.replace(world_xyz=world), 20) == side
    assert swing_side(skeleton.replace(world_xyz=None), 20) == ""


def test_the_class_fallback_keeps_the_likely_classes_of_the_swing_side():
    from tennis_coach.correction.swing import same_side

    probabilities = {"f_volley": 0.49, "backhand": 0.24, "forehand": 0.15, "serve": 0.12}
    likely = ["f_volley", "backhand"]
    assert same_side(likely, probabilities, "forehand") == ["f_volley", "forehand"]
    assert same_side(likely, probabilities, "backhand") == ["backhand"]
    assert same_side(likely, probabilities, "") == likely
    assert same_side(["forehand", "f_volley"], probabilities, "backhand") == \
        ["forehand", "f_volley"]  # none of that side: the stroke model outweighs the cue
