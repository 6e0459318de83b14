"""`tennis-coach demo`: a good rendered forehand and the same stroke with a known fault, both
analyzed through the whole pipeline and scored; the scores and the advice printed."""

from __future__ import annotations

import argparse
from pathlib import Path

from tennis_coach.analysis import AnalysisResult, analyze
from tennis_coach.demo import EXPERT_VARIANTS, GOOD, STIFF_KNEES, demo_library
from tennis_coach.synth import render_stroke, write_clip


def run(args: argparse.Namespace) -> None:
    run_demo(args.outdir, progress=not args.quiet)


def run_demo(outdir: Path, progress: bool = True) -> dict[str, AnalysisResult]:
    """Render, analyze and print the good and the faulty forehand; write their analyses."""
    outdir.mkdir(parents=True, exist_ok=True)
    library = demo_library()
    library.save(outdir / "demo_references.json")
    results = {}
    for name, params in (("good_forehand", GOOD), ("stiff_knees_forehand", STIFF_KNEES)):
        paths = write_clip(render_stroke(params), outdir / name)
        result = analyze(paths["video"], handedness="right", reference=library,
                         stroke_class="forehand", progress=progress)
        result.save(outdir / f"{name}.analysis.json")
        results[name] = result
        print(result.summary())
    good, faulty = (_score(results[k]) for k in ("good_forehand", "stiff_knees_forehand"))
    print(f"good forehand {good:.0f}/100, knees kept straight {faulty:.0f}/100 "
          f"(reference: {len(EXPERT_VARIANTS)} rendered experts); files in {outdir}")
    return results


def _score(result: AnalysisResult) -> float:
    scored = [s.correction.assessment.score for s in result.strokes
              if s.correction is not None and s.correction.scored]
    return max(scored) if scored else float("nan")
