"""Grouped cross-validation of the stroke classifier: out-of-fold predictions and their scores
(accuracy, per-fold accuracy, recall, confusion, accuracy over the 5 stroke families)."""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from sklearn.base import ClassifierMixin, clone
from sklearn.metrics import accuracy_score, confusion_matrix, recall_score
from tqdm import tqdm

# The 5 stroke families of the issue: backhand includes the slice, both volleys are volleys.
STROKE_FAMILIES = {
    "forehand": "forehand", "backhand": "backhand", "b_slice": "backhand",
    "f_volley": "volley", "b_volley": "volley", "serve": "serve", "smash": "smash",
}


@dataclass
class CVResult:
    """Out-of-fold predictions of a grouped cross-validation and the scores derived from them."""

    classes: list[str]
    y_true: np.ndarray
    y_pred: np.ndarray
    fold: np.ndarray  # test fold (group) of each sample
    fit_seconds: float

    @property
    def accuracy(self) -> float:
        return float(accuracy_score(self.y_true, self.y_pred))

    def fold_accuracy(self) -> dict[str, float]:
        return {str(f): float(accuracy_score(self.y_true[self.fold == f],
                                             self.y_pred[self.fold == f]))
                for f in np.unique(self.fold)}

    def recall(self) -> dict[str, float]:
        values = recall_score(self.y_true, self.y_pred, labels=self.classes, average=None,
                              zero_division=0)
        return dict(zip(map(str, self.classes), map(float, values)))

    def confusion(self) -> pd.DataFrame:
        """Rows: true class, columns: predicted class."""
        matrix = confusion_matrix(self.y_true, self.y_pred, labels=self.classes)
        return pd.DataFrame(matrix, index=pd.Index(self.classes, name="true"),
                            columns=pd.Index(self.classes, name="predicted"))

    def merged_accuracy(self, families: dict[str, str] = STROKE_FAMILIES) -> float | None:
        """Accuracy once classes are merged into families; None if a class has no family."""
        if not set(self.classes) <= set(families):
            return None
        merge = np.vectorize(families.get)
        return float(accuracy_score(merge(self.y_true), merge(self.y_pred)))

    def to_dict(self) -> dict[str, Any]:
        return {
            "accuracy": self.accuracy, "fold_accuracy": self.fold_accuracy(),
            "mean_fold_accuracy": float(np.mean(list(self.fold_accuracy().values()))),
            "family_accuracy": self.merged_accuracy(), "recall": self.recall(),
            "confusion": {"labels": [str(c) for c in self.classes],
                          "matrix": self.confusion().to_numpy().tolist()},
            "fit_seconds": self.fit_seconds,
        }


def grouped_cv(estimator: ClassifierMixin, X: Any, y: np.ndarray, groups: np.ndarray,
               progress: bool = True,
               fit: Callable[[Any, Any, np.ndarray, np.ndarray], Any] | None = None) -> CVResult:
    """Leave-one-group-out CV; the estimator gets the training groups when it takes them.

    `fit(model, X_train, y_train, groups_train)` overrides how a fold's model is fitted.
    """
    y = np.asarray(y)
    y_pred = np.empty_like(y)
    started = time.perf_counter()
    for group in tqdm(np.unique(groups), desc="folds", disable=not progress):
        test = groups == group
        model = clone(estimator)
        (fit or fit_with_groups)(model, _rows(X, ~test), y[~test], groups[~test])
        y_pred[test] = model.predict(_rows(X, test))
    return CVResult(sorted(set(y)), y, y_pred, np.asarray(groups), time.perf_counter() - started)


def _rows(X: Any, mask: np.ndarray) -> Any:
    return X[mask] if hasattr(X, "shape") else [x for x, keep in zip(X, mask) if keep]


def fit_with_groups(model: Any, X: Any, y: np.ndarray, groups: np.ndarray) -> None:
    """`model.fit(X, y, groups=groups)` when fit takes groups, else without."""
    if "groups" in inspect.signature(model.fit).parameters:
        model.fit(X, y, groups=groups)
    else:
        model.fit(X, y)

