"""The canonical skeleton, the node model, and every keypoint reader."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from tennis_coach.errors import InputError
from tennis_coach.pose import SkeletonSequence, load_keypoints
from tennis_coach.pose.skeleton import (
    BLAZEPOSE_LANDMARKS,
    CANONICAL_JOINTS,
    COCO17_JOINTS,
    NodeClass,
    node_classes,
)


def test_node_classes_follow_the_paper():
    classes = node_classes()
    assert classes["neck"] == classes["pelvis"] == NodeClass.CONNECTION
    for end in ("nose", "left_wrist", "right_wrist", "left_ankle", "right_ankle"):
        assert classes[end] == NodeClass.END
    for ordinary in ("left_elbow", "right_knee", "left_shoulder", "right_hip"):
        assert classes[ordinary] == NodeClass.ORDINARY
    assert len(classes) == 15


def test_derived_joints_are_midpoints():
    xy = np.random.default_rng(0).uniform(0, 100, (4, 17, 2))
    seq = SkeletonSequence.from_joint_arrays(xy, np.ones((4, 17)), COCO17_JOINTS, 30.0)
    np.testing.assert_allclose(seq.joint_xy("neck"), (xy[:, 5] + xy[:, 6]) / 2)
    np.testing.assert_allclose(seq.joint_xy("pelvis"), (xy[:, 11] + xy[:, 12]) / 2)
    assert np.isnan(seq.joint_xy("left_heel")).all()
    assert seq.points.shape == (4, len(CANONICAL_JOINTS), 3)


def test_validation_rejects_bad_shapes():
    with pytest.raises(ValueError):
        SkeletonSequence(points=np.zeros((3, 5, 3)), fps=30.0)
    with pytest.raises(ValueError):
        SkeletonSequence(points=np.zeros((3, len(CANONICAL_JOINTS), 3)), fps=0.0)


def _coco_file(path, n_frames=5):
    rng = np.random.default_rng(1)
    rows = []
    for i in range(n_frames):
        kp = np.column_stack([rng.uniform(0, 640, 17), rng.uniform(0, 480, 17), np.full(17, 0.9)])
        rows.append({"image_id": f"{i}.jpg", "category_id": 1, "keypoints": kp.ravel().tolist(),
                     "score": 2.5})
        rows.append({"image_id": f"{i}.jpg", "category_id": 1,  # a weaker second person
                     "keypoints": (kp * 0.5).ravel().tolist(), "score": 0.3})
    path.write_text(json.dumps(rows))
    return rows


def test_coco_reader_keeps_best_person(tmp_path):
    rows = _coco_file(tmp_path / "a.json")
    seq = load_keypoints(tmp_path / "a.json")
    assert seq.n_frames == 5
    expected = np.array(rows[0]["keypoints"]).reshape(17, 3)
    np.testing.assert_allclose(seq.joint_xy("left_wrist")[0], expected[9, :2])


def test_mediapipe_reader_scales_normalised_coordinates(tmp_path):
    frames = [{"frame": i + 1, "landmarks": [{"x": 0.5, "y": 0.25, "z": 0.0, "visibility": 0.8}
                                             for _ in BLAZEPOSE_LANDMARKS]} for i in range(3)]
    frames[1]["landmarks"] = []  # a frame without a person
    path = tmp_path / "mp.json"
    path.write_text(json.dumps({"landmarks_data": frames}))
    seq = load_keypoints(path, image_size=(800, 400))
    np.testing.assert_allclose(seq.joint_xy("right_heel")[0], [400, 100])
    assert np.isnan(seq.joint_xy("nose")[1]).all() and seq.confidence[1].max() == 0
    assert list(seq.frame_index) == [0, 1, 2]


def test_movenet_reader_puts_x_before_y(tmp_path):
    names = ["nose", "left_shoulder", "right_shoulder", "left_hip", "right_hip"]
    table = {}
    for k, n in enumerate(names):
        table[f"{n}_y"] = [0.1 * k, 0.1 * k]
        table[f"{n}_x"] = [0.5, 0.6]
    table["shot"] = ["forehand", "forehand"]
    pd.DataFrame(table).to_csv(tmp_path / "shot.csv", index=False)
    seq = load_keypoints(tmp_path / "shot.csv")
    np.testing.assert_allclose(seq.joint_xy("left_shoulder")[1], [0.6, 0.1])
    assert np.isnan(seq.joint_xy("left_knee")).all()


@pytest.mark.parametrize("suffix", [".json", ".csv"])
def test_own_format_round_trip_keeps_nans(tmp_path, suffix):
    xy = np.random.default_rng(2).uniform(0, 500, (6, 17, 2))
    xy[2, 9] = np.nan
    seq = SkeletonSequence.from_joint_arrays(xy, np.full((6, 17), 0.7), COCO17_JOINTS, 25.0,
                                             image_size=(640, 480))
    back = load_keypoints(seq.save(tmp_path / f"s{suffix}"))
    assert back.fps == pytest.approx(25.0)
    np.testing.assert_allclose(back.points, seq.points, atol=1e-3)

@pytest.mark.parametrize("suffix", [".json", ".csv"])
def test_variable_frame_times_survive_a_file_and_resample_onto_a_grid(tmp_path, suffix):
    times_s = np.concatenate([[0], np.cumsum(np.tile([1 / 60, 1 / 20], 10))])  # 21 frames
    x = 100 * times_s  # a joint moving at 100 px/s
    xy = np.zeros((21, 17, 2))
    xy[..., 0] = x[:, None]
    seq = SkeletonSequence.from_joint_arrays(xy, np.full((21, 17), 0.9), COCO17_JOINTS, 30.0,
                                             frame_index=np.arange(5, 26)
                                             ).replace(timestamps_s=times_s)
    assert seq.variable_rate
    back = load_keypoints(seq.save(tmp_path / f"s{suffix}"))
    np.testing.assert_allclose(back.time_s, times_s, atol=1e-6)
    regular = back.uniform()
    assert not regular.variable_rate and np.ptp(np.diff(regular.time_s)) < 1e-9
    np.testing.assert_allclose(regular.joint_xy("left_hip")[:, 0], 100 * regular.time_s,
                               atol=1e-2)  # positions follow real time
    nearest = np.abs(regular.time_s[:, None] - times_s[None]).argmin(axis=1)
    assert (regular.frame_index == np.arange(5, 26)[nearest]).all()  # the source's numbers



def _with_world(n_frames: int = 6) -> SkeletonSequence:
    rng = np.random.default_rng(3)
    world = rng.uniform(-1, 1, (n_frames, 17, 3))
    world[2, 9] = np.nan
    return SkeletonSequence.from_joint_arrays(rng.uniform(0, 500, (n_frames, 17, 2)),
                                              np.full((n_frames, 17), 0.7), COCO17_JOINTS, 25.0,
                                              image_size=(640, 480), world_xyz=world)


@pytest.mark.parametrize("suffix", [".json", ".csv"])
def test_3d_joints_survive_our_files_and_keypoint_files_work_without_them(tmp_path, suffix):
    seq = _with_world()
    left_hip, right_hip = (seq.joint_names.index(n) for n in ("left_hip", "right_hip"))
    np.testing.assert_allclose(seq.world_xyz[:, seq.joint_names.index("pelvis")],
                               (seq.world_xyz[:, left_hip] + seq.world_xyz[:, right_hip]) / 2)
    back = load_keypoints(seq.save(tmp_path / f"s{suffix}"))
    np.testing.assert_allclose(back.world_xyz, seq.world_xyz, atol=1e-3)
    assert np.isnan(back.world_xyz[2, seq.joint_names.index(COCO17_JOINTS[9])]).all()
    plain = load_keypoints(seq.replace(world_xyz=None).save(tmp_path / f"p{suffix}"))
    assert plain.world_xyz is None


def test_3d_joints_follow_slicing_mirroring_and_swap_repair():
    from tennis_coach.kinematics import mirror

    seq = _with_world()
    np.testing.assert_array_equal(seq.slice_frames(1, 4).world_xyz, seq.world_xyz[1:4])
    mirrored = mirror(seq)
    left, right = (seq.joint_names.index(n) for n in ("left_wrist", "right_wrist"))
    np.testing.assert_allclose(mirrored.world_xyz[:, left],
                               seq.world_xyz[:, right] * np.array([-1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="world_xyz must have shape"):
        seq.replace(world_xyz=np.zeros((2, 3, 3)))
    far = seq.world_xyz.copy()
    far[0, 0] = 1e6
    assert np.isnan(seq.replace(world_xyz=far).world_xyz[0, 0]).all()


@pytest.mark.parametrize("content, suffix", [
    ("{not json", ".json"),
    ('{"hello": 1}', ".json"),
    ('[{"image_id": "0.jpg", "keypoints": [1, 2]}]', ".json"),
    ("a,b\n1,2\n", ".csv"),
    ("", ".csv"),
    ("x", ".txt"),
])
def test_malformed_keypoint_files_raise_input_error(tmp_path, content, suffix):
    path = tmp_path / f"bad{suffix}"
    path.write_text(content)
    with pytest.raises(InputError) as info:
        load_keypoints(path)
    assert str(path) in str(info.value)


def test_shared_readers(shared_data):
    alpha = load_keypoints(shared_data / "serves" / "federer_2.alphapose.json")
    assert alpha.n_frames == 62 and alpha.detected().all()
    mp = load_keypoints(shared_data / "rallies" / "demo_forehand_pipeline.json",
                        image_size=(852, 480))
    assert mp.n_frames == 647 and mp.detected().mean() > 0.95
    shot = next((shared_data / "keypoints_movenet" / "nadal" / "shots").glob("forehand_*.csv"))
    movenet = load_keypoints(shot)
    assert movenet.n_frames == 30 and movenet.detected().all()
