"""The contact model: learns where the labels put contact (not the wrist's speed peak), trains
from a label CSV, and moves analyze's contacts."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import STANDING_BODY as BODY
from conftest import run_cli
from tennis_coach.classify.contact import (ContactModel, LabelledClip, fit_contact_model,
                                           frame_features, load_contact_model,
                                           read_contact_labels)
from tennis_coach.errors import InputError
from tennis_coach.features import prepare
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.pose.skeleton import COCO17_JOINTS
from tennis_coach.segment import clip_span, strokes_in

FPS = 30.0
LATE_FRAMES = 5  # the labels put contact this long after the wrist's fastest frame


def swing(rng: np.random.Generator, fps: float = FPS) -> tuple[SkeletonSequence, int]:
    """A right-hander's forehand with random timing, speed, size and place, and the frame of
    its fastest wrist motion."""
    t = np.arange(int(2.5 * fps)) / fps
    fastest_s = rng.uniform(0.9, 1.4)
    progress = 1 / (1 + np.exp(-(t - fastest_s) / rng.uniform(0.06, 0.1)))
    sweep = np.pi * (0.15 + rng.uniform(0.6, 0.8) * progress)
    arm = np.stack([np.cos(sweep), 0.3 * np.sin(sweep) - 0.2], axis=1)
    uv = {name: np.tile(BODY[name], (len(t), 1)) for name in BODY}
    uv["right_elbow"] = np.array(BODY["right_shoulder"]) + 0.45 * arm
    uv["right_wrist"] = np.array(BODY["right_shoulder"]) + 0.9 * arm
    xy = np.stack([uv[name] for name in COCO17_JOINTS], axis=1) * rng.uniform(70, 130)
    xy[..., 0] += rng.uniform(300, 500)
    xy[..., 1] = rng.uniform(250, 350) - xy[..., 1]
    seq = SkeletonSequence.from_joint_arrays(xy, np.ones(xy.shape[:2]), COCO17_JOINTS, fps,
                                             image_size=(852, 480))
    return seq, int(round(fastest_s * fps))


def labelled(n: int, seed: int) -> list[tuple[SkeletonSequence, int]]:
    rng = np.random.default_rng(seed)
    return [swing(rng) for _ in range(n)]


def clip_of(seq: SkeletonSequence, label: int) -> LabelledClip:
    prepared = prepare(seq, "right")
    span = clip_span(prepared.n_frames, prepared.fps)
    return LabelledClip(frame_features(prepared, span), span[0], label)


@pytest.fixture(scope="module")
def model() -> ContactModel:
    strokes = labelled(30, seed=1)
    return ContactModel(fit_contact_model([clip_of(s, fast + LATE_FRAMES) for s, fast in strokes]))


def test_finds_the_labelled_contact_where_the_speed_peak_is_elsewhere(model):
    for seq, fast in labelled(8, seed=2):
        prepared = prepare(seq, "right")
        stroke = strokes_in(prepared)[0]
        assert abs(stroke.contact - fast) <= 1  # the segmenter: the fastest frame
        moved = model.refine(prepared, [stroke])[0]
        assert abs(moved.contact - (fast + LATE_FRAMES)) <= 1
        assert [p.name for p in moved.phases] == [p.name for p in stroke.phases]


def test_frame_features_do_not_depend_on_the_frame_rate_of_the_same_motion():
    slow = prepare(swing(np.random.default_rng(3), FPS)[0], "right")
    fast = prepare(swing(np.random.default_rng(3), 2 * FPS)[0], "right")
    one, two = frame_features(slow, (10, 60)), frame_features(fast, (20, 120))
    assert one.shape == (51, two.shape[1])
    # the same instant: positions, angles and speeds, their rates per second, relative speed
    np.testing.assert_allclose(one[20], two[40], rtol=0.15, atol=0.02 * np.abs(one[20]).max())


def write_keypoints(folder, strokes):
    rows = ["file,contact_frame,group"]
    for k, (seq, fast) in enumerate(strokes):
        seq.save(folder / f"stroke{k}.json")
        rows.append(f"stroke{k}.json,{fast + LATE_FRAMES},g{k % 3}")
    (folder / "contacts.csv").write_text("\n".join(rows) + "\n")
    return folder / "contacts.csv"


def test_train_command_writes_a_model_analyze_uses(tmp_path):
    labels = write_keypoints(tmp_path, labelled(24, seed=4))
    model_path = tmp_path / "contact.skops"
    done = run_cli("contact", "train", str(labels), "-o", str(model_path),
                   "--cache-dir", str(tmp_path / "cache"))
    assert done.returncode == 0, done.stderr
    card = json.loads((tmp_path / "contact.card.json").read_text())
    assert card["files"] == 24
    assert card["leave_one_group_out"]["within_3_frames"] >= 0.9
    assert isinstance(load_contact_model(model_path), ContactModel)

    seq, fast = labelled(1, seed=5)[0]
    clip = tmp_path / "student.json"
    seq.save(clip)
    done = run_cli("analyze", str(clip), "-o", str(tmp_path / "out"), "--no-correction",
                   "--right-handed", "--contact-model", str(model_path))
    assert done.returncode == 0, done.stderr
    result = json.loads((tmp_path / "out" / "student.analysis.json").read_text())
    assert abs(result["strokes"][0]["contact_frame"] - (fast + LATE_FRAMES)) <= 1
    assert result["contact_model"] == "contact" and result["hand_model"] == ""  # side given


def test_label_file_problems_name_the_line(tmp_path):
    (tmp_path / "a.json").write_text("{}")
    bad = tmp_path / "bad.csv"
    bad.write_text("file,contact_frame\na.json,12\na.json,twelve\n")
    with pytest.raises(InputError, match="line 3: contact_frame must be a frame number"):
        read_contact_labels(bad)


def test_missing_contact_model_is_one_error_line(tmp_path):
    clip = tmp_path / "clip.json"
    labelled(1, seed=6)[0][0].save(clip)
    done = run_cli("analyze", str(clip), "-o", str(tmp_path / "out"),
                   "--contact-model", str(tmp_path / "nope.skops"))
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "nope.skops: model file not found" in done.stderr


def test_shipped_model_places_the_rally_forehands_contacts(shared_data):
    """demo_forehand at its slow-motion factor: contacts by eye at frames 132 and 465
    (docs/classify.md); the contact model was trained on strokes7 clips only."""
    import tennis_coach

    result = tennis_coach.analyze(shared_data / "rallies" / "demo_forehand_pipeline.json",
                                  slow_motion=4, correction=None)
    contacts = [s.contact_frame for s in result.strokes]
    assert len(contacts) == 2
    assert abs(contacts[0] - 132) <= 8 and abs(contacts[1] - 465) <= 8
