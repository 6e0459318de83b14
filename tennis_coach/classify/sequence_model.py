"""A small 1D-CNN over the time-normalised per-frame channels: `SequenceCNNClassifier`.

Input: (n_strokes, n_samples, n_channels) arrays from `features.stroke_channels`, or (with
`window`) the feature vectors of `features.stroke_features`, whose first n_samples x
n_channels values are the same channels sampled time-major: the cleaned, mirrored, body-frame,
facing-normalised channels `PSOSVC` sees flattened. Two convolution blocks, global average and
max pooling over time, dropout, a linear layer; trained in mini-batches with AdamW on CPU, one
thread. It is the third member of the default `StrokeEnsemble`.

Only `fit` needs torch (`pip install -e '.[torch]'`). The fitted weights are kept as numpy
arrays and `predict_proba` runs the network in numpy, so a saved model loads and classifies
without torch and stays a skops archive of trusted types.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted

from tennis_coach.errors import InputError

BATCH_NORM_EPS = 1e-5  # torch.nn.BatchNorm1d's default, used again at prediction
NEEDS_TORCH = ("training the 1D-CNN (a member of the default stroke model) needs torch: "
               "pip install -e '.[torch]' (the CPU build; see README)")


class SequenceCNNClassifier(ClassifierMixin, BaseEstimator):
    """1D-CNN stroke classifier with a scikit-learn interface (fit / predict / predict_proba).

    `window` = (n_samples, n_channels): X rows are feature vectors and the network reads their
    first n_samples * n_channels values as the (time, channel) window; None: X is already
    (n_strokes, n_samples, n_channels). Unknown values count as 0 (the pelvis, as in
    `features`).
    """

    def __init__(self, n_filters: int = 32, kernel_size: int = 5, dropout: float = 0.3,
                 n_epochs: int = 150, learning_rate: float = 3e-3, weight_decay: float = 1e-2,
                 batch_size: int = 32, window: tuple[int, int] | None = None,
                 random_state: int = 0):
        self.n_filters = n_filters
        self.kernel_size = kernel_size
        self.dropout = dropout
        self.n_epochs = n_epochs
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.batch_size = batch_size
        self.window = window
        self.random_state = random_state

    def fit(self, X: Any, y: Any) -> "SequenceCNNClassifier":
        try:
            import torch
        except ImportError:
            raise InputError(None, NEEDS_TORCH) from None
        X = self._sequences(X)
        check_classification_targets(y)
        self.classes_, codes = np.unique(y, return_inverse=True)
        self.mean_ = X.mean(axis=(0, 1))
        self.scale_ = X.std(axis=(0, 1)) + 1e-6
        torch.set_num_threads(1)
        torch.manual_seed(self.random_state)
        network = _network(torch, X.shape[2], len(self.classes_), self.n_filters,
                           self.kernel_size, self.dropout)
        inputs = torch.as_tensor(self._standard(X), dtype=torch.float32)
        targets = torch.as_tensor(codes, dtype=torch.long)
        optimizer = torch.optim.AdamW(network.parameters(), lr=self.learning_rate,
                                      weight_decay=self.weight_decay)
        generator = torch.Generator().manual_seed(self.random_state)
        network.train()
        for _ in range(self.n_epochs):
            for batch in torch.randperm(len(inputs), generator=generator).split(self.batch_size):
                optimizer.zero_grad()
                loss = torch.nn.functional.cross_entropy(network(inputs[batch]), targets[batch])
                loss.backward()
                optimizer.step()
        self.weights_ = {name: value.detach().numpy().astype(np.float64)
                         for name, value in network.state_dict().items()
                         if name.endswith(("weight", "bias", "running_mean", "running_var"))}
        return self

    def predict_proba(self, X: Any) -> np.ndarray:
        check_is_fitted(self)
        logits = _forward(self.weights_, self._standard(self._sequences(X)))
        logits -= logits.max(axis=1, keepdims=True)
        proba = np.exp(logits)
        return proba / proba.sum(axis=1, keepdims=True)

    def predict(self, X: Any) -> np.ndarray:
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]

    def _sequences(self, X: Any) -> np.ndarray:
        """(n, n_samples, n_channels) float32, unknown values as 0."""
        X = np.asarray(X, dtype=np.float32)
        if self.window is not None:
            n_samples, n_channels = self.window
            if X.ndim != 2 or X.shape[1] < n_samples * n_channels:
                raise ValueError(f"expected (n_strokes, >= {n_samples * n_channels}) feature "
                                 f"vectors, got shape {X.shape}")
            X = X[:, :n_samples * n_channels].reshape(len(X), n_samples, n_channels)
        if X.ndim != 3:
            raise ValueError(f"expected (n_strokes, n_samples, n_channels), got shape {X.shape}")
        return np.nan_to_num(X, nan=0.0, posinf=0.0, neginf=0.0)

    def _standard(self, X: np.ndarray) -> np.ndarray:
        """Standardised channels, (n, n_channels, n_samples) as Conv1d reads them."""
        return ((X - self.mean_) / self.scale_).transpose(0, 2, 1).copy()


def _network(torch: Any, n_channels: int, n_classes: int, width: int, kernel_size: int,
             dropout: float) -> Any:
    """Conv-BN-ReLU twice, then mean and max over time, dropout and a linear layer (`torch`:
    the module, imported by `fit` only)."""
    nn = torch.nn
    pad = kernel_size // 2

    class PooledHead(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.features = nn.Sequential(
                nn.Conv1d(n_channels, width, kernel_size, padding=pad), nn.BatchNorm1d(width),
                nn.ReLU(), nn.Conv1d(width, 2 * width, kernel_size, padding=pad),
                nn.BatchNorm1d(2 * width), nn.ReLU())
            self.head = nn.Sequential(nn.Dropout(dropout), nn.Linear(4 * width, n_classes))

        def forward(self, x: Any) -> Any:
            h = self.features(x)
            return self.head(torch.cat([h.mean(dim=2), h.amax(dim=2)], dim=1))

    return PooledHead()


def _forward(weights: dict[str, np.ndarray], x: np.ndarray) -> np.ndarray:
    """The network of `_network` in eval mode, in numpy: (n, C, T) inputs -> (n, K) logits."""
    h = x.astype(np.float64)
    for conv, norm in (("features.0", "features.1"), ("features.3", "features.4")):
        h = _conv1d(h, weights[f"{conv}.weight"], weights[f"{conv}.bias"])
        h = ((h - weights[f"{norm}.running_mean"][:, None])
             / np.sqrt(weights[f"{norm}.running_var"][:, None] + BATCH_NORM_EPS)
             * weights[f"{norm}.weight"][:, None] + weights[f"{norm}.bias"][:, None])
        h = np.maximum(h, 0.0)
    pooled = np.concatenate([h.mean(axis=2), h.max(axis=2)], axis=1)
    return pooled @ weights["head.1.weight"].T + weights["head.1.bias"]


def _conv1d(x: np.ndarray, weight: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """Conv1d with 'same' zero padding (odd kernel): (n, in, T) -> (n, out, T)."""
    pad = weight.shape[2] // 2
    padded = np.pad(x, ((0, 0), (0, 0), (pad, pad)))
    windows = sliding_window_view(padded, weight.shape[2], axis=2)  # (n, in, T, k)
    return np.einsum("nitk,oik->not", windows, weight) + bias[:, None]
