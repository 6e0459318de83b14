"""Joints by name, the `cleaned` flag, and keypoint files mutated at random (hypothesis).

Every reader must give a `SkeletonSequence` or raise `InputError`, whatever the file holds; a
file cut to 0-3 frames (then perhaps mutated), or with one joint seen in only 1-2 frames, must
give `analyze` an `InputError` or a result, without strokes and with the reason when it is too
short to hold one.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from tennis_coach.analysis import analyze
from tennis_coach.errors import InputError
from tennis_coach.kinematics import joint_angles
from tennis_coach.pose import SkeletonSequence, load_keypoints
from tennis_coach.pose.skeleton import BLAZEPOSE_LANDMARKS, CANONICAL_JOINTS, COCO17_JOINTS
from tennis_coach.segment import min_stroke_frames
from tennis_coach.synth import StrokeParams, render_stroke, stroke_truth

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

N_FRAMES = 6


@pytest.fixture(scope="module")
def truth() -> SkeletonSequence:
    """A rendered forehand's exact joints (canonical order)."""
    clip = render_stroke(StrokeParams(duration_s=0.5, size=(320, 240)))
    return clip.truth


def test_permuted_joints_give_the_same_angles(truth):
    order = np.random.default_rng(0).permutation(len(CANONICAL_JOINTS))
    names = tuple(CANONICAL_JOINTS[k] for k in order)
    permuted = SkeletonSequence(points=truth.points[:, order], fps=truth.fps, joint_names=names)
    assert permuted.joint_names == CANONICAL_JOINTS
    np.testing.assert_allclose(permuted.points, truth.points)
    expected = joint_angles(truth)["right_elbow_deg"]
    np.testing.assert_allclose(joint_angles(permuted)["right_elbow_deg"], expected)


def test_missing_joints_are_nan_and_derived_joints_are_filled(truth):
    keep = [name for name in CANONICAL_JOINTS
            if name not in ("neck", "pelvis", "left_heel", "nose")][::-1]
    points = truth.points[:, [CANONICAL_JOINTS.index(n) for n in keep]]
    subset = SkeletonSequence(points=points, fps=truth.fps, joint_names=tuple(keep))
    assert np.isnan(subset.joint_xy("left_heel")).all()
    assert (subset.confidence[:, CANONICAL_JOINTS.index("nose")] == 0).all()
    np.testing.assert_allclose(subset.joint_xy("neck"), truth.joint_xy("neck"))
    np.testing.assert_allclose(subset.joint_xy("pelvis"), truth.joint_xy("pelvis"))
    np.testing.assert_allclose(joint_angles(subset)["left_knee_deg"],
                               joint_angles(truth)["left_knee_deg"])


def test_duplicate_joint_names_are_refused(truth):
    names = ("left_wrist", "left_wrist")
    with pytest.raises(ValueError, match="duplicates"):
        SkeletonSequence(points=truth.points[:, :2], fps=30.0, joint_names=names)


@pytest.mark.parametrize("suffix", [".json", ".csv"])
def test_cleaned_flag_survives_our_files(tmp_path, truth, suffix):
    for flag in (True, False):
        path = truth.replace(cleaned=flag).save(tmp_path / f"k{int(flag)}{suffix}")
        assert load_keypoints(path).cleaned is flag


def test_our_json_without_a_joint_is_read_by_name(tmp_path, truth):
    data = truth.to_json_dict()
    k = data["joint_names"].index("right_elbow")
    del data["joint_names"][k]
    data["points"] = [[p for j, p in enumerate(frame) if j != k] for frame in data["points"]]
    path = tmp_path / "no_elbow.json"
    path.write_text(json.dumps(data))
    seq = load_keypoints(path)
    assert np.isnan(seq.joint_xy("right_elbow")).all()
    np.testing.assert_allclose(seq.joint_xy("right_wrist"), truth.joint_xy("right_wrist"),
                               atol=1e-3)


def test_absurd_coordinates_are_missing(truth):
    points = truth.points.copy()
    points[0, 0, :2] = 1e300
    points[1, 1, 2] = np.nan
    seq = truth.replace(points=points)
    assert np.isnan(seq.points[0, 0, :2]).all() and seq.points[0, 0, 2] == 0
    assert seq.points[1, 1, 2] == 0


# ----- valid files of every format, then mutated ---------------------------------------------
def _ours(truth: SkeletonSequence) -> Any:
    return truth.slice_frames(0, N_FRAMES).to_json_dict()


def _mediapipe(truth: SkeletonSequence) -> Any:
    width, height = truth.image_size
    frames = []
    for t in range(N_FRAMES):
        marks = []
        for name in BLAZEPOSE_LANDMARKS:
            x, y = (truth.joint_xy(name)[t] / (width, height)
                    if name in CANONICAL_JOINTS else (0.5, 0.5))
            marks.append({"x": float(x), "y": float(y), "z": 0.0, "visibility": 0.9})
        frames.append({"frame": t + 1, "landmarks": marks})
    return {"landmarks_data": frames}


def _coco(truth: SkeletonSequence) -> Any:
    return [{"image_id": f"{t:06d}.jpg", "category_id": 1, "score": 2.0,
             "keypoints": [float(v) for name in COCO17_JOINTS
                           for v in (*truth.joint_xy(name)[t], 0.8)]}
            for t in range(N_FRAMES)]


def _table_as_records(table: pd.DataFrame) -> Any:
    """A CSV as a list of rows (header first), so the same mutations apply to it."""
    return [list(table.columns)] + table.astype(object).to_numpy().tolist()


def _ours_csv(truth: SkeletonSequence) -> Any:
    return _table_as_records(truth.slice_frames(0, N_FRAMES).to_dataframe())


def _movenet_csv(truth: SkeletonSequence) -> Any:
    width, height = truth.image_size
    columns = {}
    for name in COCO17_JOINTS:
        xy = truth.joint_xy(name)[:N_FRAMES] / (width, height)
        columns[f"{name}_y"], columns[f"{name}_x"] = xy[:, 1], xy[:, 0]
    return _table_as_records(pd.DataFrame(columns))


FORMATS = {"ours.json": _ours, "mediapipe.json": _mediapipe, "coco.json": _coco,
           "ours.csv": _ours_csv, "movenet.csv": _movenet_csv}
ODD_VALUES = st.sampled_from([None, math.nan, math.inf, -math.inf, "x", "", 1e308, -1e308,
                              10 ** 30, -1, 0, True, [], {}, [1, 2], {"x": 1}])


def _containers(data: Any, path: tuple = ()) -> list[tuple]:
    """Paths to every list and dict inside `data` (the root too)."""
    found = [path] if isinstance(data, (list, dict)) else []
    children = (data.items() if isinstance(data, dict)
                else enumerate(data) if isinstance(data, list) else [])
    for key, value in children:
        found += _containers(value, path + (key,))
    return found


def _at(data: Any, path: tuple) -> Any:
    for key in path:
        data = data[key]
    return data


@st.composite
def mutations(draw, data: Any) -> Any:
    """1-3 mutations: a value replaced, a key or item deleted, a list cut or extended."""
    data = json.loads(json.dumps(data))  # deep copy
    for _ in range(draw(st.integers(1, 3))):
        containers = _containers(data)
        target = _at(data, draw(st.sampled_from(containers)))
        if not target:
            continue
        keys = list(target) if isinstance(target, dict) else list(range(len(target)))
        key = draw(st.sampled_from(keys))
        action = draw(st.sampled_from(["replace", "delete", "cut", "extend"]))
        if action == "replace":
            target[key] = draw(ODD_VALUES)
        elif action == "delete":
            del target[key]
        elif action == "cut" and isinstance(target, list):
            del target[draw(st.integers(0, len(target))):]
        elif action == "extend" and isinstance(target, list):
            target.extend([target[-1], draw(ODD_VALUES)][:draw(st.integers(1, 2))])
    return data


def _write(path: Path, data: Any) -> None:
    if path.suffix == ".json":
        path.write_text(json.dumps(data))  # NaN and Infinity as Python's json writes them
    else:
        rows = data if isinstance(data, list) else [[data]]
        path.write_text("\n".join(",".join(_cell(v) for v in (row if isinstance(row, list)
                                                              else [row])) for row in rows))


def _cell(value: Any) -> str:
    return "" if value is None else str(value).replace(",", ";")


@pytest.mark.parametrize("name", sorted(FORMATS))
def test_valid_files_are_read(tmp_path, truth, name):
    path = tmp_path / name
    _write(path, FORMATS[name](truth))
    seq = load_keypoints(path)
    assert seq.n_frames == N_FRAMES and seq.detected().all()


@pytest.mark.parametrize("name", sorted(FORMATS))
def test_mutated_files_give_a_sequence_or_an_input_error(tmp_path_factory, truth, name):
    valid = FORMATS[name](truth)
    folder = tmp_path_factory.mktemp(name.replace(".", "_"))

    @settings(max_examples=120, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(mutations(valid))
    def check(data: Any) -> None:
        path = folder / name
        _write(path, data)
        try:
            seq = load_keypoints(path)
        except InputError as error:
            assert str(path) in str(error)
            return
        assert isinstance(seq, SkeletonSequence)
        assert seq.points.shape[1:] == (len(CANONICAL_JOINTS), 3)
        assert not np.isinf(seq.points).any()
        assert ((seq.confidence >= 0) & (seq.confidence <= 1)).all()

    check()


def test_absurd_shoulders_give_no_overflow_in_the_derived_neck():
    xy = np.ones((3, len(COCO17_JOINTS), 2))
    xy[1, COCO17_JOINTS.index("left_shoulder")] = 1e308
    xy[1, COCO17_JOINTS.index("right_shoulder")] = 1e308
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        seq = SkeletonSequence.from_joint_arrays(xy, None, COCO17_JOINTS, 30.0)
    assert np.isnan(seq.joint_xy("neck")[1]).all() and np.isfinite(seq.joint_xy("neck")[0]).all()


# ----- short files and sparse joints through `analyze` ---------------------------------------
@pytest.fixture(scope="module")
def models() -> dict[str, Any]:
    """The shipped stroke, hand and contact models and reference library, loaded once."""
    from tennis_coach.classify.helpers import helper_models
    from tennis_coach.classify.model_files import load_model
    from tennis_coach.correction.reference import default_library_path, load_library

    hands, contacts = helper_models()
    return {"model": load_model(), "hand_model": hands, "contact_model": contacts,
            "reference": load_library(default_library_path())}


def _cut(data: Any, n_frames: int) -> Any:
    """The file's first `n_frames` frames (every per-frame list of ours; a CSV keeps its header)."""
    data = json.loads(json.dumps(data))
    if isinstance(data, dict) and "landmarks_data" in data:
        data["landmarks_data"] = data["landmarks_data"][:n_frames]
        return data
    if isinstance(data, dict):
        return {**data, "frame_index": data["frame_index"][:n_frames],
                "points": data["points"][:n_frames]}
    return data[:n_frames + 1] if isinstance(data[0], list) else data[:n_frames]


@st.composite
def short_files(draw, data: Any) -> Any:
    """The file cut to 0-3 frames, then mutated or not."""
    cut = _cut(data, draw(st.integers(0, 3)))
    return draw(mutations(cut)) if draw(st.booleans()) else cut


def _analyzed(path: Path, models: dict[str, Any], caplog: Any) -> Any:
    """`analyze`'s result and warnings, or None after an InputError naming the file."""
    caplog.clear()
    try:
        result = analyze(path, **models)
    except InputError as error:
        assert str(path) in str(error)
        return None
    return result, [record.getMessage() for record in caplog.records]


@pytest.mark.parametrize("name", sorted(FORMATS))
def test_short_files_give_no_stroke_with_the_reason_or_an_input_error(
        tmp_path_factory, truth, models, caplog, name):
    valid = FORMATS[name](truth)
    folder = tmp_path_factory.mktemp(f"short_{name.replace('.', '_')}")

    @settings(max_examples=25, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                     HealthCheck.function_scoped_fixture])
    @given(short_files(valid))
    def check(data: Any) -> None:
        path = folder / name
        _write(path, data)
        analyzed = _analyzed(path, models, caplog)
        if analyzed is None:
            return
        result, warnings = analyzed
        if result.n_frames < min_stroke_frames(result.fps):  # all but at a very low fps
            assert not result.strokes and "too short to hold a stroke" in result.no_stroke_reason
            assert f"{path}: {result.no_stroke_reason}" in warnings

    check()


@st.composite
def sparse_joints(draw, truth: SkeletonSequence) -> SkeletonSequence:
    """The stroke with one joint (or the whole skeleton) seen in only 1-2 of its frames."""
    joint = draw(st.one_of(st.just("whole skeleton"), st.sampled_from(COCO17_JOINTS)))
    seen = draw(st.lists(st.integers(0, truth.n_frames - 1), min_size=1, max_size=2,
                         unique=True))
    points = truth.points.copy()
    hidden = np.ones(truth.n_frames, dtype=bool)
    hidden[seen] = False
    columns = slice(None) if joint == "whole skeleton" else CANONICAL_JOINTS.index(joint)
    points[hidden, columns] = [np.nan, np.nan, 0.0]
    return truth.replace(points=points)


def test_joints_seen_in_one_or_two_frames_give_a_result_or_an_input_error(
        tmp_path, models, caplog):
    stroke = stroke_truth(StrokeParams(duration_s=1.5, size=(320, 240)))

    @settings(max_examples=20, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.too_slow,
                                     HealthCheck.function_scoped_fixture])
    @given(sparse_joints(stroke))
    def check(sequence: SkeletonSequence) -> None:
        path = sequence.save(tmp_path / "sparse.json")
        analyzed = _analyzed(path, models, caplog)
        if analyzed is not None and sequence.detected().sum() < min_stroke_frames(sequence.fps):
            result, warnings = analyzed
            assert not result.strokes and "too few to hold a stroke" in result.no_stroke_reason
            assert f"{path}: {result.no_stroke_reason}" in warnings

    check()


def test_coco_keypoints_not_labelled_are_missing_not_at_the_corner(tmp_path):
    truth = stroke_truth(StrokeParams(duration_s=0.5))
    detections = _coco(truth)
    for det in detections:  # the left ankle "not labelled" (0, 0, 0) in every frame
        k = COCO17_JOINTS.index("left_ankle")
        det["keypoints"][3 * k:3 * k + 3] = [0.0, 0.0, 0.0]
    path = tmp_path / "clip.coco.json"
    path.write_text(json.dumps(detections))
    skeleton = load_keypoints(path)
    ankle = skeleton.joint_xy("left_ankle")
    assert np.isnan(ankle).all()  # not a point at (0, 0)
    assert np.isfinite(skeleton.joint_xy("right_ankle")).all()
    assert np.isnan(joint_angles(skeleton)["left_knee_deg"]).all()


def test_our_json_without_frames_says_so(tmp_path, truth):
    data = truth.to_json_dict()
    data.update(frame_index=[], points=[])
    data.pop("time_s", None)
    path = tmp_path / "empty.json"
    path.write_text(json.dumps(data))
    with pytest.raises(InputError, match="holds no frame"):
        load_keypoints(path)
