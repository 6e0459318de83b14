"""The whole video-to-angles pipeline on rendered clips whose truth is known."""

from __future__ import annotations

import json
import subprocess
import sys
import threading

import cv2
import numpy as np
import pandas as pd
import pytest

from conftest import run_cli
from tennis_coach.foreground import RegionGrower, mask_iou
from tennis_coach.pipeline import PRIME_FRAMES, CropTracker, PoseOptions, extract_skeleton
from tennis_coach.pose import load_keypoints
from tennis_coach.synth import StrokeParams, render_stroke, write_clip
from tennis_coach.video import Frame, prefetch, probe

pytest.importorskip("mediapipe")
BODY = ("nose", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist",
        "right_wrist", "left_hip", "right_hip")


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    clip = render_stroke(StrokeParams())
    paths = write_clip(clip, tmp_path_factory.mktemp("synth") / "forehand")
    return clip, paths


@pytest.fixture(scope="module")
def pose_run(rendered):
    return extract_skeleton(rendered[1]["video"], PoseOptions())


def test_keypoints_match_the_rendered_truth(rendered, pose_run):
    clip, _ = rendered
    idx = [clip.truth.joint_names.index(j) for j in BODY]
    error_px = np.linalg.norm(pose_run.skeleton.xy[:, idx] - clip.truth.xy[:, idx], axis=2)
    assert pose_run.detection_rate > 0.95
    assert np.nanmedian(error_px) / clip.truth.torso_length() < 0.06
    assert pose_run.used_crop.mean() > 0.9


def test_player_box_contains_the_figure(rendered, pose_run):
    clip, _ = rendered
    boxes = pose_run.boxes_px[2:]
    truth = clip.truth.xy[2:, [clip.truth.joint_names.index(j) for j in BODY]]
    inside = ((truth[..., 0] >= boxes[:, None, 0]) & (truth[..., 0] <= boxes[:, None, 2]) &
              (truth[..., 1] >= boxes[:, None, 1]) & (truth[..., 1] <= boxes[:, None, 3]))
    assert inside.mean() > 0.95


def test_region_growing_runs_on_every_nth_frame_and_the_crop_follows_the_skeleton(rendered,
                                                                                   pose_run):
    every = PoseOptions().foreground_every
    assert every > 1 and len(pose_run.foreground_ms) == -(-pose_run.n_frames // every)
    tracker = CropTracker((640, 480), 0.3, 96)
    crop = tracker.update((300, 100, 400, 400))  # the foreground's box
    assert tracker.update((320, 200, 380, 300), resize=False) == crop  # the skeleton's, inside
    assert tracker.update((320, 200, 380, 300)) != crop  # a foreground box that small re-crops
    moved = tracker.update((500, 100, 600, 400), resize=False)
    assert moved[0] <= 500 and moved[2] >= 600  # the player left the crop: it follows


def test_a_pose_whose_hips_lie_outside_its_crop_is_not_the_players():
    """On a crop showing part of the player, BlazePose can return a whole body around it, far
    larger than the crop (strokes7 b_slice12: hips 150 px above a 190 px crop)."""
    from tennis_coach.pipeline import hips_in_crop
    from tennis_coach.pose.skeleton import BLAZEPOSE_LANDMARKS

    hips = [BLAZEPOSE_LANDMARKS.index("left_hip"), BLAZEPOSE_LANDMARKS.index("right_hip")]
    landmarks = np.zeros((33, 3))
    landmarks[hips, :2] = [[450, 300], [470, 300]]
    crop = (380, 212, 570, 401)
    assert hips_in_crop(landmarks, crop)
    landmarks[hips, 1] = 109  # the pelvis in the stands
    assert not hips_in_crop(landmarks, crop)
    landmarks[hips, 1] = 212 - 20  # just past the edge: the player moving out of it
    assert hips_in_crop(landmarks, crop)


def test_a_pose_found_only_on_the_whole_frame_is_not_counted_as_the_crops(rendered,
                                                                          monkeypatch):
    import tennis_coach.pipeline
    from tennis_coach.pose.mediapipe_backend import BlazePose

    class NothingInCrops(BlazePose):
        def process(self, image, crop=None):
            return None if crop is not None else super().process(image)

    monkeypatch.setattr(tennis_coach.pipeline, "pose_model", lambda conf: NothingInCrops(conf))
    run = extract_skeleton(rendered[1]["video"], PoseOptions(end_frame=20))
    assert run.detection_rate > 0.9 and not run.used_crop.any()


def test_region_growing_mask_matches_the_true_mask(rendered):
    clip, _ = rendered
    grower = RegionGrower()
    grower.prime(list(clip.frames[:PRIME_FRAMES]))
    ious = []
    for image, truth_xy, true_mask in zip(clip.frames, clip.truth.xy, clip.masks):
        joints = {n: truth_xy[j] for j, n in enumerate(clip.truth.joint_names)}
        h, w = true_mask.shape
        ious.append(mask_iou(grower.process(image, joints).full_mask(w, h), true_mask))
    assert np.median(ious) > 0.6


def test_angles_follow_the_drawn_trajectories(rendered, tmp_path):
    clip, paths = rendered
    result = run_cli("pose", str(paths["video"]), "-o", str(tmp_path), "--quiet")
    assert result.returncode == 0, result.stderr
    angles = pd.read_csv(tmp_path / "forehand.angles.csv")
    assert len(angles) == len(clip.frames)
    for column, bound_deg in (("right_elbow_deg", 8), ("right_shoulder_deg", 8),
                              ("right_knee_deg", 8), ("trunk_inclination_deg", 5)):
        error = np.abs(angles[column] - clip.angles[column])
        assert np.nanmedian(error) < bound_deg, column


def test_pose_command_writes_every_output(rendered, tmp_path):
    _, paths = rendered
    result = run_cli("pose", str(paths["video"]), "-o", str(tmp_path), "--video",
                     "--start", "5", "--end", "45", "--cutoff-hz", "4", "--right-handed")
    assert result.returncode == 0, result.stderr
    stem = tmp_path / "forehand"
    summary = json.loads((tmp_path / "forehand.summary.json").read_text())
    assert summary["frames"] == 40 and summary["handedness"] == "right"
    keypoints = pd.read_csv(f"{stem}.keypoints.csv")
    assert list(keypoints["frame"]) == list(range(5, 45))
    assert {"nose_x", "nose_y", "nose_conf", "time_s"} <= set(keypoints.columns)
    assert load_keypoints(f"{stem}.keypoints.json").n_frames == 40
    angles = pd.read_csv(f"{stem}.angles.csv")
    assert {"right_elbow_deg", "right_elbow_deg_per_s", "time_s"} <= set(angles.columns)
    image = cv2.imread(f"{stem}.angles.png")
    assert image is not None and image.shape[0] > 300
    video = probe(f"{stem}.annotated.mp4")
    assert video.n_frames == 40 and (video.width, video.height) == (640, 480)
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary file left behind


FORK_CHECK = """
import json, sys
from tennis_coach import analysis
from tennis_coach.errors import InputError
video, court = sys.argv[1], sys.argv[2]
assert analysis._can_fork(video)
forked = analysis.analyze(video).to_dict()
analysis.FORK_POSE = False
assert not analysis._can_fork(video)
assert analysis.analyze(video).to_dict() == forked
analysis.FORK_POSE = True
try:
    analysis.analyze(court)
except InputError as error:
    print(json.dumps({"strokes": len(forked["strokes"]), "error": str(error)}))
"""


def test_pose_in_a_forked_process_gives_the_same_analysis_and_errors(rendered, tmp_path):
    """`analyze` runs a video's pose in a forked process while it loads the models: the same
    result as in one process, and the child's InputError reaches the caller. (A fresh
    interpreter: forking is only used where no other thread runs.)"""
    court = tmp_path / "court.mp4"
    writer = cv2.VideoWriter(str(court), cv2.VideoWriter_fourcc(*"mp4v"), 30, (160, 120))
    for _ in range(10):
        writer.write(np.full((120, 160, 3), 90, np.uint8))
    writer.release()
    done = subprocess.run([sys.executable, "-c", FORK_CHECK, str(rendered[1]["video"]),
                           str(court)], capture_output=True, text=True, check=True)
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["strokes"] >= 1 and out["error"].endswith("no person detected in any frame")


def test_demo_command(tmp_path):
    """`tennis-coach demo`: the stiff-knee forehand scores below the good one, and its first
    advice, on the terminal and in its analysis JSON, is to bend the knee."""
    result = run_cli("demo", "-o", str(tmp_path))
    assert result.returncode == 0, result.stderr
    assert "knees kept straight" in result.stdout and "bend it more" in result.stdout
    good, faulty = (json.loads((tmp_path / f"{name}.analysis.json").read_text())
                    ["strokes"][0]["correction"] for name in ("good_forehand",
                                                              "stiff_knees_forehand"))
    assert good["score"] > faulty["score"]
    first = faulty["advice"][0]
    assert "knee" in first["joint"] and "bend it more" in first["message"]


def test_prefetch_keeps_order_and_reraises():
    def frames():
        for i in range(20):
            yield Frame(i, i / 30, np.zeros((2, 2, 3), np.uint8))
        raise ValueError("cut")

    seen = []
    with pytest.raises(ValueError, match="cut"):
        for frame in prefetch(frames(), depth=3):
            seen.append(frame.index)
    assert seen == list(range(20))
    assert not [t for t in threading.enumerate() if t.name == "frame-reader" and t.is_alive()]


def test_slow_motion_factor_scales_time_and_velocity(rendered, tmp_path):
    _, paths = rendered
    # the same filter relative to the frame rate (6 Hz at 30 fps, 24 Hz at 4 x 30 fps): the same
    # samples in both runs
    normal = run_cli("pose", str(paths["truth"]), "-o", str(tmp_path / "a"), "--quiet",
                     "--cutoff-hz", "6")
    slow = run_cli("pose", str(paths["truth"]), "-o", str(tmp_path / "b"), "--quiet",
                   "--cutoff-hz", "24", "--slow-motion", "4")
    assert normal.returncode == 0 and slow.returncode == 0, slow.stderr
    a = pd.read_csv(tmp_path / "a" / "forehand.truth.angles.csv")
    b = pd.read_csv(tmp_path / "b" / "forehand.truth.angles.csv")
    np.testing.assert_allclose(b["time_s"], a["time_s"] / 4, atol=1e-3)
    np.testing.assert_allclose(b["right_elbow_deg_per_s"], 4 * a["right_elbow_deg_per_s"],
                               rtol=1e-3, atol=0.5)
    bad = run_cli("pose", str(paths["truth"]), "-o", str(tmp_path / "c"), "--slow-motion", "0")
    assert bad.returncode == 2 and "--slow-motion" in bad.stderr
