"""Integration on the real clips in ../shared/data (skipped when the folder is absent)."""

from __future__ import annotations

import numpy as np
import pytest

from tennis_coach.foreground import RegionGrower, mask_iou
from tennis_coach.pipeline import PRIME_FRAMES, PoseOptions, extract_skeleton, landmark_joints
from tennis_coach.pose import load_keypoints
from tennis_coach.pose.skeleton import BODY12_JOINTS
from tennis_coach.video import iter_frames

pytest.importorskip("mediapipe")


def test_detects_the_player_on_a_strokes7_clip(shared_data):
    run = extract_skeleton(shared_data / "strokes7" / "serve" / "serve3.mp4")
    assert run.n_frames == 60 and run.detection_rate > 0.95
    assert run.skeleton.image_size == (852, 480)
    # BlazePose's 3D world landmarks come along: metres from the hips, a torso of 0.4-0.7 m
    world = run.skeleton.world_xyz
    assert world.shape == run.skeleton.points.shape
    neck, pelvis = (run.skeleton.joint_names.index(n) for n in ("neck", "pelvis"))
    assert 0.4 < np.nanmedian(np.linalg.norm(world[:, neck] - world[:, pelvis], axis=1)) < 0.7
    assert np.nanmax(np.abs(world[:, pelvis])) < 0.05


def test_agrees_with_the_shipped_mediapipe_keypoints(shared_data):
    clip = shared_data / "rallies" / "demo_forehand.mp4"
    ours = extract_skeleton(clip, PoseOptions(end_frame=90)).skeleton
    theirs = load_keypoints(shared_data / "rallies" / "demo_forehand_pipeline.json",
                            image_size=(852, 480)).slice_frames(0, 90)
    idx = [ours.joint_names.index(j) for j in BODY12_JOINTS]
    distance = np.linalg.norm(ours.xy[:, idx] - theirs.xy[:, idx], axis=2)
    assert np.nanmedian(distance) / ours.torso_length() < 0.06


def test_mask_against_mediapipe_segmentation_on_a_static_background(shared_data):
    from tennis_coach.pose.mediapipe_backend import BlazePose

    frames = list(iter_frames(shared_data / "thetis_clips" / "test_foreopen.mp4"))
    grower = RegionGrower()
    grower.prime([f.image for f in frames[:PRIME_FRAMES]])
    ious, joints = [], None
    with BlazePose(enable_segmentation=True) as pose:
        for frame in frames:
            mask = grower.process(frame.image, joints).full_mask(640, 480)
            found = pose.process(frame.image)
            joints = landmark_joints(found.points) if found else None
            if found is not None:
                ious.append(mask_iou(mask, pose.segmentation > 0.5))
    assert np.median(ious) > 0.65
