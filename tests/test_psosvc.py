"""PSOSVC: the scikit-learn estimator contract, seeded determinism, grouped folds, the swarm."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from sklearn.datasets import make_classification
from sklearn.model_selection import GroupKFold, cross_val_score
from sklearn.utils.estimator_checks import parametrize_with_checks

from tennis_coach.classify import PSOSVC
from tennis_coach.classify.psosvc import svc_pipeline
from tennis_coach.classify.ensemble import MirrorAveragedClassifier


def small(**params) -> PSOSVC:
    """A cheap swarm: 4 particles x 3 iterations."""
    return PSOSVC(**{"n_particles": 4, "n_iterations": 3, "cv": 3, "random_state": 0, **params})


@pytest.fixture(scope="module")
def data():
    X, y = make_classification(n_samples=120, n_features=8, n_informative=5, n_classes=3,
                               random_state=1)
    return X, y


@parametrize_with_checks([PSOSVC(n_particles=3, n_iterations=2, cv=3, random_state=0)])
def test_scikit_learn_estimator_checks(estimator, check):
    check(estimator)


def test_same_seed_same_model(data):
    X, y = data
    a, b = small().fit(X, y), small().fit(X, y)
    assert a.best_params_ == b.best_params_
    np.testing.assert_array_equal(a.cost_history_, b.cost_history_)
    np.testing.assert_array_equal(a.predict_proba(X), b.predict_proba(X))


def test_other_seed_searches_elsewhere(data):
    X, y = data
    assert small(random_state=0).fit(X, y).best_params_ != \
        small(random_state=1).fit(X, y).best_params_


def test_fit_does_not_disturb_numpy_global_random_state(data):
    X, y = data
    np.random.seed(123)
    expected = np.random.rand()
    np.random.seed(123)
    small().fit(*data)
    assert np.random.rand() == expected


def test_best_score_is_the_cv_accuracy_at_the_best_point_on_grouped_folds(data):
    X, y = data
    groups = np.arange(len(y)) % 4
    model = small().fit(X, y, groups=groups)
    assert model.n_splits_ == 3  # min(cv, number of groups)
    folds = list(GroupKFold(3).split(X, y, groups))
    accuracy = cross_val_score(svc_pipeline(**model.best_params_), X, y, cv=folds).mean()
    assert model.best_score_ == pytest.approx(accuracy)


def test_grouped_folds_keep_groups_together(data):
    X, y = data
    groups = np.repeat(np.arange(6), 20)
    model = small(cv=10).fit(X, y, groups=groups)
    assert model.n_splits_ == 6


def test_cost_history_is_the_running_best(data):
    model = small(n_iterations=5).fit(*data)
    assert len(model.cost_history_) == 5
    assert np.all(np.diff(model.cost_history_) <= 0)
    assert model.n_cost_evaluations_ == 4 * 5
    assert model.best_score_ == pytest.approx(1 - model.cost_history_[-1])


def test_search_stays_inside_the_bounds(data):
    model = small(log10_C_bounds=(0.0, 1.0), log10_gamma_bounds=(-2.0, -1.0)).fit(*data)
    assert 0.0 <= model.best_log10_params_["C"] <= 1.0
    assert -2.0 <= model.best_log10_params_["gamma"] <= -1.0


def test_swarm_beats_a_bad_corner_of_the_box(data):
    X, y = data
    model = small(n_particles=6, n_iterations=5).fit(X, y)
    corner = cross_val_score(svc_pipeline(0.1, 1.0), X, y, cv=3).mean()  # tiny C, huge gamma
    assert model.best_score_ > corner + 0.1


def test_label_probabilities_and_decision_agree(data):
    X, y = data
    model = small().fit(X, y)
    proba = model.predict_proba(X)
    np.testing.assert_allclose(proba.sum(axis=1), 1.0)
    np.testing.assert_array_equal(model.classes_[proba.argmax(axis=1)], model.predict(X))
    np.testing.assert_array_equal(model.decision_function(X).argmax(axis=1), proba.argmax(axis=1))


def test_without_probability_it_is_the_plain_svc(data):
    X, y = data
    model = small(probability=False).fit(X, y)
    assert not hasattr(model, "predict_proba")
    plain = svc_pipeline(**model.best_params_).fit(X, y)
    np.testing.assert_array_equal(model.predict(X), plain.predict(X))


def test_bad_bounds_are_rejected(data):
    with pytest.raises(ValueError, match="low, high"):
        small(log10_C_bounds=(2.0, 1.0)).fit(*data)


def test_mirror_averaging_gives_a_stroke_and_its_mirror_the_same_answer(data):
    X, y = data
    pairs = np.stack([X, X[:, ::-1]], axis=1)  # stand-in for (stroke, mirror image) features
    model = MirrorAveragedClassifier(small()).fit(pairs, y)
    np.testing.assert_allclose(model.predict_proba(pairs), model.predict_proba(pairs[:, ::-1]))


def test_pyswarms_leaves_logging_and_working_directory_alone(tmp_path):
    """pyswarms' Reporter reconfigures the root logger and writes report.log on import."""
    code = ("import logging; from sklearn.datasets import make_classification;"
            "from tennis_coach.classify import PSOSVC;"
            "X, y = make_classification(n_samples=40, random_state=0);"
            "PSOSVC(n_particles=2, n_iterations=1, cv=2, random_state=0).fit(X, y);"
            "assert logging.getLogger().handlers == [], logging.getLogger().handlers")
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert not (tmp_path / "report.log").exists()
