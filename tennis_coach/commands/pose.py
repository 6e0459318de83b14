"""`tennis-coach pose`: a clip's keypoints (JSON, CSV, raw), joint angles with velocities, the
angle plot, a summary (and an annotated video), written in the output folder together."""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from tennis_coach.errors import InputError, warn
from tennis_coach.files import OutputSet, check_output_dir, output_stem, write_atomic
from tennis_coach.pipeline import (ALREADY_CLEANED, KEYPOINT_SUFFIXES, PoseOptions, PoseResult,
                                   PoseRun, angles_from_skeleton, at_real_time,
                                   detection_warning, load_skeleton, release_chunks,
                                   short_clip_warning)

# What `pose` writes for a clip `<stem>.mp4`: output key -> file name suffix.
POSE_OUTPUTS = {
    "keypoints_json": ".keypoints.json", "keypoints_csv": ".keypoints.csv",
    "raw_keypoints_json": ".raw_keypoints.json", "angles_csv": ".angles.csv",
    "angles_png": ".angles.png", "video": ".annotated.mp4", "summary": ".summary.json",
}


def run(args: argparse.Namespace) -> None:
    options = PoseOptions.from_config(
        args.config,
        start_frame=args.start,
        end_frame=args.end,
        cutoff_hz=args.cutoff_hz,
        handedness=args.handedness,
        slow_motion=None if args.slow_motion == "auto" else args.slow_motion,
        use_crop=False if args.no_crop else None,
        player=args.player, workers=args.workers, keep_cache=args.keep_cache or None,
        scheduler=args.scheduler,
    )
    run_pose_command(args.clip, args.outdir, options, write_video=args.video,
                     progress=not args.quiet, auto_slow_motion=args.slow_motion == "auto")


def run_pose_command(clip: Path, outdir: Path, options: PoseOptions, write_video: bool = False,
                     progress: bool = True, auto_slow_motion: bool = False) -> dict[str, Any]:
    """Keypoints, angles, plot (and an annotated video) in `outdir`.

    With `auto_slow_motion` the clip's slow-motion factor is the one its ball's fall gives
    (`tennis_coach.slow_motion`; a video only). The outputs replace those of an earlier run on
    the same clip all together (`OutputSet`).
    """
    clip = Path(clip)
    if write_video and clip.suffix.lower() in KEYPOINT_SUFFIXES:
        raise InputError(clip, "--video needs a video input, not a keypoint file")
    if auto_slow_motion:
        from tennis_coach.slow_motion import check_measurable_input, estimate_slow_motion

        check_measurable_input(clip)
    check_output_dir(outdir)
    raw, run = load_skeleton(clip, replace(options, slow_motion=1.0) if auto_slow_motion
                             else options, progress)
    estimate = None
    if auto_slow_motion:
        estimate = estimate_slow_motion(clip, raw, start_frame=options.start_frame,
                                        end_frame=options.end_frame,
                                        max_side_px=options.max_side_px)
        raw = at_real_time(raw, estimate.factor)  # a faster rate: the cutoff stays valid
    result = angles_from_skeleton(raw, options)
    stem = output_stem(clip)
    with OutputSet(outdir, replaces=[f"{stem}{suffix}" for suffix in POSE_OUTPUTS.values()]) as outputs:
        files = write_pose_outputs(result, outputs, stem)
        if write_video:
            from tennis_coach.report.annotated_video import write_annotated_video

            name = f"{stem}.annotated.mp4"
            write_annotated_video(clip, result, run.boxes_px, options, outputs.path(name))
            files["video"] = str(outputs.final(name))
        summary = _summary(clip, result, run, files)
        if estimate is not None:
            summary["slow_motion_estimate"] = estimate.to_dict()
        name = f"{stem}.summary.json"
        write_atomic(outputs.path(name), json.dumps(summary, indent=2))
    release_chunks(clip, options)  # the run is complete: a long clip's chunks go
    if summary["warning"]:
        warn(clip, summary["warning"])
    _print_summary(summary)
    return summary


def write_pose_outputs(result: PoseResult, outputs: OutputSet, stem: str) -> dict[str, str]:
    """Keypoints (JSON, CSV), angles CSV with velocities, and the angle plot (none for a clip
    too short for curves, `short_clip_warning`), into `outputs`; returns their final paths."""
    from tennis_coach.report.angles_plot import plot_angles

    names = {key: f"{stem}{suffix}" for key, suffix in POSE_OUTPUTS.items()}
    result.cleaned.save(outputs.path(names["keypoints_json"]))
    result.cleaned.save(outputs.path(names["keypoints_csv"]))
    result.raw.save(outputs.path(names["raw_keypoints_json"]))
    table = result.angles.merge(result.velocities, on="time_s")
    table.insert(0, "frame", result.cleaned.frame_index)  # the source video's frame numbers
    write_atomic(outputs.path(names["angles_csv"]), table.to_csv(index=False, float_format="%.3f"))
    written = ["keypoints_json", "keypoints_csv", "raw_keypoints_json", "angles_csv"]
    if short_clip_warning(result.cleaned.n_frames) is None:
        plot_angles(result.angles, result.handedness, outputs.path(names["angles_png"]),
                    title=plot_title(stem))
        written.append("angles_png")
    return {key: str(outputs.final(names[key])) for key in written}


def plot_title(text: str) -> str:
    """`text` as matplotlib draws it: `$` escaped (no mathtext), glyphs the font lacks as `?`."""
    from matplotlib import font_manager, ft2font

    font = ft2font.FT2Font(font_manager.findfont(font_manager.FontProperties()))
    return "".join("?" if not font.get_char_index(ord(c)) else "\\$" if c == "$" else c
                   for c in text)


def _summary(clip: Path, result: PoseResult, run: PoseRun | None, files: dict) -> dict[str, Any]:
    summary: dict[str, Any] = {
        "input": str(clip), "frames": result.raw.n_frames, "fps": result.raw.fps,
        "frames_with_skeleton": int(result.raw.detected().sum()),
        "warning": (detection_warning(int(result.raw.detected().sum()), result.raw.n_frames)
                    or short_clip_warning(result.raw.n_frames)),
        "handedness": result.handedness, "cleaning": asdict(result.report),
        "cleaning_summary": (ALREADY_CLEANED if result.raw.cleaned else result.report.summary()),
        "files": files,
    }
    if run is not None:
        summary.update({
            "elapsed_s": round(run.elapsed_s, 3),
            "frames_per_s": round(run.n_frames / run.elapsed_s, 2) if run.elapsed_s else None,
            "pose_on_crop_fraction": round(float(run.used_crop.mean()), 4),
            "foreground_ms_median": (round(float(np.median(run.foreground_ms)), 3)
                                     if run.foreground_ms.size else None),
            "variable_frame_rate": run.variable_frame_rate,
            "player_followed": run.player or "the player found by region growing (full size)",
        })
    return summary


def _print_summary(summary: dict[str, Any]) -> None:
    print(f"{summary['input']}: {summary['frames_with_skeleton']}/{summary['frames']} frames with "
          f"a skeleton, {summary['handedness']}-handed; {summary['cleaning_summary']}")
    estimate = summary.get("slow_motion_estimate")
    if estimate:
        print(f"  slow motion x{estimate['factor']:g} from the ball's fall" if estimate["measured"]
              else "  no ball flight to measure: real time assumed")
    for name, path in summary["files"].items():
        print(f"  {name:>18}: {path}")
