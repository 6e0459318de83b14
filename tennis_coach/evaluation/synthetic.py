"""A synthetic class for the tests and the notebook: rendered students, no footage.

Each student is the rendered forehand of `tennis_coach.synth` with their own swing, place in the
frame and background; "before" keeps the knees nearly straight (the demo's fault) and swings
short, "after" swings and bends the knees as the rendered experts do. The reference is the
demo's library of nine rendered experts (`demo.demo_library`), written beside the roster; clips
are keypoint files (`.truth.json`: exact joints, no pose model needed, nothing drawn) or, with
`video=True`, rendered videos (with their truth, masks and angles beside them).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from tennis_coach.files import write_atomic
from tennis_coach.synth import StrokeParams, render_stroke, stroke_truth, write_clip

# per student: (swing, knee scale) before, (swing, knee scale) after, x position in the frame
STUDENTS = [((0.6, 0.0), (1.0, 1.0), 0.5), ((0.65, 0.2), (1.05, 1.05), 0.45),
            ((0.7, 0.1), (0.95, 0.95), 0.55), ((0.6, 0.3), (1.0, 1.1), 0.5),
            ((0.75, 0.0), (1.05, 1.0), 0.48), ((0.7, 0.25), (1.0, 0.9), 0.52)]
LIBRARY_NAME = "rendered_experts.json"
ROSTER_NAME = "roster.csv"


def write_synthetic_class(folder: str | Path, n_students: int = 3, video: bool = False,
                          one_session_students: int = 1) -> Path:
    """Render `n_students` (<= 6): the first ones with a before and an after session, the last
    `one_session_students` with "after" only; write their clips, the reference library and
    `roster.csv` (with `stroke` = forehand); returns the roster's path."""
    from tennis_coach.demo import demo_library

    if not 1 <= n_students <= len(STUDENTS):
        raise ValueError(f"n_students must be within 1-{len(STUDENTS)}, got {n_students}")
    folder = Path(folder)
    demo_library().save(folder / LIBRARY_NAME)
    rows = []
    for k, (before, after, x) in enumerate(STUDENTS[:n_students]):
        student = f"student{k + 1:02d}"
        sessions = {"after": after} if k >= n_students - one_session_students else \
            {"before": before, "after": after}
        for session, (swing, knees) in sessions.items():
            params = StrokeParams(swing_scale=swing, knee_scale=knees, position=(x, 0.5),
                                  seed=20 + k)
            stem = folder / student / f"{session}_forehand"
            if video:
                clip = write_clip(render_stroke(params), stem)["video"].relative_to(folder)
            else:
                stem.parent.mkdir(parents=True, exist_ok=True)
                truth = stroke_truth(params).save(stem.with_name(stem.name + ".truth.json"))
                clip = truth.relative_to(folder)
            rows.append({"student": student, "clip": clip.as_posix(), "session": session,
                         "stroke": "forehand", "handedness": "right"})
    return write_roster(folder / ROSTER_NAME, rows)


def write_roster(path: str | Path, rows: list[dict[str, object]]) -> Path:
    """Write rows (dicts with the same keys) as a roster CSV, atomically."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_atomic(path, buffer.getvalue())
    return Path(path)
