"""Stroke classification: the PSO-tuned SVM (`PSOSVC`), training and evaluation, a torch baseline.

`psosvc` holds the estimator, `training` the dataset discovery, pose caching, the fold scheme and
the model card, `sequence_model` an optional torch 1D-CNN (imports torch only when used).
"""

from tennis_coach.classify.psosvc import PSOSVC

__all__ = ["PSOSVC"]
