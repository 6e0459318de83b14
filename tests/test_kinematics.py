"""Joint angles of synthetic skeletons with known answers, cleaning, handedness, mirroring."""

from __future__ import annotations

import numpy as np
import pytest

from tennis_coach import kinematics
from tennis_coach.pose import SkeletonSequence
from tennis_coach.pose.skeleton import JOINT_INDEX

FPS = 30.0


def standing(n_frames: int = 1) -> dict[str, np.ndarray]:
    """A person facing the camera, arms hanging, legs straight (image y down, pixels)."""
    joints = {
        "nose": (100, 20), "left_shoulder": (120, 50), "right_shoulder": (80, 50),
        "left_elbow": (120, 90), "right_elbow": (80, 90), "left_wrist": (120, 130),
        "right_wrist": (80, 130), "left_index": (120, 145), "right_index": (80, 145),
        "left_hip": (112, 130), "right_hip": (88, 130), "left_knee": (112, 180),
        "right_knee": (88, 180), "left_ankle": (112, 230), "right_ankle": (88, 230),
        "left_heel": (112, 236), "right_heel": (88, 236),
        "left_foot_index": (127, 236), "right_foot_index": (73, 236),
    }
    return {k: np.tile(np.array(v, float), (n_frames, 1)) for k, v in joints.items()}


def to_sequence(joints: dict[str, np.ndarray], fps: float = FPS) -> SkeletonSequence:
    names = tuple(joints)
    xy = np.stack([joints[n] for n in names], axis=1)
    return SkeletonSequence.from_joint_arrays(xy, None, names, fps, image_size=(200, 250))


def test_standing_pose_is_all_zero():
    angles = kinematics.joint_angles(to_sequence(standing())).iloc[0]
    for side in ("left", "right"):
        for joint in ("elbow", "knee", "wrist", "shoulder", "hip", "ankle"):
            assert angles[f"{side}_{joint}_deg"] == pytest.approx(0, abs=1e-6), joint
    assert angles["trunk_inclination_deg"] == pytest.approx(0, abs=1e-6)
    assert angles["shoulder_line_deg"] == pytest.approx(0, abs=1e-6)


def test_known_angles():
    joints = standing()
    joints["right_wrist"] = np.array([[40.0, 90.0]])  # forearm horizontal: elbow 90
    joints["left_elbow"] = np.array([[160.0, 50.0]])  # upper arm horizontal: shoulder 90
    joints["left_wrist"] = np.array([[200.0, 50.0]])
    joints["right_ankle"] = np.array([[88.0 + 50 * np.sin(np.radians(30)),
                                       180.0 + 50 * np.cos(np.radians(30))]])  # knee 30
    joints["left_knee"] = np.array([[112.0, 130.0 - 50]])  # thigh straight up: hip 180
    angles = kinematics.joint_angles(to_sequence(joints)).iloc[0]
    assert angles["right_elbow_deg"] == pytest.approx(90)
    assert angles["left_shoulder_deg"] == pytest.approx(90)
    assert angles["left_elbow_deg"] == pytest.approx(0, abs=1e-6)
    assert angles["right_knee_deg"] == pytest.approx(30)
    assert angles["left_hip_deg"] == pytest.approx(180)


def test_trunk_inclination_sign():
    joints = standing()
    for name in ("nose", "left_shoulder", "right_shoulder"):
        joints[name] = joints[name] + np.array([80.0, 0.0])  # neck 80 px right of pelvis
    angles = kinematics.joint_angles(to_sequence(joints)).iloc[0]
    assert angles["trunk_inclination_deg"] == pytest.approx(np.degrees(np.arctan2(80, 80)))


def test_line_angles_mean_the_same_stance_in_every_clip():
    n = 90
    joints = standing(n)
    tilt = np.radians(np.linspace(-30, 30, n))
    centre = np.array([100.0, 50.0])
    offset = 20 * np.column_stack([np.cos(tilt), -np.sin(tilt)])  # right shoulder rises
    joints["left_shoulder"], joints["right_shoulder"] = centre - offset, centre + offset
    line = kinematics.joint_angles(to_sequence(joints))["shoulder_line_deg"].to_numpy()
    np.testing.assert_allclose(line, np.degrees(tilt), atol=1e-9)
    # left and right swapped in half the frames, and the clip starting elsewhere: same values
    swapped = dict(joints)
    swapped["left_shoulder"] = np.where(np.arange(n)[:, None] % 2, joints["right_shoulder"],
                                        joints["left_shoulder"])
    swapped["right_shoulder"] = np.where(np.arange(n)[:, None] % 2, joints["left_shoulder"],
                                         joints["right_shoulder"])
    again = kinematics.joint_angles(to_sequence(swapped))["shoulder_line_deg"].to_numpy()
    np.testing.assert_allclose(again, line, atol=1e-9)


def test_line_angle_is_missing_when_the_player_is_side_on():
    joints = standing()
    joints["left_shoulder"] = np.array([[99.0, 50.0]])
    joints["right_shoulder"] = np.array([[101.0, 49.0]])  # 2 px apart: shoulders overlap
    angles = kinematics.joint_angles(to_sequence(joints)).iloc[0]
    assert np.isnan(angles["shoulder_line_deg"])
    assert np.isfinite(angles["hip_line_deg"])


def test_gap_filling_and_long_gap_report():
    track = np.arange(40, dtype=float)
    track[5:8] = np.nan  # short: filled
    track[15:30] = np.nan  # long: kept and reported
    out, filled, gaps = kinematics.fill_gaps(track, max_gap=10)
    np.testing.assert_allclose(out[5:8], [5, 6, 7])
    assert filled.sum() == 3
    assert gaps == [(15, 30)] and np.isnan(out[15:30]).all()


def test_hampel_removes_a_spike_but_not_smooth_motion():
    t = np.linspace(0, 2, 60)
    track = 100 * np.sin(2 * np.pi * t)
    clean, outliers = kinematics.hampel(track, 7, 3.0, min_jump=10.0)
    assert not outliers.any()
    spiky = track.copy()
    spiky[30] += 80
    marked, outliers = kinematics.hampel(spiky, 7, 3.0, min_jump=10.0)
    assert outliers.sum() == 1 and outliers[30] and np.isnan(marked[30])
    filled, _, _ = kinematics.fill_gaps(marked, max_gap=10)
    assert abs(filled[30] - track[30]) < 2


def test_butterworth_is_zero_phase_low_pass():
    t = np.arange(0, 4, 1 / FPS)
    slow, fast = np.sin(2 * np.pi * 1.0 * t), 0.5 * np.sin(2 * np.pi * 12.0 * t)
    out, ran = kinematics.lowpass(slow + fast, FPS, cutoff_hz=6.0, order=4)
    assert ran
    middle = slice(15, -15)
    assert np.abs(out[middle] - slow[middle]).max() < 0.05  # no lag, fast part gone
    short, ran = kinematics.lowpass(np.arange(3.0), FPS, 6.0, 4)
    assert not ran and np.array_equal(short, np.arange(3.0))


def test_clean_fills_nan_joints_and_reports(tmp_path):
    n = 60
    joints = standing(n)
    joints["right_wrist"] = joints["right_wrist"] + np.column_stack(
        [30 * np.sin(np.linspace(0, 2 * np.pi, n)), np.zeros(n)])
    seq = to_sequence(joints)
    points = seq.points.copy()
    w = JOINT_INDEX["right_wrist"]
    points[20:24, w] = np.nan
    points[40, w, 2] = 0.05  # low confidence: treated as missing
    cleaned, report = kinematics.clean(seq.replace(points=points))
    assert np.isfinite(cleaned.joint_xy("right_wrist")).all()
    assert report.n_filled >= 5 and report.filtered
    np.testing.assert_allclose(cleaned.joint_xy("right_wrist")[21], seq.joint_xy("right_wrist")[21],
                               atol=3)


def swing(side: str, n: int = 45) -> SkeletonSequence:
    joints = standing(n)
    phase = np.linspace(0, np.pi, n)
    joints[f"{side}_wrist"] = joints[f"{side}_elbow"] + 40 * np.column_stack(
        [np.cos(3 * phase), np.sin(3 * phase)])
    return to_sequence(joints)


def test_handedness_from_wrist_speed():
    assert kinematics.detect_handedness(swing("right")) == "right"
    assert kinematics.detect_handedness(swing("left")) == "left"


def test_mirror_makes_a_left_hander_right_handed():
    left = swing("left")
    mirrored, side = kinematics.to_right_handed(left)
    assert side == "left"
    assert kinematics.detect_handedness(mirrored) == "right"
    a = kinematics.joint_angles(left)
    b = kinematics.joint_angles(mirrored)
    for joint in ("elbow", "shoulder", "knee", "hip"):
        np.testing.assert_allclose(b[f"right_{joint}_deg"], a[f"left_{joint}_deg"], atol=1e-9)
    np.testing.assert_allclose(kinematics.mirror(mirrored).points, left.points, atol=1e-9)


def test_angular_velocity_units():
    n = 31
    joints = standing(n)
    rate_deg_per_s = 90.0
    angle = np.radians(rate_deg_per_s * np.arange(n) / FPS)
    joints["right_wrist"] = joints["right_elbow"] + 40 * np.column_stack(
        [-np.sin(angle), np.cos(angle)])
    velocities = kinematics.angular_velocities(kinematics.joint_angles(to_sequence(joints)))
    np.testing.assert_allclose(velocities["right_elbow_deg_per_s"][1:-1], rate_deg_per_s, rtol=1e-6)


def test_a_few_frames_with_left_and_right_swapped_are_repaired():
    n = 40
    joints = standing(n)
    sway = 15 * np.sin(np.linspace(0, 2 * np.pi, n))[:, None] * np.array([1.0, 0.0])
    joints = {name: xy + sway for name, xy in joints.items()}  # the player sways sideways
    truth = to_sequence(joints)
    swapped = dict(joints)
    for left in [name for name in joints if name.startswith("left_")]:
        right = left.replace("left_", "right_")
        if right in joints:
            swapped[left] = joints[left].copy()
            swapped[right] = joints[right].copy()
            swapped[left][20:22], swapped[right][20:22] = joints[right][20:22], joints[left][20:22]
    repaired, n_swapped = kinematics.repair_swaps(to_sequence(swapped))
    assert n_swapped == 2
    np.testing.assert_allclose(repaired.xy, truth.xy, atol=1e-9)
    # the 3D joints (here the 2D ones at depth 0) are swapped back with them
    def as_3d(seq):
        return np.concatenate([seq.xy / 100, 0 * seq.xy[..., :1]], axis=2)

    swapped_3d = to_sequence(swapped)
    repaired = kinematics.repair_swaps(swapped_3d.replace(world_xyz=as_3d(swapped_3d)))[0]
    np.testing.assert_allclose(repaired.world_xyz, as_3d(truth), atol=1e-9)
    again, none = kinematics.repair_swaps(truth)
    assert none == 0 and np.array_equal(again.xy, truth.xy, equal_nan=True)
    report = kinematics.clean(to_sequence(swapped))[1]
    assert report.n_swapped == 2 and "left/right repaired in 2 frames" in report.summary()
