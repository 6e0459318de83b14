"""The hand model: reads the hitting hand from the stroke, trains from a label CSV, plugs into
analyze, and behaves as a scikit-learn estimator."""

from __future__ import annotations

import json

import numpy as np
import pytest
from sklearn.base import clone
from sklearn.model_selection import cross_val_score

from conftest import STANDING_BODY as BODY
from conftest import run_cli
from tennis_coach.classify.handedness import (HandednessClassifier, HandModel, load_hand_model,
                                              read_hand_labels)
from tennis_coach.errors import InputError
from tennis_coach.features import mirror_pair
from tennis_coach.kinematics import mirror
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.pose.skeleton import COCO17_JOINTS

FPS = 30.0


def swing(rng: np.random.Generator, side: str = "forehand", two_handed: bool = False
          ) -> SkeletonSequence:
    """A right-hander's stroke with random speed, reach, timing, size, place and camera side:
    the right arm sweeps across the body (fastest at contact); the left arm stays near the body,
    or holds the racket too (`two_handed`)."""
    t = np.arange(60) / FPS
    contact_s, width_s = rng.uniform(0.8, 1.2), rng.uniform(0.05, 0.12)
    progress = 1 / (1 + np.exp(-(t - contact_s) / width_s))
    sweep = np.pi * (0.15 + rng.uniform(0.55, 0.8) * progress)
    if side == "backhand":
        sweep = np.pi - sweep
    reach = rng.uniform(0.75, 1.0)
    arm = np.stack([np.cos(sweep), 0.3 * np.sin(sweep) - 0.2], axis=1)
    uv = {name: np.tile(BODY[name], (len(t), 1)) + rng.normal(0, 0.01, (len(t), 2))
          for name in BODY}
    shoulder = np.array(BODY["right_shoulder"])
    uv["right_elbow"] = shoulder + 0.5 * reach * arm
    uv["right_wrist"] = shoulder + reach * arm
    if two_handed:
        uv["left_wrist"] = uv["right_wrist"] + np.array([-0.08, 0.05])
        uv["left_elbow"] = (np.array(BODY["left_shoulder"]) + uv["left_wrist"]) / 2
    torso_px, facing = rng.uniform(60, 140), rng.choice([-1.0, 1.0])
    xy = np.stack([uv[name] for name in COCO17_JOINTS], axis=1) * torso_px
    xy[..., 0] = rng.uniform(250, 600) + facing * xy[..., 0]
    xy[..., 1] = rng.uniform(250, 350) - xy[..., 1]
    return SkeletonSequence.from_joint_arrays(xy, np.ones(xy.shape[:2]), COCO17_JOINTS, FPS,
                                              image_size=(852, 480))


def strokes(n: int, seed: int) -> list[SkeletonSequence]:
    rng = np.random.default_rng(seed)
    return [swing(rng, side=("forehand", "backhand")[k % 2], two_handed=k % 4 == 3)
            for k in range(n)]


@pytest.fixture(scope="module")
def trained() -> HandednessClassifier:
    """Trained on right-handers only: each stroke's two views are the two classes."""
    X = np.stack([mirror_pair(seq) for seq in strokes(24, seed=1)])
    return HandednessClassifier().fit(X, ["right"] * len(X))


def test_reads_a_left_hander_though_trained_on_right_handers_only(trained):
    held_out = strokes(12, seed=2)
    right = trained.predict(np.stack([mirror_pair(seq) for seq in held_out]))
    left = trained.predict(np.stack([mirror_pair(mirror(seq)) for seq in held_out]))
    assert (right == "right").all()
    assert (left == "left").all()


def test_margin_of_a_mirrored_stroke_is_the_opposite(trained):
    seq = strokes(1, seed=3)[0]
    margin = trained.decision_function(mirror_pair(seq)[None])[0]
    mirrored = trained.decision_function(mirror_pair(mirror(seq))[None])[0]
    assert margin > 0
    assert mirrored == pytest.approx(-margin, abs=1e-6)


def test_is_a_scikit_learn_estimator():
    X = np.stack([mirror_pair(seq) for seq in strokes(12, seed=4)])
    hands = np.array(["right", "left"] * 6)
    X[hands == "left"] = X[hands == "left"][:, ::-1]  # a left-hander's pair: the views swap
    model = HandednessClassifier(C=1.0)
    assert clone(model).get_params() == {"C": 1.0, "gamma": "scale"}
    assert model.fit(X, hands) is model
    assert list(model.classes_) == ["left", "right"]
    assert cross_val_score(HandednessClassifier(), X, hands, cv=3).mean() == 1.0


def test_refuses_unknown_hands_and_flat_features():
    X = np.stack([mirror_pair(seq) for seq in strokes(2, seed=5)])
    with pytest.raises(ValueError, match="right' or 'left"):
        HandednessClassifier().fit(X, ["right", "ambidextrous"])
    with pytest.raises(ValueError, match="mirror pairs"):
        HandednessClassifier().fit(X[:, 0], ["right", "right"])


def write_keypoints(folder, sequences, hands):
    """Keypoint JSON files and a label CSV naming them."""
    rows = ["file,hitting_hand,group"]
    for k, (seq, hand) in enumerate(zip(sequences, hands)):
        name = f"stroke{k}.json"
        (mirror(seq) if hand == "left" else seq).save(folder / name)
        rows.append(f"{name},{hand},g{k % 3}")
    (folder / "hands.csv").write_text("\n".join(rows) + "\n")
    return folder / "hands.csv"


def test_train_command_writes_a_model_analyze_uses(tmp_path):
    sequences = strokes(18, seed=6)
    hands = ["right"] * 12 + ["left"] * 6
    labels = write_keypoints(tmp_path, sequences, hands)
    model_path = tmp_path / "hands.skops"
    done = run_cli("handedness", "train", str(labels), "-o", str(model_path),
                   "--cache-dir", str(tmp_path / "cache"))
    assert done.returncode == 0, done.stderr
    card = json.loads((tmp_path / "hands.card.json").read_text())
    assert card["files"] == 18 and card["hands"] == {"right": 12, "left": 6}
    assert card["leave_one_group_out"]["correct"] >= 0.9
    model = load_hand_model(model_path)
    assert isinstance(model, HandModel)

    left_clip = tmp_path / "left_player.json"
    mirror(strokes(1, seed=7)[0]).save(left_clip)
    done = run_cli("analyze", str(left_clip), "-o", str(tmp_path / "out"), "--no-correction",
                   "--hand-model", str(model_path))
    assert done.returncode == 0, done.stderr
    result = json.loads((tmp_path / "out" / "left_player.analysis.json").read_text())
    assert result["handedness"] == "left"
    assert result["hand_model"] == "hands"  # the model's name: its file's stem


def test_label_file_problems_name_the_line(tmp_path):
    (tmp_path / "a.json").write_text("{}")
    bad = tmp_path / "bad.csv"
    bad.write_text("file,hitting_hand\na.json,right\na.json,both\n")
    with pytest.raises(InputError, match="line 3: hitting_hand must be right or left"):
        read_hand_labels(bad)
    bad.write_text("file,hitting_hand\nmissing.json,left\n")
    with pytest.raises(InputError, match="line 2: .*missing.json not found"):
        read_hand_labels(bad)
    bad.write_text("file,hand\na.json,left\n")
    with pytest.raises(InputError, match="missing column"):
        read_hand_labels(bad)


def test_missing_hand_model_is_one_error_line_before_any_work(tmp_path):
    clip = tmp_path / "clip.json"
    strokes(1, seed=8)[0].save(clip)
    done = run_cli("analyze", str(clip), "-o", str(tmp_path / "out"),
                   "--hand-model", str(tmp_path / "nope.skops"))
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "nope.skops: model file not found" in done.stderr


def test_shipped_model_reads_nadal_as_left_handed(shared_data):
    """A check of the shipped file (its training data include these shots: the honest figure
    is the leave-one-match-out one of `bench/bench_recognition.py hands`)."""
    import tennis_coach

    shots = sorted((shared_data / "keypoints_movenet" / "nadal" / "shots").glob("forehand_*.csv"))
    sides = [tennis_coach.analyze(shot, correction=None).handedness for shot in shots[:10]]
    assert sides.count("left") >= 9
