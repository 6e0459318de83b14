"""tennis_coach: from a video of a tennis player to stroke class, scores and joint-by-joint advice.

Stages, one module each: `video` (frames), `foreground` (region growing), `pose` (skeleton),
`kinematics` (joint angles), `control` (exoskeleton-style tracking model), `synth` (rendered test
clips). Heavy dependencies (mediapipe, torch, matplotlib) are imported only where used.
"""

from tennis_coach.errors import InputError

__version__ = "0.1.0"
__all__ = ["InputError", "__version__"]
