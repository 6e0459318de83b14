"""Players filmed from afar (issue 23): the person followed, the upscaled crop, the dropped
screen-recording frames, and a rendered scene of a small player among two people standing still."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from tennis_coach.datasets import pose_cache_path
from tennis_coach.overlays import OverlayConfig, OverlayScanner, paused_runs
from tennis_coach.pipeline import PoseOptions, extract_skeleton
from tennis_coach.pose.player_search import SearchConfig, UpscaledCrop, follow_player
from tennis_coach.small_player import looks_small
from tennis_coach.synth import StrokeParams, render_stroke
from tennis_coach.synth_figure import render_background

SCENE_SIZE = (848, 480)  # width, height of the wide view
PLAYER_PX = 95  # the near player's standing height in it


def _paste(frame: np.ndarray, figure: np.ndarray, mask: np.ndarray, scale: float,
           feet_xy: tuple[float, float], feet_in_figure_y: float) -> tuple[int, int]:
    """Paste the rendered frame `figure` (its mask as alpha) downscaled by `scale`, its
    centre column and the row `feet_in_figure_y` at `feet_xy`; the pasted top-left corner."""
    small = cv2.resize(figure, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    alpha = cv2.resize(mask.astype(np.float32), (small.shape[1], small.shape[0]),
                       interpolation=cv2.INTER_AREA)[..., None]
    h, w = small.shape[:2]
    x0, y0 = int(feet_xy[0] - w / 2), int(feet_xy[1] - feet_in_figure_y * scale)
    region = frame[y0:y0 + h, x0:x0 + w].astype(np.float32)
    frame[y0:y0 + h, x0:x0 + w] = (alpha * small + (1 - alpha) * region).astype(np.uint8)
    return x0, y0


@pytest.fixture(scope="module")
def far_scene(tmp_path_factory) -> tuple[Path, np.ndarray]:
    """A rendered forehand, the player 95 px tall at the bottom of a wide view, with two rendered
    people standing still (one as tall, one half as tall); the clip and the player's true hips
    (T, 2) px."""
    params = StrokeParams(duration_s=1.2, size=(640, 480), figure_height=0.7)
    stroke = render_stroke(params)
    still = render_stroke(replace(params, swing_scale=0.0, knee_scale=0.0, racket=False,
                                  duration_s=0.1, seed=3))
    scale = PLAYER_PX / (params.figure_height * params.size[1])
    feet_y = params.size[1] * (params.position[1] + params.figure_height / 2)  # in the render
    background = render_background(SCENE_SIZE, seed=1)
    width, height = SCENE_SIZE
    frames, hips = [], []
    hip_joints = [stroke.truth.joint_names.index(n) for n in ("left_hip", "right_hip")]
    for image, mask, xy in zip(stroke.frames, stroke.masks, stroke.truth.xy):
        frame = background.copy()
        _paste(frame, still.frames[0], still.masks[0], scale, (0.15 * width, 0.75 * height),
               feet_y)
        _paste(frame, still.frames[0], still.masks[0], scale / 2, (0.8 * width, 0.3 * height),
               feet_y)
        x0, y0 = _paste(frame, image, mask, scale, (0.5 * width, 0.95 * height), feet_y)
        frames.append(frame)
        hips.append(xy[hip_joints].mean(axis=0) * scale + (x0, y0))
    path = tmp_path_factory.mktemp("far") / "far_scene.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), params.fps,
                             SCENE_SIZE)
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path, np.array(hips)


def test_a_small_player_among_people_standing_still_is_found_and_followed(far_scene):
    path, hips_true = far_scene
    run = extract_skeleton(path)
    detected = run.skeleton.detected()
    assert detected.mean() >= 0.95, f"skeleton in {detected.mean():.0%} of the frames"
    found = run.skeleton.xy[:, [run.skeleton.joint_names.index(n)
                                for n in ("left_hip", "right_hip")]].mean(axis=1)
    error_px = np.linalg.norm(found - hips_true, axis=1)
    on_player = detected & (error_px < 0.2 * PLAYER_PX)
    assert on_player.mean() >= 0.95, f"on the moving player in {on_player.mean():.0%}"
    assert run.player.startswith("the near player")


def _blob(x: float, y_feet: float, height: float) -> list[float]:
    return [x - height / 5, y_feet - height, x + height / 5, y_feet, height * height / 3]


def test_the_track_is_the_person_who_moves_on_the_chosen_half_and_stays_when_lost():
    heat = np.zeros((100, 160), np.float32)
    heat[70:95, 76:84] = 40  # where the near player moved all clip long
    heat[60:85, 20:50] = 2  # someone who walked past
    heat[18:30, 97:103] = 5  # the far player
    blobs = []
    for k in range(30):
        near = _blob(80 + 0.2 * k, 95, 25)
        passer = _blob(20 + k, 85, 25)
        far = _blob(100, 30, 12)
        blobs.append(np.array([far, passer] + ([near] if k % 10 else [])))  # lost every 10th
    usable = np.ones(30, bool)
    track = follow_player(blobs, heat, usable, "near", 2.0)
    centre_x = (track.boxes_px[:, 0] + track.boxes_px[:, 2]) / 4  # back to work pixels
    assert np.allclose(centre_x, 80 + 0.2 * np.arange(30), atol=0.3)
    assert track.seen.sum() == 27 and not track.seen[::10].any()
    far = follow_player(blobs, heat, usable, "far", 2.0)
    assert np.allclose((far.boxes_px[:, 1] + far.boxes_px[:, 3]) / 4, 24)


def test_the_upscaled_crop_brings_the_player_to_256_px_and_maps_joints_back():
    crop = UpscaledCrop((848, 384), height_px=90.0)
    assert crop.update((400.0, 250.0, 440.0, 340.0)) == crop.update((402.0, 252.0, 442.0, 342.0))
    assert crop.upscale == pytest.approx(SearchConfig().target_body_px / 90.0)
    image = crop.image(np.zeros((384, 848, 3), np.uint8))
    assert image.shape[0] == round((crop.crop[3] - crop.crop[1]) * crop.upscale)
    point = np.array([[image.shape[1] / 2, image.shape[0] / 2, 0.9]])
    x0, y0, x1, y1 = crop.crop
    assert np.allclose(crop.to_frame(point)[0], [(x0 + x1) / 2, (y0 + y1) / 2, 0.9], atol=1)


def test_dimmed_and_paused_frames_are_dropped_and_single_repeats_are_not():
    rng = np.random.default_rng(0)
    frames = [rng.integers(60, 200, (96, 160, 3), dtype=np.uint8) for _ in range(40)]
    frames[5] = frames[4].copy()  # one repeat, as a 25 fps source stored at 50 fps
    frames[20:32] = [(frames[19] * 0.4).astype(np.uint8)] * 12  # paused and dimmed
    frames[34:] = [frames[33]] * 6  # paused, not dimmed (6 repeats: too short for a pause)
    scanner = OverlayScanner(OverlayConfig(paused_s=0.3))  # at 25 fps: 7.5 frames
    for k, frame in enumerate(frames):
        scanner.add(frame, k / 25)
    scan = scanner.result()
    assert np.flatnonzero(scan.dimmed).tolist() == list(range(20, 32))
    assert not scan.dropped[:20].any() and not scan.dropped[32:].any()
    assert "12 of 40 frames dropped" in scan.warning()
    repeated = np.array([0, 1, 1, 1, 0, 0, 1], bool)
    assert np.flatnonzero(paused_runs(repeated, np.arange(7.0), 3.0)).tolist() == [0, 1, 2, 3]
    assert not paused_runs(repeated, np.arange(7.0), 3.5).any()


def test_only_a_small_or_rare_skeleton_looks_small():
    tall = np.zeros((10, 33, 3))
    tall[..., 1] = np.linspace(100, 400, 33)
    tall[..., 2] = 1.0
    assert not looks_small(tall)
    assert looks_small(tall * [1, 0.3, 1])
    rare = tall.copy()
    rare[:6, :, 2] = 0.0
    assert looks_small(rare)


def test_the_player_option_keeps_the_cache_key_of_the_defaults(tmp_path):
    clip = tmp_path / "clip.mp4"
    clip.write_bytes(b"not a video, only bytes to hash")
    default = pose_cache_path(clip, tmp_path)
    assert pose_cache_path(clip, tmp_path, PoseOptions(player="auto")) == default
    assert pose_cache_path(clip, tmp_path, PoseOptions(player="near")) != default
