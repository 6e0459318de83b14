"""Region growing on synthetic images with a known object."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tennis_coach.foreground import (
    ForegroundConfig,
    RegionGrower,
    body_seed_points,
    grow_region,
    mask_iou,
)

W, H = 640, 360
SKIN, SHIRT, SHORTS = (140, 170, 220), (200, 60, 40), (30, 30, 30)


def court(seed: int = 0, pan_px: int = 0) -> np.ndarray:
    """A green court with white lines, a textured fence, and sensor noise; `pan_px` shifts the
    view as a panning camera would."""
    rng = np.random.default_rng(seed)
    image = np.full((H, W + 200, 3), (70, 140, 60), np.uint8)  # green hard court (BGR)
    fence = np.random.default_rng(7).integers(0, 256, (8, (W + 200) // 20, 3)).astype(np.uint8)
    image[:70] = cv2.resize(fence, (W + 200, 70), interpolation=cv2.INTER_NEAREST)
    cv2.line(image, (0, 300), (W + 200, 300), (255, 255, 255), 4)
    for x in range(0, W + 200, 160):
        cv2.line(image, (x, 70), (x + 60, H), (255, 255, 255), 3)
    image = image[:, pan_px:pan_px + W]
    return np.clip(image + rng.normal(0, 4, image.shape), 0, 255).astype(np.uint8)


def figure(dx: float) -> dict[str, np.ndarray]:
    """Joint positions (pixels) of a standing figure shifted right by dx."""
    base = {"nose": (300, 80), "left_shoulder": (325, 110), "right_shoulder": (275, 110),
            "left_elbow": (345, 160), "right_elbow": (255, 160), "left_wrist": (350, 205),
            "right_wrist": (250, 205), "left_hip": (315, 200), "right_hip": (285, 200),
            "left_knee": (320, 260), "right_knee": (280, 260), "left_ankle": (322, 320),
            "right_ankle": (278, 320)}
    return {k: np.array(v, float) + [dx, 0] for k, v in base.items()}


def draw(image: np.ndarray, joints: dict[str, np.ndarray]) -> np.ndarray:
    """Draw the figure; returns its true mask."""
    mask = np.zeros(image.shape[:2], np.uint8)
    p = {k: tuple(v.astype(int)) for k, v in joints.items()}
    for canvas, colour in ((image, None), (mask, 1)):
        def c(rgb):
            return colour if colour is not None else rgb
        for a, b in (("left_hip", "left_knee"), ("left_knee", "left_ankle"),
                     ("right_hip", "right_knee"), ("right_knee", "right_ankle"),
                     ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
                     ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist")):
            cv2.line(canvas, p[a], p[b], c(SKIN), 14)
        torso = np.array([p["left_shoulder"], p["right_shoulder"], p["right_hip"], p["left_hip"]])
        cv2.fillConvexPoly(canvas, torso, c(SHIRT))
        shorts = np.array([p["left_hip"], p["right_hip"], (p["right_hip"][0], p["right_hip"][1] + 30),
                           (p["left_hip"][0], p["left_hip"][1] + 30)])
        cv2.fillConvexPoly(canvas, shorts, c(SHORTS))
        cv2.circle(canvas, p["nose"], 18, c(SKIN), -1)
    return mask.astype(bool)


def test_grow_region_stays_inside_a_uniform_object():
    lab = np.zeros((50, 50, 3), np.float32)
    lab[10:30, 15:35] = (150, 100, 100)
    lab[:, :, 0] += np.random.default_rng(0).normal(0, 1, (50, 50))
    region = grow_region(lab, np.array([[20, 20]]), tolerance=10)
    expected = np.zeros((50, 50), bool)
    expected[10:30, 15:35] = True
    assert mask_iou(region, expected) == 1.0
    blocked = np.ones((50, 50), bool)
    blocked[:, 25:] = False
    assert grow_region(lab, np.array([[20, 20]]), 10, allowed=blocked)[:, 25:].sum() == 0


def test_seed_points_lie_inside_the_body():
    joints = figure(0)
    image = court()
    truth = draw(image, joints)
    seeds = body_seed_points(joints).round().astype(int)
    assert len(seeds) >= 30
    assert truth[seeds[:, 1], seeds[:, 0]].mean() > 0.95


@pytest.mark.parametrize("static_background", [True, False], ids=["static", "panning"])
def test_region_growing_finds_the_player(static_background):
    grower = RegionGrower(ForegroundConfig())
    background = court()
    grower.prime([background] * 5 if static_background else [])
    ious, precisions, boxes_ok = [], [], []
    previous = None
    for k in range(30):
        joints = figure(4.0 * k)
        image = court(seed=k, pan_px=0 if static_background else 5 * k)
        truth = draw(image, joints)
        result = grower.process(image, previous)
        previous = joints
        if k < 2:
            continue
        mask = result.full_mask(W, H)
        ious.append(mask_iou(mask, truth))
        near_truth = cv2.dilate(truth.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
        precisions.append((mask & near_truth).sum() / mask.sum())
        x0, y0, x1, y1 = result.box
        ys, xs = np.nonzero(truth)
        boxes_ok.append(x0 <= xs.min() + 8 and x1 >= xs.max() - 8 and y0 <= ys.min() + 8
                        and y1 >= ys.max() - 8)
    # colour alone loses the blurred edges of thin limbs at work resolution (4 px per pixel)
    assert np.median(ious) > (0.75 if static_background else 0.6)
    assert np.median(precisions) > 0.9  # no leak into the court
    assert np.mean(boxes_ok) > 0.9


def test_start_without_skeleton_uses_motion():
    grower = RegionGrower()
    background = court()
    grower.prime([background] * 5)
    image = background.copy()
    truth = draw(image, figure(0))
    result = grower.process(image)  # no skeleton yet: seeds from the background difference
    assert result.used_background
    assert mask_iou(result.full_mask(W, H), truth) > 0.6


def test_empty_scene_gives_no_box():
    grower = RegionGrower()
    background = court()
    grower.prime([background] * 5)
    assert grower.process(background).box is None
