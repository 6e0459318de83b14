"""Stroke model files: skops archives with trusted types only, versions recorded, clear refusals;
training options and the content-keyed pose cache."""

from __future__ import annotations

import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tennis_coach.classify import PSOSVC
from tennis_coach.classify.ensemble import MirrorAveragedClassifier
from tennis_coach.classify.model_files import DEFAULT_MODEL, load_model, StrokeModel
from tennis_coach.classify.training import train, TrainingOptions
from tennis_coach.datasets import pose_cache_path
from tennis_coach.errors import InputError

MARKER_NAME = "code_ran.txt"


class _RunsCode:
    """Unpickling this calls `Path.write_text`: what a hostile model file would do."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "pwned"))


@pytest.fixture(scope="module")
def small_model() -> StrokeModel:
    rng = np.random.default_rng(0)
    X = rng.normal(size=(30, 2, 6))
    y = np.repeat(["a", "b", "c"], 10)
    X[y == "b"] += 2.0
    estimator = MirrorAveragedClassifier(PSOSVC(n_particles=2, n_iterations=1, cv=2,
                                                random_state=0)).fit(X, y)
    return StrokeModel(estimator, info={"name": "small"})


def test_round_trip_keeps_predictions_and_records_versions(tmp_path, small_model):
    path = small_model.save(tmp_path / "m.skops")
    assert zipfile.is_zipfile(path)
    loaded = load_model(path)
    X = np.random.default_rng(1).normal(size=(4, 2, 6))
    np.testing.assert_allclose(loaded.estimator.predict_proba(X),
                               small_model.estimator.predict_proba(X))
    assert {"scikit-learn", "skops", "tennis-coach"} <= set(loaded.versions)


@pytest.mark.parametrize("dump", ["pickle", "joblib"])
def test_a_file_that_would_run_code_is_refused(tmp_path, dump):
    marker = tmp_path / MARKER_NAME
    path = tmp_path / f"evil.{dump}"
    if dump == "pickle":
        path.write_bytes(pickle.dumps(_RunsCode(marker)))
    else:
        import joblib

        joblib.dump(_RunsCode(marker), path, compress=3)
    with pytest.raises(InputError, match="could run code"):
        load_model(path)
    assert not marker.exists()


def test_a_skops_file_with_foreign_types_is_refused(tmp_path):
    import skops.io as sio

    path = tmp_path / "foreign.skops"
    path.write_bytes(sio.dumps({"payload": _RunsCode(tmp_path / MARKER_NAME)}))
    with pytest.raises(InputError, match="refused: the file holds types"):
        load_model(path)
    assert not (tmp_path / MARKER_NAME).exists()


def test_other_files_get_what_they_are(tmp_path, small_model):
    text = tmp_path / "notes.skops"
    text.write_text("not a model")
    with pytest.raises(InputError, match="not a skops archive.*retrain"):
        load_model(text)
    archive = tmp_path / "other.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.writestr("hello.txt", "hi")
    with pytest.raises(InputError, match="no skops model"):
        load_model(archive)
    old = StrokeModel(small_model.estimator, format="tennis_coach.stroke_model/1")
    with pytest.raises(InputError, match="found tennis_coach.stroke_model/1"):
        load_model(old.save(tmp_path / "old.skops"))


def test_analyze_reads_a_model_file_once_per_version(tmp_path, small_model):
    import os

    from tennis_coach.classify.helpers import models_read_once

    path = small_model.save(tmp_path / "m.skops")
    first = models_read_once(path, False, False)[0]
    assert models_read_once(str(path), False, False)[0] is first  # the same file: not re-read
    assert models_read_once(small_model, False, False)[0] is small_model
    small_model.save(path)
    os.utime(path, ns=(1, 1))  # a new version of the file, even within the clock's resolution
    again = models_read_once(path, False, False)[0]
    assert again is not first and again.classes == first.classes
    with pytest.raises(InputError, match="model file not found"):
        models_read_once(tmp_path / "absent.skops", False, False)


def test_other_scikit_learn_version_warns(tmp_path, small_model, caplog):
    model = StrokeModel(small_model.estimator, versions={"scikit-learn": "0.1.0"})
    load_model(model.save(tmp_path / "m.skops"))
    assert "made with scikit-learn 0.1.0" in caplog.text


def test_shipped_model_is_package_data_in_the_new_format():
    from importlib import resources

    assert DEFAULT_MODEL.name.endswith(".skops")
    assert DEFAULT_MODEL == Path(str(resources.files("tennis_coach.models") / DEFAULT_MODEL.name))
    model = load_model()
    assert len(model.classes) == 7 and model.versions["scikit-learn"]


@pytest.mark.parametrize("field, option", [("n_blocks", "--blocks"),
                                           ("n_particles", "--particles"),
                                           ("n_iterations", "--iterations"),
                                           ("cnn_epochs", "--cnn-epochs")])
def test_training_options_are_checked(field, option):
    with pytest.raises(InputError, match=f"{option}: must be at least"):
        TrainingOptions(**{field: 0})


def test_class_with_fewer_clips_than_folds_is_refused(tmp_path):
    for label, n in (("forehand", 5), ("serve", 2)):
        (tmp_path / "data" / label).mkdir(parents=True)
        for k in range(n):
            (tmp_path / "data" / label / f"{label}{k}.json").write_text("{}")
    with pytest.raises(InputError, match=r"serve \(2\).*lower --blocks"):
        train(tmp_path / "data", tmp_path / "m.skops", tmp_path / "cache",
              TrainingOptions(n_blocks=3), progress=False)


def test_pose_cache_is_keyed_by_content_and_options(tmp_path):
    from tennis_coach.pipeline import PoseOptions

    a = tmp_path / "one" / "forehand" / "forehand1.mp4"
    b = tmp_path / "two" / "forehand" / "forehand1.mp4"
    c = tmp_path / "renamed.mp4"
    for path, data in ((a, b"clip A"), (b, b"clip B"), (c, b"clip A")):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
    cache = tmp_path / "cache"
    assert pose_cache_path(a, cache) != pose_cache_path(b, cache)  # same names, other clip
    assert pose_cache_path(a, cache) == pose_cache_path(c, cache)  # same clip, other name
    assert pose_cache_path(a, cache) != pose_cache_path(a, cache, PoseOptions(use_crop=False))


def test_skipped_clips_are_printed_and_listed_in_the_card(tmp_path, caplog):
    from tennis_coach.synth import StrokeParams, stroke_truth

    data = tmp_path / "data"
    for label, swing in (("big", 1.3), ("small", 0.6)):
        (data / label).mkdir(parents=True)
        for k in range(4):
            params = StrokeParams(duration_s=2.0, size=(320, 240), swing_scale=swing,
                                  knee_scale=0.8 + 0.1 * k)
            stroke_truth(params).save(data / label / f"{label}{k + 1}.json")
    broken = data / "small" / "small9.json"
    broken.write_text("{}")
    card = train(data, tmp_path / "m.skops", tmp_path / "cache",
                 TrainingOptions(n_blocks=3, n_particles=2, n_iterations=1, cnn_epochs=10),
                 progress=False)
    assert list(card["data"]["skipped"]) == [str(broken)]
    assert f"{broken}: skipped:" in caplog.text
    assert str(broken) in (tmp_path / "m.card.md").read_text()
    assert load_model(tmp_path / "m.skops").classes == ["big", "small"]
