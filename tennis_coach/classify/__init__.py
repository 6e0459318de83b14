"""Stroke classification: the PSO-tuned SVM (`PSOSVC`) in the default ensemble, training and
evaluation, the hand and contact models.

`psosvc` holds the estimator, `ensemble` the default model (PSOSVC, extra trees and the 1D-CNN of
`sequence_model`, which needs torch to train only), `training` the dataset discovery, pose
caching, the fold scheme and the model card, `handedness` and `contact` the models learned from
by-eye labels.
"""

from tennis_coach.classify.psosvc import PSOSVC

__all__ = ["PSOSVC"]
