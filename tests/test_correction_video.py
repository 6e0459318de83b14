"""The correction video: every frame kept, the target posture drawn on the advised limb only
inside the stroke windows, and the angle of the ghost equal to the target."""

from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np
import pytest

from tennis_coach.analysis import analyze
from tennis_coach.cli import main
from tennis_coach.correction.chains import body_side
from tennis_coach.correction.warping import GRID_S
from tennis_coach.kinematics import joint_angles
from tennis_coach.report.annotated_video import (GHOST_LIMBS, TEXT_BOX_BGR, draw_correction_frame,
                                                 draw_skeleton, ghost_pose, stroke_overlays,
                                                 target_limb_xy, write_correction_video)
from tennis_coach.synth import StrokeParams, render_stroke, write_clip

# the joint at the end of each limb kind a ghost moves
DISTAL = {"hip": "ankle", "knee": "ankle", "shoulder": "wrist", "elbow": "wrist"}
MARGIN_PX = 10  # line width and anti-aliasing around a drawn joint


@pytest.fixture(scope="module", params=["right", "left"])
def analysed(request, tmp_path_factory):
    """(clip paths, analysis of the truth skeleton) of a rendered stroke of each handedness."""
    folder = tmp_path_factory.mktemp(f"video_{request.param}")
    paths = write_clip(render_stroke(StrokeParams(handedness=request.param)), folder / "fh")
    result = analyze(paths["truth"], handedness=request.param)
    assert result.strokes and result.strokes[0].correction.scored
    return paths, result


def frames_of(path) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(path))
    frames = []
    while (read := capture.read())[0]:
        frames.append(read[1])
    capture.release()
    return frames


def advised_on(result, channel: str):
    """`result` whose first stroke has one advice item, on `channel`."""
    stroke = result.strokes[0]
    assessment = stroke.correction.assessment
    advice = [replace(assessment.advice[0], channel=channel, kind="angle")]
    correction = replace(stroke.correction, assessment=replace(assessment, advice=advice))
    return replace(result, strokes=[replace(stroke, correction=correction)])


def image_joint(channel: str, handedness: str, joint: str | None = None) -> str:
    """The image joint of a channel (or another joint of its limb), named independently of the
    module under test: through the player's own name of the channel."""
    side, kind = body_side(channel, handedness).split(" ")
    return f"{side}_{joint or kind}"


def test_video_keeps_every_frame_and_draws_the_ghost_only_in_windows(analysed, tmp_path):
    paths, result = analysed
    out = write_correction_video(paths["video"], result, tmp_path / "fh.annotated.mp4")
    source, written = frames_of(paths["video"]), frames_of(out)
    assert len(written) == len(source) == result.n_frames
    assert written[0].shape == source[0].shape
    overlay = stroke_overlays(result)[0]
    magenta = [int(((f[..., 0] > 200) & (f[..., 1] < 90) & (f[..., 2] > 200)).sum())
               for f in written]
    inside = range(overlay.first_frame, overlay.last_frame + 1)
    assert all(m == 0 for k, m in enumerate(magenta) if k not in inside)
    assert np.mean([m > 50 for k, m in enumerate(magenta) if k in inside]) > 0.8


@pytest.mark.parametrize("channel", list(GHOST_LIMBS))
def test_ghost_is_drawn_on_the_advised_limb_inside_the_window_only(analysed, channel):
    _, result = analysed
    result = advised_on(result, channel)
    skeleton, handedness = result.skeleton, result.handedness
    pivot = skeleton.joint_xy(image_joint(channel, handedness))
    distal = skeleton.joint_xy(image_joint(channel, handedness, DISTAL[channel.split("_")[-1]]))
    reach_px = np.nanmax(np.linalg.norm(distal - pivot, axis=1)) + MARGIN_PX
    stroke, overlays = result.strokes[0], stroke_overlays(result)
    from_contact = skeleton.frame_index - stroke.contact_frame
    window = (from_contact >= GRID_S[0] * result.fps) & (from_contact <= GRID_S[-1] * result.fps)
    drawn = []
    for row, frame in enumerate(skeleton.frame_index):
        plain = np.full((480, 640, 3), 128, np.uint8)
        draw_skeleton(plain, skeleton.xy[row], skeleton.joint_names, handedness)
        full = np.full_like(plain, 128)
        draw_correction_frame(full, result, int(frame), overlays)
        changed = (full != plain).any(axis=2)
        if not window[row]:
            assert not changed.any(), f"frame {frame} is outside the stroke window"
            continue
        box = (full == TEXT_BOX_BGR).all(axis=2)
        assert box.any(), "no caption box"
        ys, xs = np.nonzero(box)
        changed[ys.min():ys.max() + 1, xs.min():xs.max() + 1] = False
        ys, xs = np.nonzero(changed)
        far = np.hypot(xs - pivot[row, 0], ys - pivot[row, 1]) > reach_px
        assert not far.any(), f"frame {frame}: drawn away from the {channel} ghost"
        drawn.append(len(xs))
    assert np.mean(np.array(drawn) > 20) > 0.8


@pytest.mark.parametrize("target_deg", [10.0, 45.0, 100.0])
@pytest.mark.parametrize("channel", list(GHOST_LIMBS))
def test_ghost_angle_is_the_target_on_the_students_segments(analysed, channel, target_deg):
    _, result = analysed
    skeleton, handedness = result.skeleton, result.handedness
    row = result.strokes[0].contact_frame
    xy = skeleton.xy[row]
    limb = target_limb_xy(xy, skeleton.joint_names, channel, handedness, target_deg)
    kind = channel.split("_")[-1]
    pivot = image_joint(channel, handedness)
    moved = {"hip": ("knee", "ankle"), "knee": ("ankle",), "shoulder": ("elbow", "wrist"),
             "elbow": ("wrist",)}[kind]
    names = [pivot] + [image_joint(channel, handedness, joint) for joint in moved]
    index = [skeleton.joint_names.index(name) for name in names]
    ghost = xy.copy()
    ghost[index] = limb
    np.testing.assert_allclose(limb[0], xy[index[0]])
    np.testing.assert_allclose(np.linalg.norm(np.diff(limb, axis=0), axis=1),
                               np.linalg.norm(np.diff(xy[index], axis=0), axis=1), rtol=1e-9)
    angles = angle_columns(skeleton, row, ghost)
    assert angles[column_of(channel, handedness)] == pytest.approx(target_deg, abs=1e-6)
    unmoved = [j for j in range(len(skeleton.joint_names)) if j not in index[1:]]
    np.testing.assert_array_equal(ghost[unmoved], xy[unmoved])


def angle_columns(skeleton, row: int, xy: np.ndarray):
    """The kinematics angles of frame `row` of `skeleton` with its joints moved to `xy`."""
    points = skeleton.points[row:row + 1].copy()
    points[0, :, :2] = xy
    return joint_angles(skeleton.replace(points=points, frame_index=[0])).iloc[0]


def column_of(channel: str, handedness: str) -> str:
    return f"{body_side(channel, handedness).replace(' ', '_')}_deg"


@pytest.mark.parametrize("chain", [("shoulder", "elbow"), ("right_hip", "right_knee"),
                                   ("left_hip", "left_knee")])
def test_ghost_of_a_whole_chain_has_every_target(analysed, chain):
    _, result = analysed
    skeleton, handedness = result.skeleton, result.handedness
    row = result.strokes[0].contact_frame
    targets = dict(zip(chain, (35.0, 70.0)))
    ghost, limbs = ghost_pose(skeleton.xy[row], skeleton.joint_names, handedness, targets)
    assert len(limbs) == 2
    angles = angle_columns(skeleton, row, ghost)
    for channel, target_deg in targets.items():
        assert angles[column_of(channel, handedness)] == pytest.approx(target_deg, abs=1e-6)


def test_video_of_a_keypoint_file_is_refused(analysed, tmp_path, capsys):
    paths, _ = analysed
    assert main(["analyze", str(paths["truth"]), "-o", str(tmp_path), "--video"]) == 2
    assert "--video needs a video input" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_analyze_video_option_writes_the_annotated_clip(analysed, tmp_path):
    pytest.importorskip("mediapipe")
    paths, result = analysed
    if result.handedness == "left":
        pytest.skip("one end-to-end run is enough")
    assert main(["analyze", str(paths["video"]), "-o", str(tmp_path), "--video", "--report",
                 "--quiet"]) == 0
    assert len(frames_of(tmp_path / "fh.annotated.mp4")) == result.n_frames
    assert (tmp_path / "fh.report.html").stat().st_size > 0
