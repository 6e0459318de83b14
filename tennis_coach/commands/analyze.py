"""`tennis-coach analyze`: every stroke of a clip named and scored, printed, and written as
`<clip>.analysis.json` (with `--report` the HTML page, with `--video` the annotated MP4)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from tennis_coach.analysis import AnalysisResult, analyze
from tennis_coach.correction.config import CorrectionConfig, load_correction_config
from tennis_coach.errors import InputError
from tennis_coach.files import output_stem
from tennis_coach.pipeline import KEYPOINT_SUFFIXES, PoseOptions


def run(args: argparse.Namespace) -> None:
    auto = args.slow_motion == "auto"
    options = PoseOptions.from_config(args.config, use_crop=False if args.no_crop else None,
                                      slow_motion=None if auto else args.slow_motion,
                                      handedness=args.handedness, player=args.player,
                                      workers=args.workers, keep_cache=args.keep_cache or None,
                                      scheduler=args.scheduler)
    correction = None if args.no_correction else load_correction_config(
        args.config, mode=args.mode, body_mass_kg=args.body_mass_kg)
    run_analyze_command(args.clip, args.outdir, args.model, options.handedness, options,
                        progress=not args.quiet, reference=args.reference, correction=correction,
                        report=args.report, video=args.video, stroke_class=args.stroke,
                        hand_model=args.hand_model, contact_model=args.contact_model,
                        slow_motion=args.slow_motion)


def run_analyze_command(clip: Path, outdir: Path, model: Path | None, handedness: str,
                        pose_options: Any, progress: bool, reference: Path | None = None,
                        correction: CorrectionConfig | None = CorrectionConfig(),
                        report: bool = False, video: bool = False,
                        stroke_class: str | None = None, hand_model: Path | None = None,
                        contact_model: Path | None = None,
                        slow_motion: float | str | None = None) -> AnalysisResult:
    """Print the strokes, write `<clip>.analysis.json` (and the report page and annotated video
    when asked)."""
    if video and Path(clip).suffix.lower() in KEYPOINT_SUFFIXES:
        raise InputError(clip, "--video needs a video input, not a keypoint file")
    result = analyze(clip, model, handedness, slow_motion, pose_options=pose_options,
                     progress=progress, reference=reference, correction=correction,
                     stroke_class=stroke_class, hand_model=hand_model,
                     contact_model=contact_model)
    stem = output_stem(clip)
    path = result.save(outdir / f"{stem}.analysis.json")
    print(result.summary())
    print(f"wrote {path}")
    if report:  # imported when asked for: the renderers load what analyze does not need
        from tennis_coach.report.html_report import write_report

        print(f"wrote {write_report(result, outdir / f'{stem}.report.html')}")
    if video:
        from tennis_coach.report.annotated_video import write_correction_video

        written = write_correction_video(clip, result, outdir / f"{stem}.annotated.mp4", progress)
        print(f"wrote {written}")
    return result
