"""Command-line interface: `tennis-coach demo | pose | simulate ...`: the parser, and the
dispatch to the command's module in `tennis_coach.commands`.

A command's module is imported only when it runs, so that `tennis-coach --help` starts fast
(no mediapipe, torch or matplotlib at start-up). Every user-facing failure is one line on stderr
and exit code 2; `--debug` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import logging
import sys
from pathlib import Path
from collections.abc import Callable
from typing import NoReturn

from tennis_coach.version import __version__
from tennis_coach.errors import LOGGER, InputError

EXIT_INPUT_ERROR = 2
EXIT_INTERNAL_ERROR = 1
DEBUG_HELP = "show the traceback of an error"
PLAYER_HELP = ("near: the near player on an upscaled crop (filmed from afar, among line judges "
               "and ball kids); far: the far player; auto: the near player when the player "
               "found is small (default)")
QUIET_HELP = "print nothing but errors (no progress bar, summary or warnings)"


def _add_pose_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--start", type=int, default=0, help="first frame to process (default 0)")
    parser.add_argument("--end", type=int, default=None, help="frame to stop before (default: last)")
    parser.add_argument("--cutoff-hz", type=float, default=None,
                        help="Butterworth low-pass cutoff for keypoints (default from config, 6 Hz)")
    hand = parser.add_mutually_exclusive_group()
    hand.add_argument("--left-handed", dest="handedness", action="store_const", const="left",
                      help="the player is left-handed (default: detected from wrist speed)")
    hand.add_argument("--right-handed", dest="handedness", action="store_const", const="right",
                      help="the player is right-handed (default: detected from wrist speed)")
    parser.add_argument("--slow-motion", type=_factor_or_auto, default=None, metavar="FACTOR",
                        help="the clip plays FACTOR times slower than real time (e.g. 4), or "
                             "auto: the factor the ball's fall gives")
    parser.add_argument("--no-crop", action="store_true",
                        help="run the pose model on full frames instead of the player crop")
    parser.add_argument("--player", choices=["auto", "near", "far"], default=None,
                        help=PLAYER_HELP)
    parser.add_argument("--video", action="store_true", help="also write an annotated MP4")
    parser.add_argument("--config", type=Path, default=None, help="TOML file overriding defaults")


def _add_chunk_options(parser: argparse.ArgumentParser) -> None:
    """--workers, --keep-cache and --scheduler: how a long clip's pose runs in chunks."""
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes for a long clip's pose, run in chunks "
                             "(default: one per core)")
    parser.add_argument("--keep-cache", action="store_true",
                        help="keep a long clip's finished chunks after the run (default: "
                             "removed when it completes; a killed run resumes from them)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="run a long clip's chunks as tasks on this Dask scheduler (its "
                             "workers must read the clip at the same path)")


def _factor_or_auto(text: str) -> float | str:
    """--slow-motion's value: "auto" or a number (checked with the other pose options)."""
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or auto, got {text!r}") from None


def _add_common_options(parser: argparse.ArgumentParser) -> None:
    """--debug and --quiet on every subcommand, nested ones too (given after its name)."""
    for action in parser._actions:  # argparse keeps its subparsers only there
        if isinstance(action, argparse._SubParsersAction):
            for subparser in action.choices.values():
                if "--debug" not in subparser._option_string_actions:
                    subparser.add_argument("--debug", action="store_true",
                                           default=argparse.SUPPRESS, help=DEBUG_HELP)
                if "--quiet" not in subparser._option_string_actions:
                    subparser.add_argument("--quiet", action="store_true", help=QUIET_HELP)
                _add_common_options(subparser)


def _add_label_training_options(parser: argparse.ArgumentParser) -> None:
    """-o/--output, --root and --cache-dir of `handedness train` and `contact train`."""
    parser.add_argument("-o", "--output", type=Path, required=True,
                        help="model file to write (.skops); its card goes beside it")
    parser.add_argument("--root", type=Path, default=None,
                        help="folder the CSV's files are relative to (default: the CSV's)")
    parser.add_argument("--cache-dir", type=Path, default=Path(".cache"),
                        help="where pose results of videos are cached (default .cache)")


def _add_dataset_arguments(parser: argparse.ArgumentParser, clips: str, output: str) -> None:
    """DATA (class-named subfolders), -o/--output and --cache-dir of `train` and `reference build`."""
    parser.add_argument("data", type=Path, help=f"folder of class-named subfolders of {clips}")
    parser.add_argument("-o", "--output", type=Path, required=True, help=output)
    parser.add_argument("--cache-dir", type=Path, default=Path(".cache"),
                        help="where pose results of videos are cached (default .cache)")


class _OneLineParser(argparse.ArgumentParser):
    """A usage mistake is one error line too (argparse prints the whole usage first)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"tennis-coach: error: {message} (see `{self.prog} --help`)\n")


def _build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog="tennis-coach",
        description="Tennis stroke analysis from video: skeleton, joint angles, correction.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("--debug", action="store_true", help=DEBUG_HELP)
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="render a synthetic stroke clip and run the pipeline on it")
    demo.add_argument("-o", "--outdir", type=Path, default=Path("demo_out"),
                      help="output folder (default demo_out)")

    pose = sub.add_parser("pose", help="video or keypoint file -> keypoints, joint angles, plot")
    pose.add_argument("clip", type=Path, help="video file, or a keypoint file (JSON/CSV)")
    pose.add_argument("-o", "--outdir", type=Path, required=True, help="output folder")
    _add_pose_options(pose)
    _add_chunk_options(pose)

    sim = sub.add_parser("simulate", help="reproduce the paper's tracking-model figures")
    sim.add_argument("--figure", choices=["2", "3", "4", "8", "9", "10", "all"], default="all",
                     help="which of the paper's figures (default all)")
    sim.add_argument("-o", "--outdir", type=Path, required=True, help="output folder")
    sim.add_argument("--config", type=Path, default=None, help="TOML file of model parameters")

    train = sub.add_parser("train", help="train the stroke classifier on class-named subfolders")
    _add_dataset_arguments(train, "clips or keypoint files", "model file to write (.skops)")
    train.add_argument("--blocks", type=int, default=5,
                       help="CV folds: blocks of consecutive clip numbers per class (default 5)")
    train.add_argument("--particles", type=int, default=10, help="PSO particles (default 10)")
    train.add_argument("--iterations", type=int, default=10, help="PSO iterations (default 10)")
    train.add_argument("--cnn-epochs", type=int, default=150,
                       help="training epochs of the 1D-CNN member (default 150)")
    train.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    train.add_argument("--extra-shots", type=Path, metavar="DIR",
                       help="also train on match shots in DIR/<match>/shots/<class>_NNN.csv "
                            "(keypoints_movenet: the broadcast view from behind); never in a "
                            "test fold")
    train.add_argument("--shots-per-match", type=int, default=4, metavar="N",
                       help="with --extra-shots: N shots of each class from every match "
                            "(default 4)")

    analyze = sub.add_parser("analyze", help="find every stroke in a clip and name it")
    analyze.add_argument("clip", type=Path, help="video file, or a keypoint file (JSON/CSV)")
    analyze.add_argument("-o", "--outdir", type=Path, required=True, help="output folder")
    analyze.add_argument("--model", type=Path, default=None,
                         help="stroke model file (default: the shipped strokes7 model)")
    analyze.add_argument("--slow-motion", type=_factor_or_auto, default=None, metavar="FACTOR",
                         help="the clip plays FACTOR times slower than real time (e.g. 4), or "
                              "auto: the factor the ball's fall gives (default: real time, with "
                              "a warning when the ball falls as in slow motion)")
    analyze_hand = analyze.add_mutually_exclusive_group()
    analyze_hand.add_argument("--left-handed", dest="handedness", action="store_const",
                              const="left", help="the player is left-handed (default: read "
                                                 "from the strokes by the hand model)")
    analyze_hand.add_argument("--right-handed", dest="handedness", action="store_const",
                              const="right", help="the player is right-handed (default: read "
                                                  "from the strokes by the hand model)")
    analyze.add_argument("--hand-model", type=Path, default=None,
                         help="hand model file (default: the shipped one; see `tennis-coach "
                              "handedness train`)")
    analyze.add_argument("--contact-model", type=Path, default=None,
                         help="contact model file (default: the shipped one; see `tennis-coach "
                              "contact train`)")
    analyze.add_argument("--no-crop", action="store_true",
                         help="run the pose model on full frames instead of the player crop")
    analyze.add_argument("--player", choices=["auto", "near", "far"], default=None,
                         help=PLAYER_HELP)
    analyze.add_argument("--config", type=Path, default=None, help="TOML file overriding defaults")
    analyze.add_argument("--reference", type=Path, default=None,
                         help="expert reference library (default: the shipped strokes7 experts)")
    analyze.add_argument("--mode", choices=["passive", "active"], default=None,
                         help="tracking-model mode of the target: passive = the expert reference "
                              "(stiff), active = yields towards the student (default passive)")
    analyze.add_argument("--body-mass-kg", type=float, default=None,
                         help="the student's body mass for the tracking model (default 70)")
    analyze.add_argument("--stroke", default=None, metavar="CLASS",
                         help="score against this class's reference (e.g. forehand) instead of "
                              "the classifier's label")
    analyze.add_argument("--no-correction", action="store_true",
                         help="only find and name the strokes: no scores or advice")
    analyze.add_argument("--report", action="store_true",
                         help="also write <clip>.report.html (self-contained, opens offline)")
    analyze.add_argument("--video", action="store_true",
                         help="also write <clip>.annotated.mp4 with the target posture drawn")
    _add_chunk_options(analyze)

    evaluate = sub.add_parser(
        "evaluate", help="every clip of a class: Table 1, Table 2, class report (on Dask)")
    evaluate.add_argument("roster", type=Path,
                          help="roster CSV (student, clip, session[, stroke, handedness, "
                               "slow_motion, body_mass_kg]) or a folder of student folders")
    evaluate.add_argument("-o", "--outdir", type=Path, required=True, help="output folder")
    evaluate.add_argument("--workers", type=int, default=None,
                          help="local worker processes (default: one per core)")
    evaluate.add_argument("--scheduler", default=None, metavar="ADDRESS",
                          help="submit to this Dask scheduler instead of a local cluster")
    evaluate.add_argument("--model", type=Path, default=None,
                          help="stroke model file (default: the shipped strokes7 model)")
    evaluate.add_argument("--reference", type=Path, default=None,
                          help="expert reference library (default: the shipped strokes7 experts)")
    evaluate.add_argument("--config", type=Path, default=None,
                          help="TOML file overriding defaults")
    evaluate.add_argument("--mode", choices=["passive", "active"], default=None,
                          help="tracking-model mode of the target (default passive)")
    evaluate.add_argument("--body-mass-kg", type=float, default=None,
                          help="body mass of students without one in the roster (default 70)")
    evaluate.add_argument("--missing-ok", action="store_true",
                          help="a missing clip gets its row with the reason instead of "
                               "refusing the roster")

    serve = sub.add_parser(
        "serve", help="the coach's web app: classes, clip uploads, scores, advice, progress")
    serve.add_argument("--data", type=Path, default=Path("tennis-coach-data"),
                       help="folder of the database and files (default ./tennis-coach-data)")
    serve.add_argument("--port", type=int, default=8000, help="port (default 8000; 0: any free)")
    serve.add_argument("--host", default="127.0.0.1",
                       help="address to listen on (default 127.0.0.1: this machine only; "
                            "another needs --token)")
    serve.add_argument("--token", default=None,
                       help="secret every request must carry (the printed link does)")
    serve.add_argument("--workers", type=int, default=None,
                       help="local worker processes analyzing clips (default: one per core)")
    serve.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="analyze on this Dask scheduler instead of a local cluster")
    serve.add_argument("--max-upload-mb", type=int, default=500,
                       help="largest clip accepted (default 500 MB)")
    serve.add_argument("--demo", action="store_true",
                       help="add the built-in demo class of rendered clips (once)")

    handedness = sub.add_parser("handedness", help="the model that reads the hitting hand")
    handedness_sub = handedness.add_subparsers(dest="handedness_command", required=True)
    hands_train = handedness_sub.add_parser(
        "train", help="train the hand model from clips or keypoint files with their hand")
    hands_train.add_argument("labels", type=Path,
                             help="CSV with columns file, hitting_hand (right/left) and "
                                  "optionally group (kept on one side of each CV fold)")
    _add_label_training_options(hands_train)

    contact = sub.add_parser("contact", help="the model that places the contact frame")
    contact_sub = contact.add_subparsers(dest="contact_command", required=True)
    contact_train = contact_sub.add_parser(
        "train", help="train the contact model from clips or keypoint files with their contact")
    contact_train.add_argument("labels", type=Path,
                               help="CSV with columns file, contact_frame (decoded frame, from "
                                    "0) and optionally group (kept on one side of each CV fold)")
    _add_label_training_options(contact_train)

    reference = sub.add_parser("reference", help="expert reference libraries")
    reference_sub = reference.add_subparsers(dest="reference_command", required=True)
    build = reference_sub.add_parser(
        "build", help="build a reference library from class subfolders of expert clips")
    _add_dataset_arguments(build, "expert clips or keypoint files",
                           "library file to write (.json); its card goes beside it (.card.md)")
    build.add_argument("--view-experts", type=_view_experts, default=0, metavar="N",
                       help="also a reference per (class, camera view) with at least N experts "
                            "of that view (N >= 8; default 0: pooled over every view only, "
                            "which gave the smaller spreads on strokes7, docs/correction.md)")
    _add_common_options(parser)
    return parser


def _view_experts(text: str) -> int:
    """--view-experts: 0 (off) or at least `MIN_VIEW_EXPERTS`."""
    from tennis_coach.correction.reference import MIN_VIEW_EXPERTS

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value != 0 and value < MIN_VIEW_EXPERTS:
        raise argparse.ArgumentTypeError(f"must be 0 (off) or at least {MIN_VIEW_EXPERTS}, "
                                         f"got {value}")
    return value


# The command's module in `tennis_coach.commands` and its function, imported when it runs.
COMMANDS = {"demo": ("demo", "run"), "pose": ("pose", "run"), "simulate": ("simulate", "run"),
            "train": ("train", "run"), "analyze": ("analyze", "run"),
            "evaluate": ("evaluate", "run"), "serve": ("serve", "run"),
            "handedness": ("train", "run_hands"), "contact": ("train", "run_contacts"),
            "reference": ("reference", "run")}


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse an unusable output folder (or the folder of an output file) before any work."""
    from tennis_coach.files import check_output_dir

    if getattr(args, "outdir", None) is not None:
        check_output_dir(args.outdir)
    if getattr(args, "output", None) is not None:
        if args.output.is_dir():
            raise InputError(args.output, "is a folder, expected a file name")
        check_output_dir(args.output.parent)


@contextlib.contextmanager
def _show_warnings(quiet: bool):
    """Warnings of the `tennis_coach` logger as one stderr line each (none with --quiet) while
    the command runs; the logger is given back as it was (`main` may be called in-process)."""
    saved = (LOGGER.handlers[:], LOGGER.propagate, LOGGER.level)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("tennis-coach: warning: %(message)s"))
    LOGGER.handlers[:] = [handler]
    LOGGER.propagate = False
    LOGGER.setLevel(logging.ERROR if quiet else logging.WARNING)
    try:
        yield
    finally:
        LOGGER.handlers[:], LOGGER.propagate = saved[0], saved[1]
        LOGGER.setLevel(saved[2])


def _command(name: str) -> Callable[[argparse.Namespace], None]:
    """The function that runs command `name`, from its module in `tennis_coach.commands`."""
    module, function = COMMANDS[name]
    return getattr(importlib.import_module(f"tennis_coach.commands.{module}"), function)


def main(argv: list[str] | None = None) -> int:
    args = _build_parser().parse_args(argv)
    with _show_warnings(args.quiet):
        return _run(args)


def _run(args: argparse.Namespace) -> int:
    """The command, with every failure turned into one line and an exit code."""
    try:
        with (contextlib.redirect_stdout(io.StringIO()) if args.quiet
              else contextlib.nullcontext()):
            _check_outputs(args)
            _command(args.command)(args)
    except InputError as error:
        if args.debug:
            raise
        print(f"tennis-coach: error: {error}", file=sys.stderr)
        return EXIT_INPUT_ERROR
    except KeyboardInterrupt:
        print("tennis-coach: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # a bug, not bad input: still one line unless --debug
        if args.debug:
            raise
        print(f"tennis-coach: internal error: {type(error).__name__}: {error} "
              f"(run with --debug for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL_ERROR
    return 0


if __name__ == "__main__":
    sys.exit(main())
