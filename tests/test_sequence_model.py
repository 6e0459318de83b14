"""The 1D-CNN member of the stroke model: trained with torch, run in numpy."""

from __future__ import annotations

import builtins

import numpy as np
import pytest
from sklearn.base import clone

from tennis_coach.classify.sequence_model import SequenceCNNClassifier, _network
from tennis_coach.errors import InputError

torch = pytest.importorskip("torch", reason="training the CNN needs torch (the dev extra)")
N_SAMPLES, N_CHANNELS = 16, 5


def vectors(n_per_class: int = 20, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Feature vectors (window of 16 x 5 values first, then 7 more) of 3 classes that differ in
    how one channel moves over time."""
    rng = np.random.default_rng(seed)
    X, y = [], []
    t = np.linspace(0, 1, N_SAMPLES)
    for k, shape in enumerate((np.sin(np.pi * t), -np.sin(np.pi * t), np.cos(np.pi * t))):
        for _ in range(n_per_class):
            window = rng.normal(0, 0.3, (N_SAMPLES, N_CHANNELS))
            window[:, 1] += shape
            X.append(np.concatenate([window.ravel(), rng.normal(size=7)]))
            y.append(f"class{k}")
    return np.array(X), np.array(y)


def small(window: tuple[int, int] | None = (N_SAMPLES, N_CHANNELS)) -> SequenceCNNClassifier:
    return SequenceCNNClassifier(n_filters=8, n_epochs=30, window=window)


def test_numpy_prediction_equals_the_torch_network():
    X, y = vectors()
    model = small().fit(X, y)
    network = _network(torch, N_CHANNELS, 3, 8, 5, 0.3)
    network.load_state_dict({k: torch.as_tensor(v, dtype=torch.float32)
                             for k, v in model.weights_.items()}, strict=False)
    network.eval()
    with torch.no_grad():
        inputs = torch.as_tensor(model._standard(model._sequences(X)), dtype=torch.float32)
        expected = torch.softmax(network(inputs), dim=1).numpy()
    np.testing.assert_allclose(model.predict_proba(X), expected, atol=1e-5)
    assert (model.predict(X) == y).mean() > 0.9
    assert all(isinstance(v, np.ndarray) for v in model.weights_.values())  # no torch objects


def test_window_of_vectors_reads_like_the_sequences_themselves():
    X, y = vectors()
    sequences = X[:, :N_SAMPLES * N_CHANNELS].reshape(-1, N_SAMPLES, N_CHANNELS)
    from_vectors = small().fit(X, y).predict_proba(X)
    from_sequences = small(window=None).fit(sequences, y).predict_proba(sequences)
    np.testing.assert_allclose(from_vectors, from_sequences, atol=1e-6)


def test_same_seed_same_model_unknown_values_and_sklearn_api():
    X, y = vectors()
    a = small().fit(X, y).predict_proba(X)
    np.testing.assert_array_equal(a, clone(small()).fit(X, y).predict_proba(X))
    X[0, :3] = np.nan
    assert np.isfinite(small().fit(X, y).predict_proba(X)).all()
    assert small().get_params()["window"] == (N_SAMPLES, N_CHANNELS)
    with pytest.raises(ValueError, match="feature vectors"):
        small().fit(X[:, :10], y)


def test_training_without_torch_is_one_clear_error(monkeypatch):
    real_import = builtins.__import__

    def no_torch(name, *args, **kwargs):
        if name == "torch":
            raise ImportError("No module named 'torch'")
        return real_import(name, *args, **kwargs)

    X, y = vectors()
    fitted = small().fit(X, y)
    monkeypatch.setattr(builtins, "__import__", no_torch)
    with pytest.raises(InputError, match="needs torch"):
        small().fit(X, y)
    assert fitted.predict(X).shape == (len(X),)  # a fitted model still classifies


def test_shipped_stroke_model_classifies_without_torch():
    """analyze needs no torch: the shipped model's CNN member runs in numpy."""
    import subprocess
    import sys

    script = """
import sys
import numpy as np

class NoTorch:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "torch":
            raise ModuleNotFoundError(name)

sys.meta_path.insert(0, NoTorch())
from tennis_coach.classify.model_files import load_model
from tennis_coach.features import feature_names

model = load_model()
proba = model.predict_proba(np.zeros((2, len(feature_names(model.feature_config)))))
assert len(model.estimator.members_) == 3 and abs(proba.sum() - 1) < 1e-9
assert "torch" not in sys.modules
print("ok")
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "ok"


def test_train_without_torch_stops_at_once_with_one_line(tmp_path, capsys, monkeypatch):
    from tennis_coach.classify import training
    from tennis_coach.cli import EXIT_INPUT_ERROR, main

    monkeypatch.setattr(training, "find_spec", lambda name: None)
    assert main(["train", str(tmp_path / "no such folder"), "-o",
                 str(tmp_path / "m.skops")]) == EXIT_INPUT_ERROR
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "needs torch" in err and "pip install" in err
    assert not (tmp_path / "m.skops").exists()


def test_loading_a_model_does_not_import_torch():
    """skops lists scikit-learn's estimators at import, which would import an installed torch
    (over a second of every `analyze`); `model_files.skops_io` keeps it out."""
    import subprocess
    import sys

    script = ("import sys\n"
              "from tennis_coach.classify.model_files import load_model\n"
              "load_model()\n"
              "print(sorted(m for m in ('torch', 'skops.io') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip() == "['skops.io']"
