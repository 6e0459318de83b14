"""Stroke classification: the PSO-tuned SVM (`PSOSVC`) in the default ensemble, model files,
validation, training and cards, the hand and contact models.

`psosvc` holds the estimator, `ensemble` the default model (PSOSVC, extra trees and the 1D-CNN of
`sequence_model`, which needs torch to train only), `model_files` the skops files, `validation`
the grouped cross-validation, `training` and `cards` the training and its card (data sets and the
pose cache are in `tennis_coach.datasets`), `handedness` and `contact` the models learned from
by-eye labels. `PSOSVC` is imported on first use, so that `classify.confidence` (which `analyze`
reads at start-up) does not load scikit-learn before the pose starts.
"""

from typing import Any

__all__ = ["PSOSVC"]


def __getattr__(name: str) -> Any:
    if name == "PSOSVC":
        from tennis_coach.classify.psosvc import PSOSVC

        return PSOSVC
    raise AttributeError(f"module 'tennis_coach.classify' has no attribute {name!r}")
