"""The slow-motion factor from the ball's fall (tennis_coach.ball, tennis_coach.slow_motion), on
clips drawn here: a yellow ball in free flight over a textured court, at known factors."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from tennis_coach.ball import BALL_DIAMETER_M
from tennis_coach.slow_motion import GRAVITY_M_S2, estimate_slow_motion

from conftest import run_cli

FPS = 30.0
SIZE = (640, 480)
BALL_PX = 12


def _background(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """A blue-green court texture (no yellow), smooth enough to compress well."""
    noise = cv2.GaussianBlur(rng.uniform(0, 255, (*shape, 3)).astype(np.float32), (0, 0), 4)
    base = np.array([120, 110, 40], np.float32)  # BGR: teal
    return np.clip(base + 0.6 * (noise - 128), 0, 255).astype(np.uint8)


def flight_clip(path, factor: float, *, n_frames: int = 80, repeat_every: int = 0,
                pan_px_per_frame: float = 0.0, companion: bool = False, seed: int = 0) -> None:
    """A ball thrown up and falling back, as a camera `factor` times slowed would show it;
    optionally every `repeat_every`-th frame shown twice, the camera panning, and a second
    ball moving with the first (balls carried together)."""
    rng = np.random.default_rng(seed)
    width, height = SIZE
    court = _background(rng, (height, width * 2))
    px_per_m = BALL_PX / BALL_DIAMETER_M
    steps = n_frames if not repeat_every else n_frames - n_frames // repeat_every
    t = np.arange(steps) / (FPS * factor)  # real time of each distinct frame
    flight_s = t[-1]
    vy = GRAVITY_M_S2 * flight_s / 2  # up and back down over the clip
    x = 120 + 300 * t / flight_s
    y = 400 - px_per_m * (vy * t - GRAVITY_M_S2 * t ** 2 / 2)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), FPS, SIZE)
    shown = 0
    for k in range(steps):
        copies = 2 if repeat_every and (k + 1) % (repeat_every - 1) == 0 else 1
        for _ in range(copies):
            pan = int(round(pan_px_per_frame * k))
            frame = np.ascontiguousarray(court[:, pan:pan + width])
            for dx in ((0, 3 * BALL_PX) if companion else (0,)):
                cv2.circle(frame, (int(round(x[k])) + dx, int(round(y[k]))), BALL_PX // 2,
                           (60, 230, 230), -1, cv2.LINE_AA)  # optic yellow (BGR)
            writer.write(frame)
            shown += 1
    writer.release()


@pytest.mark.parametrize("factor", [2.0, 4.0, 8.0])
def test_a_slowed_flight_gives_its_factor(tmp_path, factor):
    clip = tmp_path / "flight.mp4"
    flight_clip(clip, factor, n_frames=int(40 * factor ** 0.5))
    estimate = estimate_slow_motion(clip)
    assert estimate.measured and estimate.slowed
    assert estimate.factor == pytest.approx(factor, rel=0.15)


def test_a_real_speed_flight_reads_as_real_time(tmp_path):
    clip = tmp_path / "flight.mp4"
    flight_clip(clip, 1.0, n_frames=22)
    estimate = estimate_slow_motion(clip)
    assert estimate.measured and not estimate.slowed and estimate.factor == 1.0
    assert estimate.flights[0].factor == pytest.approx(1.0, rel=0.2)


def test_repeated_frames_count_in_the_factor(tmp_path):
    """A 4x clip with every fifth frame shown twice plays 5x slower than real time."""
    clip = tmp_path / "flight.mp4"
    flight_clip(clip, 4.0, n_frames=100, repeat_every=5)
    assert estimate_slow_motion(clip).factor == pytest.approx(5.0, rel=0.15)


def test_a_panning_camera_does_not_change_the_factor(tmp_path):
    clip = tmp_path / "flight.mp4"
    flight_clip(clip, 4.0, n_frames=80, pan_px_per_frame=3.0)
    assert estimate_slow_motion(clip).factor == pytest.approx(4.0, rel=0.15)


def test_balls_that_move_together_are_not_a_flight(tmp_path):
    """Two balls side by side on the same path (carried in a hand or a basket): not in flight."""
    clip = tmp_path / "carried.mp4"
    flight_clip(clip, 4.0, n_frames=80, companion=True)
    estimate = estimate_slow_motion(clip)
    assert not estimate.measured and estimate.factor == 1.0


def test_no_ball_means_no_measure(tmp_path):
    clip = tmp_path / "court.mp4"
    court = _background(np.random.default_rng(1), SIZE[::-1])
    writer = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"mp4v"), FPS, SIZE)
    for k in range(40):
        frame = court.copy()
        cv2.circle(frame, (300, 200), 6, (60, 230, 230), -1)  # a ball lying still
        writer.write(frame)
    writer.release()
    estimate = estimate_slow_motion(clip)
    assert not estimate.measured and estimate.factor == 1.0 and estimate.flights == ()


def test_auto_needs_a_video(tmp_path):
    from test_contact import labelled

    clip = tmp_path / "clip.json"
    labelled(1, seed=6)[0][0].save(clip)
    done = run_cli("analyze", str(clip), "-o", str(tmp_path / "out"), "--slow-motion", "auto")
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert "--slow-motion auto needs a video" in done.stderr


def test_slow_motion_value_must_be_a_number_or_auto(tmp_path):
    done = run_cli("analyze", "clip.mp4", "-o", str(tmp_path), "--slow-motion", "fast")
    assert done.returncode == 2 and "expected a number or auto, got 'fast'" in done.stderr


def test_rally_serve_factor_through_the_command(shared_data, tmp_path):
    """demo_serve (slow motion about 8x by the README, panning and zooming, with repeated
    frames): `--slow-motion auto` measures it within a factor 1.5 and finds the one serve."""
    done = run_cli("analyze", str(shared_data / "rallies" / "demo_serve.mp4"), "-o",
                   str(tmp_path), "--slow-motion", "auto", "--no-correction")
    assert done.returncode == 0, done.stderr
    result = json.loads((tmp_path / "demo_serve.analysis.json").read_text())
    assert 8 / 1.5 <= result["slow_motion"] <= 8 * 1.5
    assert result["slow_motion_estimate"]["applied"] is True
    assert [s["label"] for s in result["strokes"]] == ["serve"]
    assert "from the ball's fall" in done.stdout


def test_rally_forehand_factor_and_contact(shared_data):
    """The first forehand of demo_forehand (about 4x; frames 60-200): `slow_motion="auto"`
    measures the factor within 1.5, and the contact lands near the frame seen by eye (132)."""
    import tennis_coach
    from tennis_coach.pipeline import PoseOptions

    result = tennis_coach.analyze(shared_data / "rallies" / "demo_forehand.mp4",
                                  slow_motion="auto", correction=None,
                                  pose_options=PoseOptions(start_frame=60, end_frame=200))
    assert 4 / 1.5 <= result.slow_motion <= 4 * 1.5
    assert [abs(s.contact_frame - 132) <= 8 for s in result.strokes] == [True]


def test_pose_auto_on_a_clip_without_a_ball_assumes_real_time(tmp_path):
    """`pose --slow-motion auto`: the summary says no flight was measured; a keypoint file is
    refused in one line."""
    from tennis_coach.synth import StrokeParams, render_stroke, write_clip

    clip = write_clip(render_stroke(StrokeParams(duration_s=1.0, size=(320, 240))),
                      tmp_path / "stroke.mp4")["video"]
    done = run_cli("pose", str(clip), "-o", str(tmp_path / "out"), "--slow-motion", "auto")
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "out" / "stroke.summary.json").read_text())
    assert summary["slow_motion_estimate"] == {"factor": 1.0, "measured": False, "flights": []}
    assert "no ball flight to measure: real time assumed" in done.stdout
    keypoints = tmp_path / "out" / "stroke.keypoints.json"
    refused = run_cli("pose", str(keypoints), "-o", str(tmp_path / "again"), "--slow-motion",
                      "auto")
    assert refused.returncode == 2 and "--slow-motion auto needs a video" in refused.stderr


def test_a_long_clip_is_measured_on_a_sample_of_its_frames(tmp_path, monkeypatch):
    """A lesson-long clip: the ball is looked for in 4 windows spread over it, not in every
    frame, and the factor is still the clip's."""
    from tennis_coach import ball, slow_motion

    one = tmp_path / "flight.mp4"
    flight_clip(one, 4.0, n_frames=80)
    capture = cv2.VideoCapture(str(one))
    frames = [image for ok, image in iter(capture.read, (False, None)) if ok]
    capture.release()
    long = tmp_path / "lesson.mp4"
    writer = cv2.VideoWriter(str(long), cv2.VideoWriter_fourcc(*"mp4v"), FPS, SIZE)
    for _ in range(12):  # 960 frames, a flight every 80
        for image in frames:
            writer.write(image)
    writer.release()
    windows = ball.sample_windows(0, 960, 680)
    assert windows == [(35, 205), (275, 445), (515, 685), (755, 925)]
    read = []
    find = ball.find_balls
    monkeypatch.setattr(ball, "find_balls", lambda frames, *rest: find(
        (read.append(f.index) or f for f in frames), *rest))
    estimate = slow_motion.factor_from_balls(ball.find_balls_in_clip(long, sample_frames=680))
    assert sorted(read) == [k for a, b in windows for k in range(a, b)]
    assert estimate.measured and estimate.factor == pytest.approx(4.0, rel=0.15)
