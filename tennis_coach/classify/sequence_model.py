"""Optional torch baseline: a small 1D-CNN over the time-normalised per-frame channels.

Input: (n_strokes, n_samples, n_channels) arrays from `features.stroke_channels`, i.e. the same
cleaned, mirrored, body-frame, facing-normalised channels `PSOSVC` sees flattened. Two
convolution blocks, global average and max pooling over time, dropout, a linear layer; trained
in mini-batches with AdamW on CPU, one thread. This is the only module that imports torch
(an optional extra): import it only when the torch model is wanted.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from sklearn.base import BaseEstimator, ClassifierMixin
from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import check_is_fitted
from torch import nn


class SequenceCNNClassifier(ClassifierMixin, BaseEstimator):
    """1D-CNN stroke classifier with a scikit-learn interface (fit / predict / predict_proba)."""

    def __init__(self, n_filters: int = 32, kernel_size: int = 5, dropout: float = 0.3,
                 n_epochs: int = 150, learning_rate: float = 3e-3, weight_decay: float = 1e-2,
                 batch_size: int = 32, random_state: int = 0):
        self.n_filters = n_filters
        self.kernel_size = kernel_size
        self.dropout = dropout
        self.n_epochs = n_epochs
        self.learning_rate = learning_rate
        self.weight_decay = weight_decay
        self.batch_size = batch_size
        self.random_state = random_state

    def fit(self, X: Any, y: Any) -> "SequenceCNNClassifier":
        X = self._check_X(X)
        check_classification_targets(y)
        self.classes_, codes = np.unique(y, return_inverse=True)
        self.mean_ = X.mean(axis=(0, 1))
        self.scale_ = X.std(axis=(0, 1)) + 1e-6
        torch.set_num_threads(1)
        torch.manual_seed(self.random_state)
        self.network_ = self._network(X.shape[2], len(self.classes_))
        inputs, targets = self._tensor(X), torch.as_tensor(codes, dtype=torch.long)
        optimizer = torch.optim.AdamW(self.network_.parameters(), lr=self.learning_rate,
                                      weight_decay=self.weight_decay)
        generator = torch.Generator().manual_seed(self.random_state)
        self.network_.train()
        for _ in range(self.n_epochs):
            for batch in torch.randperm(len(inputs), generator=generator).split(self.batch_size):
                optimizer.zero_grad()
                loss = torch.nn.functional.cross_entropy(self.network_(inputs[batch]),
                                                         targets[batch])
                loss.backward()
                optimizer.step()
        self.network_.eval()
        return self

    def predict_proba(self, X: Any) -> np.ndarray:
        check_is_fitted(self)
        with torch.no_grad():
            logits = self.network_(self._tensor(self._check_X(X)))
        return torch.softmax(logits, dim=1).numpy()

    def predict(self, X: Any) -> np.ndarray:
        return self.classes_[np.argmax(self.predict_proba(X), axis=1)]

    def _check_X(self, X: Any) -> np.ndarray:
        X = np.asarray(X, dtype=np.float32)
        if X.ndim != 3:
            raise ValueError(f"expected (n_strokes, n_samples, n_channels), got shape {X.shape}")
        return X

    def _tensor(self, X: np.ndarray) -> torch.Tensor:
        standard = (X - self.mean_) / self.scale_
        return torch.as_tensor(standard.transpose(0, 2, 1).copy(), dtype=torch.float32)

    def _network(self, n_channels: int, n_classes: int) -> nn.Module:
        pad = self.kernel_size // 2
        width = self.n_filters
        features = nn.Sequential(
            nn.Conv1d(n_channels, width, self.kernel_size, padding=pad), nn.BatchNorm1d(width),
            nn.ReLU(),
            nn.Conv1d(width, 2 * width, self.kernel_size, padding=pad),
            nn.BatchNorm1d(2 * width), nn.ReLU(),
        )
        return _PooledHead(features, 2 * width, n_classes, self.dropout)


class _PooledHead(nn.Module):
    """Convolutions, then mean and max over time, dropout and a linear classifier."""

    def __init__(self, features: nn.Module, width: int, n_classes: int, dropout: float):
        super().__init__()
        self.features = features
        self.head = nn.Sequential(nn.Dropout(dropout), nn.Linear(2 * width, n_classes))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h = self.features(x)
        return self.head(torch.cat([h.mean(dim=2), h.amax(dim=2)], dim=1))
