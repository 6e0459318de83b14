"""Bad and awkward input: one clear error line and exit code 2, or a correct result."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import tennis_coach

from conftest import run_cli, write_video
from tennis_coach.errors import InputError
from tennis_coach.commands.pose import run_pose_command
from tennis_coach.pipeline import extract_skeleton, PoseOptions
from tennis_coach.pose import load_keypoints
from tennis_coach.pose.skeleton import COCO17_JOINTS
from tennis_coach.synth import StrokeParams, render_background, render_stroke, write_clip

pytest.importorskip("mediapipe")


def assert_one_line_error(result, path: Path, words: str) -> None:
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert str(path) in lines[0] and words in lines[0] and "Traceback" not in result.stderr


@pytest.fixture(scope="module")
def clip_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("clips")


@pytest.fixture(scope="module")
def good_clip(clip_dir) -> dict:
    return write_clip(render_stroke(StrokeParams(duration_s=1.0)), clip_dir / "good")


def test_missing_file(tmp_path):
    path = tmp_path / "nope.mp4"
    # in a new interpreter, as a user's shell runs it (the other cases run in this process)
    assert_one_line_error(run_cli("pose", str(path), "-o", str(tmp_path / "o"), fresh=True), path,
                          "not found")


def test_directory(tmp_path):
    assert_one_line_error(run_cli("pose", str(tmp_path), "-o", str(tmp_path / "o")), tmp_path,
                          "directory")


def test_text_file_named_mp4(tmp_path):
    path = tmp_path / "notes.mp4"
    path.write_text("this is not a video\n" * 50)
    assert_one_line_error(run_cli("pose", str(path), "-o", str(tmp_path / "o")), path, "video")


def test_truncated_video(tmp_path, good_clip):
    data = good_clip["video"].read_bytes()
    path = tmp_path / "cut.mp4"
    path.write_bytes(data[: len(data) // 3])
    assert_one_line_error(run_cli("pose", str(path), "-o", str(tmp_path / "o")), path, "video")


def test_truncated_faststart_video(tmp_path):
    """moov atom first: OpenCV opens the cut file and decodes its first frames only."""
    av = pytest.importorskip("av")
    frames = render_stroke(StrokeParams(duration_s=2.0, size=(320, 240))).frames
    path = tmp_path / "faststart.mp4"
    with av.open(str(path), "w", options={"movflags": "faststart"}) as container:
        stream = container.add_stream("mpeg4", rate=30)
        stream.width, stream.height, stream.pix_fmt = 320, 240, "yuv420p"
        for image in frames:
            container.mux(stream.encode(av.VideoFrame.from_ndarray(image, format="bgr24")))
        container.mux(stream.encode())
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    assert_one_line_error(run_cli("pose", str(path), "-o", str(tmp_path / "o")), path,
                          "truncated")


def test_corrupt_video(tmp_path, good_clip):
    data = bytearray(good_clip["video"].read_bytes())
    rng = np.random.default_rng(0)
    data[1000:] = rng.integers(0, 256, len(data) - 1000, dtype=np.uint8).tobytes()
    path = tmp_path / "noise.mp4"
    path.write_bytes(bytes(data))
    assert_one_line_error(run_cli("pose", str(path), "-o", str(tmp_path / "o")), path, "video")


def test_zero_frame_video(tmp_path):
    import cv2

    path = tmp_path / "empty.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30, (64, 64))
    writer.release()
    assert_one_line_error(run_cli("pose", str(path), "-o", str(tmp_path / "o")), path, "")


def test_no_person_in_view(tmp_path):
    court = render_background((320, 240), seed=3)
    path = write_video(tmp_path / "court.mp4", [court] * 12)
    assert_one_line_error(run_cli("pose", str(path), "-o", str(tmp_path / "o")), path,
                          "no person")


def test_malformed_keypoint_file(tmp_path):
    path = tmp_path / "kp.json"
    path.write_text(json.dumps({"landmarks_data": [{"frame": 1, "landmarks": [{"x": "a"}]}]}))
    assert_one_line_error(run_cli("pose", str(path), "-o", str(tmp_path / "o")), path,
                          "MediaPipe")


def test_bad_config(tmp_path, good_clip):
    config = tmp_path / "c.toml"
    config.write_text("[pose]\nno_such_key = 1\n")
    assert_one_line_error(run_cli("pose", str(good_clip["video"]), "-o", str(tmp_path / "o"),
                                  "--config", str(config)), config, "no_such_key")


def _keypoint_error_pct(run, truth, joints=("nose", "left_shoulder", "right_shoulder",
                                            "left_hip", "right_hip")) -> float:
    idx = [truth.joint_names.index(j) for j in joints]
    d = np.linalg.norm(run.skeleton.xy[:, idx] - truth.xy[: run.n_frames, idx], axis=2)
    return float(np.nanmedian(d) / truth.torso_length() * 100)


@pytest.mark.parametrize("size, duration_s", [((360, 640), 1.0), ((3840, 2160), 0.34)],
                         ids=["portrait", "4k-downscaled-and-mapped-back"])
def test_unusual_frame_sizes(clip_dir, size, duration_s):
    clip = render_stroke(StrokeParams(duration_s=duration_s, size=size))
    paths = write_clip(clip, clip_dir / f"size{size[0]}x{size[1]}")
    run = extract_skeleton(paths["video"])
    assert run.skeleton.image_size == size
    assert run.detection_rate > 0.9
    assert _keypoint_error_pct(run, clip.truth) < 8  # in the clip's own pixels


def test_three_frame_clip(tmp_path):
    clip = render_stroke(StrokeParams(duration_s=0.1))
    assert len(clip.frames) == 3
    paths = write_clip(clip, tmp_path / "tiny")
    summary = run_pose_command(paths["video"], tmp_path / "out", PoseOptions(), progress=False)
    assert summary["frames"] == 3 and summary["frames_with_skeleton"] >= 2
    assert "not low-pass filtered" in summary["cleaning_summary"]
    assert Path(summary["files"]["angles_csv"]).exists()


TOO_SHORT = "1 frame: too short to hold a stroke (at least 9 frames at 30 fps)"


@pytest.fixture(scope="module")
def one_frame_video(clip_dir) -> Path:
    """A still of a player: the first frame of a rendered forehand, as a video."""
    frames = render_stroke(StrokeParams(duration_s=0.1, size=(320, 240))).frames
    return write_video(clip_dir / "one_frame.mp4", list(frames[:1]))


def test_one_frame_video_analyzes_to_no_stroke_with_the_reason(tmp_path, one_frame_video):
    result = run_cli("analyze", str(one_frame_video), "-o", str(tmp_path / "out"))
    assert result.returncode == 0, result.stderr
    assert result.stderr.strip() == f"tennis-coach: warning: {one_frame_video}: {TOO_SHORT}"
    saved = json.loads((tmp_path / "out" / "one_frame.analysis.json").read_text())
    assert saved["strokes"] == [] and saved["no_stroke_reason"] == TOO_SHORT


def test_one_detection_coco_json_analyzes_to_no_stroke_with_the_reason(tmp_path, good_clip):
    truth = load_keypoints(good_clip["truth"])
    keypoints = [float(v) for name in COCO17_JOINTS for v in (*truth.joint_xy(name)[0], 0.9)]
    path = tmp_path / "alphapose.json"
    path.write_text(json.dumps([{"image_id": "000000.jpg", "keypoints": keypoints}]))
    result = run_cli("analyze", str(path), "-o", str(tmp_path / "out"), "--no-correction")
    assert result.returncode == 0, result.stderr
    assert result.stderr.strip() == f"tennis-coach: warning: {path}: {TOO_SHORT}"


def test_one_frame_pose_writes_keypoints_and_angles_but_no_curves(tmp_path, one_frame_video):
    summary = run_pose_command(one_frame_video, tmp_path / "out", PoseOptions(), progress=False)
    assert "too short for angular velocities and the angle plot" in summary["warning"]
    assert "angles_png" not in summary["files"] and not list((tmp_path / "out").glob("*.png"))
    angles = pd.read_csv(summary["files"]["angles_csv"])
    assert len(angles) == 1 and angles["right_elbow_deg"].notna().all()
    assert angles["right_elbow_deg_per_s"].isna().all()  # unknown, not 0 deg/s


def test_roster_row_of_a_too_short_clip_carries_the_reason(tmp_path, good_clip, capsys):
    """The worker's record of the clip (its warning kept there, not printed), then its
    clips.csv row (no Dask cluster to start)."""
    from tennis_coach.evaluation.roster import load_roster
    from tennis_coach.evaluation.synthetic import write_roster
    from tennis_coach.evaluation.tables import clips_table
    from tennis_coach.evaluation.tasks import BatchOptions, ClipTask
    from tennis_coach.evaluation.worker import analyze_clip

    load_keypoints(good_clip["truth"]).slice_frames(0, 1).save(tmp_path / "still.json")
    roster = load_roster(write_roster(tmp_path / "roster.csv", [
        {"student": "ann", "clip": "still.json", "session": "after"}]))
    task = ClipTask("key", str(roster.entries[0].clip), BatchOptions(), None, None, None, None)
    record = analyze_clip(task)
    assert record["warnings"] == [f"{task.clip}: {TOO_SHORT}"] and not capsys.readouterr().err
    row = clips_table(roster, [record], [None]).iloc[0]
    assert (row.status, row.strokes, row.not_scored) == ("ok", 0, TOO_SHORT)
    assert row.warnings == f"{task.clip}: {TOO_SHORT}"  # the warning analyze would print


def _write_vfr(frames: np.ndarray, path: Path) -> np.ndarray:
    """Mux rendered frames with 20 and 60 fps spacings alternating; returns the times (s)."""
    av = pytest.importorskip("av")
    steps_s = np.where(np.arange(len(frames)) % 2, 1 / 20, 1 / 60)
    times_s = np.concatenate([[0], np.cumsum(steps_s)[:-1]])
    with av.open(str(path), "w") as container:
        stream = container.add_stream("mpeg4", rate=60)
        stream.width, stream.height = frames.shape[2], frames.shape[1]
        stream.pix_fmt = "yuv420p"
        stream.time_base = Fraction(1, 1000)
        for frame_bgr, t in zip(frames, times_s):
            frame = av.VideoFrame.from_ndarray(frame_bgr, format="bgr24")
            frame.pts = int(round(t * 1000))
            frame.time_base = stream.time_base
            container.mux(stream.encode(frame))
        container.mux(stream.encode())
    return times_s


def test_variable_frame_rate_clip_keeps_decoded_frames_and_times(tmp_path):
    clip = render_stroke(StrokeParams(duration_s=2.0))
    times_s = _write_vfr(clip.frames, tmp_path / "vfr.mkv")
    n = len(clip.frames)
    run = extract_skeleton(tmp_path / "vfr.mkv")
    assert run.variable_frame_rate
    assert run.skeleton.n_frames == n and (run.skeleton.frame_index == np.arange(n)).all()
    assert np.allclose(run.skeleton.time_s, times_s, atol=2e-3)  # the container's times
    summary = run_pose_command(tmp_path / "vfr.mkv", tmp_path / "out", PoseOptions(),
                               progress=False)
    angles = pd.read_csv(summary["files"]["angles_csv"])
    assert len(angles) == n and (angles["frame"] == np.arange(n)).all()
    assert np.allclose(angles["time_s"], times_s, atol=2e-3)
    saved = load_keypoints(summary["files"]["keypoints_json"])
    assert saved.variable_rate and np.allclose(saved.time_s, times_s, atol=2e-3)
    # the same frames with regular times: the stroke's frame numbers are the same frames
    # (contacts at the wrist's speed peak: the contact model reads real time, which differs);
    # the clip's skeleton is analyzed from the pose command's keypoint file, which keeps its times
    regular = write_clip(clip, tmp_path / "regular")["video"]
    vfr_keypoints = summary["files"]["keypoints_json"]
    found = [tennis_coach.analyze(p, correction=None, contact_model=False).strokes
             for p in (regular, vfr_keypoints)]
    assert len(found[0]) == len(found[1]) == 1
    assert abs(found[0][0].contact_frame - found[1][0].contact_frame) <= 2
    assert found[1][0].contact_s == pytest.approx(times_s[found[1][0].contact_frame], abs=0.04)
    slowed = tennis_coach.analyze(vfr_keypoints, correction=None, slow_motion=2,
                                  contact_model=False).strokes
    assert [s.contact_frame for s in slowed] == [found[1][0].contact_frame]  # same frames
    assert slowed[0].contact_s == pytest.approx(found[1][0].contact_s / 2, abs=0.02)  # real time


def test_keypoints_with_nans_and_missing_joints(tmp_path, good_clip):
    truth = load_keypoints(good_clip["truth"])
    points = truth.points.copy()
    names = truth.joint_names
    points[10:13, names.index("right_wrist"), :2] = np.nan  # short gap: filled
    points[:, names.index("left_heel")] = [np.nan, np.nan, 0]  # a joint the source lacks
    points[5:25, names.index("left_knee"), :2] = np.nan  # long gap: reported
    path = truth.replace(points=points).save(tmp_path / "holes.json")
    summary = run_pose_command(path, tmp_path / "out", PoseOptions(), progress=False)
    assert summary["frames_with_skeleton"] == truth.n_frames
    cleaned = load_keypoints(summary["files"]["keypoints_json"])
    assert np.isfinite(cleaned.joint_xy("right_wrist")).all()
    gaps = summary["cleaning"]["long_gaps"]
    assert ["left_knee", 5, 25] in [list(g) for g in gaps]
    assert not any(g[0] == "left_heel" for g in gaps)


def test_input_error_names_the_file(tmp_path):
    with pytest.raises(InputError) as info:
        extract_skeleton(tmp_path / "absent.mp4")
    assert "absent.mp4" in str(info.value)
