"""Rendered clips: MediaPipe sees the figure, masks, angles and mirroring are exact, files load."""

from __future__ import annotations

import cv2
import numpy as np
import pandas as pd
import pytest

from tennis_coach.kinematics import joint_angles, mirror
from tennis_coach.pose import load_keypoints
from tennis_coach.pose.skeleton import BLAZEPOSE_LANDMARKS, JOINT_INDEX
from tennis_coach.synth import StrokeParams, SynthClip, render_stroke, write_clip

# Joint groups whose median MediaPipe error (in true torso lengths) must stay below the bound.
POSE_BOUNDS = {
    "nose": (("nose",), 0.05),
    "shoulders": (("left_shoulder", "right_shoulder"), 0.05),
    "elbows": (("left_elbow", "right_elbow"), 0.05),
    "wrists": (("left_wrist", "right_wrist"), 0.05),
    "hips": (("left_hip", "right_hip"), 0.05),
    "knees": (("left_knee", "right_knee"), 0.10),
    "ankles": (("left_ankle", "right_ankle"), 0.10),
}


@pytest.fixture(scope="module")
def clip() -> SynthClip:
    return render_stroke(StrokeParams())


@pytest.fixture(scope="module")
def left_clip() -> SynthClip:
    return render_stroke(StrokeParams(handedness="left"))


def mediapipe_landmarks(clip: SynthClip) -> np.ndarray:
    """(T, 33, 2) BlazePose landmarks in pixels, NaN where nobody was detected."""
    mp = pytest.importorskip("mediapipe")
    width, height = clip.truth.image_size
    found = np.full((clip.truth.n_frames, len(BLAZEPOSE_LANDMARKS), 2), np.nan)
    with mp.solutions.pose.Pose(static_image_mode=False, model_complexity=1) as pose:
        for t, frame in enumerate(clip.frames):
            result = pose.process(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
            if result.pose_landmarks:
                found[t] = [(m.x * width, m.y * height) for m in result.pose_landmarks.landmark]
    return found


def test_mediapipe_finds_the_figure_where_the_truth_is(clip: SynthClip) -> None:
    found = mediapipe_landmarks(clip)
    detected = np.isfinite(found[:, 0, 0])
    assert detected.mean() >= 0.9
    torso = clip.truth.torso_length()
    for group, (joints, bound) in POSE_BOUNDS.items():
        errors = np.concatenate([
            np.linalg.norm(found[detected, BLAZEPOSE_LANDMARKS.index(name)]
                           - clip.truth.xy[detected, JOINT_INDEX[name]], axis=1)
            for name in joints])
        median = np.median(errors) / torso
        assert median < bound, f"{group}: median error {median:.3f} torso lengths"


@pytest.mark.parametrize("handedness", ["right", "left"])
def test_mask_is_exactly_the_drawn_figure(handedness: str, clip: SynthClip,
                                          left_clip: SynthClip) -> None:
    rendered = clip if handedness == "right" else left_clip
    changed = (rendered.frames != rendered.background).any(axis=-1)
    assert not (changed & ~rendered.masks).any()  # outside the mask the frame is the background
    iou = (changed & rendered.masks).sum() / (changed | rendered.masks).sum()
    assert iou > 0.995  # the rest are anti-aliased edge pixels too faint to change a level
    area = rendered.masks.sum(axis=(1, 2)) / rendered.masks[0].size
    assert (area > 0.03).all() and (area < 0.2).all()


def test_angles_are_joint_angles_of_the_truth_and_follow_the_parameters(clip: SynthClip) -> None:
    measured = joint_angles(clip.truth)
    pd.testing.assert_frame_equal(clip.angles[measured.columns], measured)
    a = clip.angles
    np.testing.assert_allclose(a["right_elbow_deg"], a["param_hitting_elbow_deg"].abs(), atol=0.5)
    np.testing.assert_allclose(a["left_elbow_deg"], a["param_other_elbow_deg"].abs(), atol=0.5)
    np.testing.assert_allclose(a["right_shoulder_deg"], a["param_hitting_shoulder_deg"].abs(),
                               atol=0.5)
    for side in ("right", "left"):
        np.testing.assert_allclose(a[f"{side}_knee_deg"], a["param_knee_deg"], atol=0.5)
    np.testing.assert_allclose(a["trunk_inclination_deg"], a["param_trunk_lean_deg"], atol=0.5)
    assert a["right_elbow_deg"].max() > 90 and a["right_elbow_deg"].min() < 10  # a real swing


def test_amplitude_scalings(clip: SynthClip) -> None:
    short = dict(duration_s=1.0, racket=False)
    still = render_stroke(StrokeParams(swing_scale=0.0, knee_scale=0.0, **short)).angles
    np.testing.assert_allclose(still["right_elbow_deg"], 80.0, atol=1e-6)  # the ready pose
    np.testing.assert_allclose(still["right_knee_deg"], 0.0, atol=1e-6)
    deep = render_stroke(StrokeParams(knee_scale=1.5, **short)).angles
    np.testing.assert_allclose(deep["right_knee_deg"], 1.5 * clip.angles["right_knee_deg"][:30])


def test_left_handed_clip_mirrors_the_right_handed_one(clip: SynthClip,
                                                       left_clip: SynthClip) -> None:
    np.testing.assert_allclose(left_clip.truth.points, mirror(clip.truth).points, atol=1e-6)
    assert np.array_equal(left_clip.masks, clip.masks[:, :, ::-1])
    a = left_clip.angles
    np.testing.assert_allclose(a["left_elbow_deg"], a["param_hitting_elbow_deg"].abs(), atol=0.5)
    np.testing.assert_allclose(a["trunk_inclination_deg"], -a["param_trunk_lean_deg"], atol=0.5)
    # Off centre, a left-hander at `position` mirrors a right-hander at the mirrored position.
    short = dict(duration_s=0.3, racket=False)
    lefty = render_stroke(StrokeParams(position=(0.4, 0.5), handedness="left", **short))
    righty = render_stroke(StrokeParams(position=(0.6, 0.5), **short))
    np.testing.assert_allclose(lefty.truth.points, mirror(righty.truth).points, atol=1e-6)
    assert abs(np.nanmean(lefty.truth.joint_xy("pelvis")[:, 0]) - 0.4 * 640) < 1e-6


def test_portrait_frame() -> None:
    portrait = render_stroke(StrokeParams(duration_s=0.2, size=(480, 640)))
    assert portrait.frames.shape == (6, 640, 480, 3) and portrait.masks.shape == (6, 640, 480)
    assert portrait.truth.image_size == (480, 640)
    assert portrait.truth.torso_length() == pytest.approx(0.288 * 0.7 * 640, rel=1e-6)


def test_parameters_are_checked() -> None:
    with pytest.raises(ValueError):
        StrokeParams(handedness="both")
    with pytest.raises(ValueError):
        StrokeParams(figure_height=0.0)
    with pytest.raises(ValueError):
        StrokeParams(swing_scale=2.0)


def test_written_clip_loads_back(clip: SynthClip, tmp_path) -> None:
    paths = write_clip(clip, tmp_path / "clips" / "forehand.mp4")
    assert {p.name for p in paths.values()} == {
        "forehand.mp4", "forehand.truth.json", "forehand.mask.npz", "forehand.angles.csv"}
    assert sorted(p.name for p in (tmp_path / "clips").iterdir()) == sorted(
        p.name for p in paths.values())  # no temporary files left behind
    video = cv2.VideoCapture(str(paths["video"]))
    try:
        assert video.isOpened()
        assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == clip.truth.n_frames
        assert video.get(cv2.CAP_PROP_FPS) == pytest.approx(30.0)
        assert (int(video.get(cv2.CAP_PROP_FRAME_WIDTH)),
                int(video.get(cv2.CAP_PROP_FRAME_HEIGHT))) == (640, 480)
        ok, first = video.read()
        assert ok and np.abs(first.astype(int) - clip.frames[0]).mean() < 8  # lossy codec
    finally:
        video.release()
    truth = load_keypoints(paths["truth"])
    assert truth.image_size == (640, 480) and truth.fps == 30.0
    np.testing.assert_allclose(truth.points, clip.truth.points, atol=1e-3)
    with np.load(paths["mask"]) as masks:
        assert np.array_equal(masks["mask"], clip.masks)
    angles = pd.read_csv(paths["angles"])
    assert list(angles.columns) == list(clip.angles.columns)
    np.testing.assert_allclose(angles.to_numpy(), clip.angles.to_numpy(), rtol=1e-5, atol=1e-4)
