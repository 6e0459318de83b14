"""Stroke classification and segmentation on the real shared data (skipped when it is absent)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tennis_coach.classify import PSOSVC
from tennis_coach.classify.model_files import DEFAULT_MODEL
from tennis_coach.datasets import match_shots
from tennis_coach.cli import main
from tennis_coach.features import stroke_features
from tennis_coach.pose.sequence import SkeletonSequence, load_keypoints
from tennis_coach.segment import find_strokes

DATA = (Path(__file__).resolve().parents[1] / ".." / "shared" / "data").resolve()
pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"shared real data absent: {DATA}")


def test_movenet_shots_of_an_unseen_match_are_classified():
    """Train on two matches, test on a third (leave-match-out, as the benchmark does)."""
    shots = match_shots(DATA / "keypoints_movenet")
    keep = np.isin(shots.matches, ["alcaraz", "dimitrov_thiem", "roland"])
    X = np.stack([stroke_features(load_keypoints(p), hand)
                  for p, hand, k in zip(shots.paths, shots.handedness, keep) if k])
    y, matches = shots.labels[keep], shots.matches[keep]
    test = matches == "roland"
    model = PSOSVC(n_particles=4, n_iterations=3, random_state=0)
    model.fit(X[~test], y[~test], groups=matches[~test])
    assert np.mean(model.predict(X[test]) == y[test]) >= 0.85


@pytest.mark.parametrize("clip, n_strokes", [("demo_forehand", 2), ("demo_serve", 1)])
@pytest.mark.parametrize("slow_motion", [4.0, 6.0])
def test_rally_demos_have_the_strokes_counted_by_eye(clip, n_strokes, slow_motion):
    """Counted on contact sheets of every 5th frame: two forehands (contacts near frames 132
    and 465) and one serve (contact near frame 405); the clips are slow motion."""
    sequence = SkeletonSequence.from_mediapipe_json(
        DATA / "rallies" / f"{clip}_pipeline.json", fps=30.0 * slow_motion,
        image_size=(852, 480))
    assert len(find_strokes(sequence, "right")) == n_strokes


def test_analyze_counts_one_serve_where_the_toss_makes_a_second_peak():
    """At x4 the rally serve's toss and take-back is a wrist-speed peak of its own, 1.4 s of
    real time before the hit's; analyze keeps one overhead, the hit (by eye near frame 405)."""
    from tennis_coach.analysis import analyze

    if not DEFAULT_MODEL.is_file():
        pytest.skip(f"shipped model {DEFAULT_MODEL} absent")
    result = analyze(DATA / "rallies" / "demo_serve_pipeline.json", slow_motion=4.0,
                     correction=None)
    assert [s.label in ("serve", "smash") for s in result.strokes] == [True]
    assert abs(result.strokes[0].contact_frame - 405) <= 15


def test_shipped_model_reads_an_alphapose_serve_as_one_overhead(tmp_path):
    """A source the model never saw (AlphaPose COCO-17 keypoints of a Federer serve): one
    right-handed stroke whose two likeliest classes are the overheads. (Serve against smash is
    close on it: the two-member model said serve 64 %, the shipped one says smash 56 %; the
    BlazePose skeleton of the same clip is read as a serve, see docs/classify.md.)"""
    if not DEFAULT_MODEL.is_file():
        pytest.skip(f"shipped model {DEFAULT_MODEL} absent")
    assert main(["analyze", str(DATA / "serves" / "federer_2.alphapose.json"),
                 "-o", str(tmp_path), "--quiet"]) == 0
    result = json.loads((tmp_path / "federer_2.alphapose.analysis.json").read_text())
    assert len(result["strokes"]) == 1 and result["handedness"] == "right"
    probabilities = result["strokes"][0]["probabilities"]
    assert set(sorted(probabilities, key=probabilities.get)[-2:]) == {"serve", "smash"}
    assert probabilities["serve"] + probabilities["smash"] > 0.9


def test_train_adds_match_shots_to_every_training_set_but_no_test_fold(tmp_path):
    """`train --extra-shots`: the shots of other matches join each fold's training data and the
    final fit; the cross-validation still scores the data set's own clips only."""
    data = tmp_path / "clips"
    for shot in sorted((DATA / "keypoints_movenet" / "roland" / "shots").glob("*.csv")):
        label, number = shot.stem.rsplit("_", 1)
        (data / label).mkdir(parents=True, exist_ok=True)
        (data / label / f"{label}{int(number)}.csv").symlink_to(shot)
    extra = tmp_path / "matches"
    for match in ("alcaraz", "federer"):
        (extra / match).mkdir(parents=True)
        (extra / match / "shots").symlink_to(DATA / "keypoints_movenet" / match / "shots")
    model = tmp_path / "model.skops"
    assert main(["train", str(data), "-o", str(model), "--particles", "3", "--iterations", "2",
                 "--cnn-epochs", "3", "--blocks", "3", "--quiet", "--extra-shots", str(extra),
                 "--shots-per-match", "2"]) == 0
    card = json.loads((tmp_path / "model.card.json").read_text())
    shots = card["data"]["extra_shots"]
    # 2 of each class from each match, where the match has them (federer has no serve)
    assert shots["matches"] == ["alcaraz", "federer"]
    assert shots["counts"] == {"backhand": 4, "forehand": 4, "neutral": 4, "serve": 2}
    assert card["data"]["n_clips"] == 64
    assert sum(map(sum, card["cv"]["confusion"]["matrix"])) == 64  # the clips, not the shots
    assert "--extra-shots" in card["command"] and card["options"]["shots_per_match"] == 2
    assert "added to every training set" in (tmp_path / "model.card.md").read_text()


def test_train_on_a_keypoint_folder_writes_model_and_card(tmp_path):
    """`tennis-coach train` on class subfolders of keypoint files, then `analyze` with it."""
    data = tmp_path / "shots"
    for shot in sorted((DATA / "keypoints_movenet" / "roland" / "shots").glob("*.csv")):
        label, number = shot.stem.rsplit("_", 1)
        (data / label).mkdir(parents=True, exist_ok=True)
        (data / label / f"{label}{int(number)}.csv").symlink_to(shot)
    (data / "serve" / "serve99.csv").write_text("not,keypoints\n1,2\n")  # one unreadable file
    model = tmp_path / "model.joblib"
    assert main(["train", str(data), "-o", str(model), "--particles", "3", "--iterations", "2",
                 "--cnn-epochs", "3", "--blocks", "3", "--quiet"]) == 0
    card = json.loads((tmp_path / "model.card.json").read_text())
    assert card["data"]["n_clips"] == 64 and len(card["cv"]["fold_accuracy"]) == 3
    assert list(card["data"]["skipped"]) == [str(data / "serve" / "serve99.csv")]
    assert card["cv"]["accuracy"] > 0.5  # 4 classes; 0.25 by chance
    assert (tmp_path / "model.card.md").read_text().startswith("# Stroke classifier model card")
    assert (tmp_path / "model.confusion.png").read_bytes()[:4] == b"\x89PNG"
    clip = next((data / "serve").iterdir())
    assert main(["analyze", str(clip), "-o", str(tmp_path), "--model", str(model),
                 "--quiet"]) == 0
