"""Stroke features: invariances a user relies on (mirror, size, position, camera side, source)."""

from __future__ import annotations

import numpy as np
import pytest

from tennis_coach.features import (
    contact_frame, facing_sign, feature_names, mirror_pair, prepare,
    stroke_channels, stroke_features)
from tennis_coach.kinematics import mirror
from tennis_coach.pose.sequence import SkeletonSequence
from conftest import STANDING_BODY as BODY
from tennis_coach.pose.skeleton import BODY12_JOINTS, COCO17_JOINTS

FPS = 30.0
CONTACT_S = 1.0


def stroke(side: str = "forehand", facing: float = 1.0, torso_px: float = 100.0,
           origin_px: tuple[float, float] = (400.0, 300.0), duration_s: float = 2.0,
           joints: tuple[str, ...] = COCO17_JOINTS) -> SkeletonSequence:
    """A right-hander's swing: the right arm sweeps across the body, fastest at CONTACT_S.

    forehand: from the player's right side to the left; backhand: the other way. `facing` +1 =
    filmed from behind (the player's right on the image's right), -1 = from the front.
    """
    t = np.arange(int(duration_s * FPS)) / FPS
    progress = 1 / (1 + np.exp(-(t - CONTACT_S) / 0.08))  # sigmoid: peak speed at contact
    sweep = np.pi * (0.15 + 0.7 * progress)  # arm angle from the player's right to the left
    if side == "backhand":
        sweep = np.pi - sweep
    shoulder = np.array(BODY["right_shoulder"])
    arm = np.stack([np.cos(sweep), 0.3 * np.sin(sweep) - 0.2], axis=1)
    uv = {name: np.tile(BODY[name], (len(t), 1)) for name in BODY}
    uv["right_elbow"] = shoulder + 0.45 * arm
    uv["right_wrist"] = shoulder + 0.9 * arm
    xy = np.stack([uv[name] for name in joints], axis=1) * torso_px
    xy[..., 0] = origin_px[0] + facing * xy[..., 0]
    xy[..., 1] = origin_px[1] - xy[..., 1]
    return SkeletonSequence.from_joint_arrays(xy, np.ones(xy.shape[:2]), joints, FPS,
                                              image_size=(852, 480))


def test_vector_length_matches_names():
    assert stroke_features(stroke(), "right").shape == (len(feature_names()),)


def test_mirrored_left_hander_gives_the_right_handers_features():
    right_handed = stroke()
    left_handed = mirror(right_handed)  # the same swing by a left-handed player
    np.testing.assert_allclose(stroke_features(left_handed, "left"),
                               stroke_features(right_handed, "right"), atol=1e-4)


def test_mirror_pair_is_the_same_set_for_a_stroke_and_its_mirror_image():
    pair = mirror_pair(stroke())
    np.testing.assert_allclose(mirror_pair(mirror(stroke()))[::-1], pair, atol=1e-4)


def test_invariant_to_player_size_and_position_in_the_frame():
    small = stroke(torso_px=60.0, origin_px=(200.0, 250.0))
    large = stroke(torso_px=140.0, origin_px=(500.0, 320.0))
    np.testing.assert_allclose(stroke_features(small, "right"), stroke_features(large, "right"),
                               atol=1e-4)


def test_front_and_back_views_of_a_stroke_give_the_same_features():
    behind, front = stroke(facing=1.0), stroke(facing=-1.0)
    assert (facing_sign(prepare(behind, "right")), facing_sign(prepare(front, "right"))) == (1, -1)
    np.testing.assert_allclose(stroke_features(front, "right"),
                               stroke_features(behind, "right"), atol=1e-4)


def test_forehand_from_behind_differs_from_backhand_from_the_front():
    """Alike in raw image x (the wrist moves the same way across the image), not in features."""
    forehand_behind, backhand_front = stroke("forehand", 1.0), stroke("backhand", -1.0)
    raw_fh = forehand_behind.joint_xy("right_wrist")[:, 0]
    raw_bh = backhand_front.joint_xy("right_wrist")[:, 0]
    assert np.corrcoef(raw_fh, raw_bh)[0, 1] > 0.99  # same direction across the image
    a, b = stroke_features(forehand_behind, "right"), stroke_features(backhand_front, "right")
    c = stroke_features(stroke("forehand", -1.0), "right")
    assert np.linalg.norm(a - b) > 10 * max(np.linalg.norm(a - c), 1e-6)


def test_contact_is_the_peak_of_the_hitting_wrist_speed():
    assert abs(contact_frame(prepare(stroke(), "right")) - CONTACT_S * FPS) <= 1


def test_same_function_works_for_movenet_and_coco_sources():
    """MoveNet has 13 joints (no eyes, ears); COCO has 17; both give finite, equal features."""
    movenet = stroke(joints=("nose",) + BODY12_JOINTS)
    coco = stroke(joints=COCO17_JOINTS)
    a, b = stroke_features(movenet, "right"), stroke_features(coco, "right")
    assert np.isfinite(a).all()
    np.testing.assert_allclose(a, b, atol=1e-4)


def test_short_clip_and_missing_joints_still_give_a_full_vector():
    short = stroke(duration_s=0.4)
    points = short.points.copy()
    points[:, short.joint_names.index("left_ankle")] = [np.nan, np.nan, 0.0]
    vector = stroke_features(short.replace(points=points), "right")
    assert vector.shape == (len(feature_names()),) and np.isfinite(vector).all()


@pytest.mark.parametrize("factor", [2.0, 4.0])
def test_windows_are_in_seconds_whatever_the_frame_rate(factor):
    """The same stroke sampled `factor` times more often (a high-speed or slow-motion clip at
    its real-time rate) gives the same time-normalised channels."""
    real = stroke()
    t = np.arange(int(real.n_frames * factor)) / factor
    frames = np.arange(real.n_frames)
    points = np.stack([np.interp(t, frames, real.points[:, j, k])
                       for j in range(real.points.shape[1]) for k in range(3)], axis=1)
    dense = real.replace(points=points.reshape(len(t), -1, 3), frame_index=None,
                         fps=FPS * factor)
    expected = stroke_channels(real, "right")
    got = stroke_channels(dense, "right")
    np.testing.assert_allclose(got.to_numpy(), expected.to_numpy(), rtol=0.1, atol=0.05)


def with_world(sequence: SkeletonSequence, yaw_deg: float = 0.0) -> SkeletonSequence:
    """The sequence with 3D joints: its body-frame positions in metres, the arm swinging
    forward in depth, seen by a camera turned `yaw_deg` about the vertical."""
    xy = (sequence.xy - sequence.xy[:, [sequence.joint_names.index("pelvis")]]) / 200.0
    depth = 0.3 * (xy[..., :1] - xy[:, [sequence.joint_names.index("right_shoulder")], :1])
    world = np.concatenate([xy, depth], axis=2)  # x right, y down, z away from the camera
    yaw = np.radians(yaw_deg)
    turn = np.array([[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]])
    return sequence.replace(world_xyz=world @ turn.T)


def test_3d_channels_do_not_depend_on_where_the_camera_stands():
    from tennis_coach.features import FeatureConfig

    config = FeatureConfig(world=True)
    first_3d = len(feature_names())  # the 3D values follow the 2D ones
    front = stroke_features(with_world(stroke()), "right", config=config)
    assert front.shape == (len(feature_names(config)),)
    turned = stroke_features(with_world(stroke(), 50.0), "right", config=config)
    np.testing.assert_allclose(turned[first_3d:], front[first_3d:], atol=1e-6)
    left_handed = stroke_features(mirror(with_world(stroke())), "left", config=config)
    np.testing.assert_allclose(left_handed[first_3d:], front[first_3d:], atol=1e-6)


def test_3d_channels_without_3d_joints_are_one_clear_error():
    from tennis_coach.errors import InputError
    from tennis_coach.features import FeatureConfig

    with pytest.raises(InputError, match="3D world landmarks"):
        stroke_features(stroke().replace(source="shot.csv"), "right",
                        config=FeatureConfig(world=True))
