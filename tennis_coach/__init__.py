"""tennis_coach: from a video of a tennis player to stroke class, scores and joint-by-joint advice.

Stages, one module each: `video` (frames), `foreground` (region growing), `pose` (skeleton),
`kinematics` (joint angles), `features` and `classify` (PSO-tuned SVM), `segment` (strokes in a
clip), `analysis` (`tennis_coach.analyze(path)`), `control` (exoskeleton-style tracking model),
`synth` (rendered test clips), `evaluation` (a whole class on Dask:
`tennis_coach.evaluate(roster, outdir)`). Heavy dependencies (mediapipe, torch, matplotlib,
dask) are imported only where used.
"""

from typing import Any

from tennis_coach.errors import InputError
from tennis_coach.version import __version__

__all__ = ["InputError", "__version__", "analyze", "evaluate"]


def __getattr__(name: str) -> Any:
    """`tennis_coach.analyze` and `tennis_coach.evaluate` are imported on first use, so
    `import tennis_coach` stays light."""
    if name == "analyze":
        from tennis_coach.analysis import analyze

        globals()["analyze"] = analyze
        return analyze
    if name == "evaluate":
        from tennis_coach.evaluation import evaluate

        globals()["evaluate"] = evaluate
        return evaluate
    raise AttributeError(f"module 'tennis_coach' has no attribute {name!r}")
