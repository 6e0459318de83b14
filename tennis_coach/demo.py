"""The demo's rendered strokes and their experts' reference library (`tennis-coach demo`).

No footage is needed. Nine rendered forehands with natural variation (swing and knee amplitudes,
place in the frame) are the experts of a small reference library, built with the same code as
`tennis-coach reference build`. Then two clips are rendered to video and analyzed through the
whole pipeline (region growing, BlazePose, angles, segmentation, classifier, correction): a good
forehand and the same forehand with the knees kept straight. Both scores and the advice are
printed; the fault must be named ("... knee ... straighter than the target, bend it more").
"""

from __future__ import annotations

from functools import lru_cache

from tennis_coach.classify.helpers import helper_models
from tennis_coach.correction.build import expert_windows
from tennis_coach.correction.reference import ReferenceLibrary, build_library
from tennis_coach.synth import StrokeParams, stroke_truth

EXPERT_VARIANTS = [StrokeParams(swing_scale=swing, knee_scale=knee, position=(x, 0.5), seed=k)
                   for k, (swing, knee, x) in enumerate(
                       [(0.9, 0.9, 0.45), (1.0, 1.0, 0.5), (1.1, 1.1, 0.55), (0.95, 1.1, 0.5),
                        (1.05, 0.9, 0.48), (1.0, 1.2, 0.52), (0.9, 1.0, 0.5), (1.1, 0.95, 0.47),
                        (1.0, 0.85, 0.53)])]
GOOD = StrokeParams(swing_scale=1.0, knee_scale=1.05, seed=11)
STIFF_KNEES = StrokeParams(swing_scale=1.0, knee_scale=0.0, seed=11)


@lru_cache(maxsize=1)
def demo_library() -> ReferenceLibrary:
    """The rendered experts' forehand reference (their exact joints, as a club's expert file),
    built once per process: treat it as read-only."""
    _, contacts = helper_models(False)  # the shipped contact model, loaded once
    windows = [expert_windows(stroke_truth(params), f"rendered expert {k + 1}", "right",
                              contact_model=contacts)["image"]
               for k, params in enumerate(EXPERT_VARIANTS)]
    return build_library({"forehand": windows}, {"name": "rendered experts (demo)"})
