"""The default stroke classifier: PSOSVC + extra trees (+ a 1D-CNN), calibrated by a temperature."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone

from tennis_coach.classify.ensemble import StrokeEnsemble, tempered


def pairs(n_per_class: int = 12, n_classes: int = 3, seed: int = 0):
    """(n, 2, F) mirror pairs of separable classes, with 4 groups per class."""
    rng = np.random.default_rng(seed)
    X, y, groups = [], [], []
    for c in range(n_classes):
        centre = rng.normal(0, 3, size=6)
        for k in range(n_per_class):
            stroke = centre + rng.normal(0, 1.0, size=6)
            X.append([stroke, stroke[::-1]])
            y.append(f"class{c}")
            groups.append(k % 4)
    return np.array(X), np.array(y), np.array(groups)


def small() -> StrokeEnsemble:
    return StrokeEnsemble(n_particles=2, n_iterations=2, n_trees=20, random_state=0)


def test_tempered_keeps_order_and_sums_to_one():
    proba = np.array([[0.5, 0.3, 0.2], [0.1, 0.1, 0.8]])
    np.testing.assert_allclose(tempered(proba, 1.0), proba)
    sharp, flat = tempered(proba, 0.5), tempered(proba, 2.0)
    for out in (sharp, flat):
        np.testing.assert_allclose(out.sum(axis=1), 1.0)
        assert (out.argmax(axis=1) == proba.argmax(axis=1)).all()
    assert (sharp.max(axis=1) > proba.max(axis=1)).all()
    assert (flat.max(axis=1) < proba.max(axis=1)).all()


def test_fit_predict_and_calibration_from_groups():
    X, y, groups = pairs()
    model = small().fit(X, y, groups=groups)
    proba = model.predict_proba(X)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    assert (model.predict(X) == y).mean() > 0.9
    assert model.temperature_ != 1.0 and 0.05 <= model.temperature_ <= 5.0
    assert list(model.classes_) == ["class0", "class1", "class2"]
    uncalibrated = small().fit(X, y)  # no groups: nothing to calibrate on
    assert uncalibrated.temperature_ == 1.0


def test_rows_left_out_of_the_calibration_do_not_move_the_temperature():
    """Added rows (match shots in `train --extra-shots`) train the members but the temperature
    is fitted on the clips alone: rows of pure noise, left out, leave it where the clips put it,
    and taken in, they flatten it."""
    X, y, groups = pairs()
    rng = np.random.default_rng(1)
    noise = rng.normal(0, 6, size=(24, 2, 6))
    noise_y, noise_groups = rng.choice(np.unique(y), 24), np.arange(24) % 4
    both = np.concatenate([X, noise]), np.concatenate([y, noise_y])
    both_groups = np.concatenate([groups, noise_groups])
    clips = np.arange(len(both_groups)) < len(y)
    left_out = small().fit(*both, groups=both_groups, calibrate_on=clips)
    taken_in = small().fit(*both, groups=both_groups)
    assert left_out.temperature_ < taken_in.temperature_


def test_same_seed_same_model_and_sklearn_api():
    X, y, groups = pairs()
    a = small().fit(X, y, groups=groups).predict_proba(X)
    b = clone(small()).fit(X, y, groups=groups).predict_proba(X)
    np.testing.assert_array_equal(a, b)
    assert small().get_params()["n_trees"] == 20
    with pytest.raises(ValueError):
        small().fit(X[:, 0], y)  # not mirror pairs


def test_cnn_member_joins_the_vote():
    pytest.importorskip("torch", reason="training the CNN member needs torch (the dev extra)")
    X, y, groups = pairs()
    model = StrokeEnsemble(n_particles=2, n_iterations=2, n_trees=20, cnn_window=(3, 2),
                           random_state=0).fit(X, y, groups=groups)
    assert len(model.members_) == 3
    assert type(model.members_[2].estimator_).__name__ == "SequenceCNNClassifier"
    assert (model.predict(X) == y).mean() > 0.9
    np.testing.assert_allclose(model.predict_proba(X).sum(axis=1), 1.0)
