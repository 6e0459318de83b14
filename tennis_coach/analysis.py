"""`analyze(path)`: every stroke in a clip or keypoint file, with its span, phases and class.

The skeleton comes from the pose pipeline (video) or from the keypoint file, at real-time frame
rate (`slow_motion`: the clip plays that many times slower, so times in the result are real
seconds; frame numbers are the clip's); the hitting side is
decided once for the whole clip (`handedness`, or read from the strokes by the hand model,
`classify.handedness`, after a first segmentation on the faster wrist's side); strokes are
found by `segment.strokes_in` and each one is classified by the stroke model (default: the shipped
strokes7 model) from the features of its window around contact; of two overheads (serve or
smash) closer than `OVERHEAD_GAP_S`, the first is the toss and take-back of the second and is
dropped (`one_hit_per_overhead`). Each stroke is then corrected
and scored against the expert reference of its class (`tennis_coach.correction`): score, joint
and phase scores, ranked advice, the tracking model's mode and the reference used. A clip too
short to hold a stroke, or with a skeleton in too few frames (`segment.short_clip_reason`), gives
a result without strokes, with the reason (`no_stroke_reason`) and a warning.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tennis_coach.classify.confidence import is_uncertain, likeliest, ranked, uncertain_text
from tennis_coach.correction.chains import StrokeAngles
from tennis_coach.correction.config import CorrectionConfig
from tennis_coach.correction.reference import ReferenceLibrary, default_library_path, load_library
from tennis_coach.deprecation import moved_names
from tennis_coach.errors import InputError, warn
from tennis_coach.features import mirror_pair, stroke_window
from tennis_coach.files import write_atomic
from tennis_coach.kinematics import clean, to_right_handed
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.segment import SegmentConfig, Stroke, short_clip_reason, side_and_strokes

if TYPE_CHECKING:
    from tennis_coach.ball import BallDetections
    from tennis_coach.classify.contact import ContactModel
    from tennis_coach.classify.handedness import HandModel
    from tennis_coach.classify.model_files import StrokeModel
    from tennis_coach.correction.correct import StrokeCorrection

FORK_POSE = True  # run a video's pose in a forked process while this one loads the models
OVERHEADS = ("serve", "smash")
# Nobody hits two overheads this close (real seconds between contacts): the ball must fly to the
# other side and back. Closer ones are one serve or smash found twice, its toss and take-back
# first (a serve in slow motion played at the clip's rate spreads them apart).
OVERHEAD_GAP_S = 2.5

# Moved to the stages they belong to (tennis-coach 0.2).
__getattr__ = moved_names(__name__, {"helper_models": "tennis_coach.classify.helpers"})


@dataclass(frozen=True)
class StrokeResult:
    """One stroke: span (source frames, real seconds), phases, class and class probabilities."""

    index: int
    start_frame: int
    contact_frame: int
    end_frame: int
    start_s: float
    contact_s: float
    end_s: float
    label: str
    probability: float
    probabilities: dict[str, float]
    peak_wrist_speed: float
    phases: list[dict[str, Any]]
    correction: StrokeCorrection | None = None

    @property
    def uncertain(self) -> bool:
        """The stroke model is unsure of the class (`classify.confidence.is_uncertain`)."""
        return is_uncertain(self.probabilities)

    @property
    def likeliest(self) -> list[tuple[str, float]]:
        """The two likeliest classes with their probabilities."""
        return likeliest(self.probabilities)

    def to_dict(self) -> dict[str, Any]:
        from tennis_coach.correction.correct import correction_dict

        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "correction"}
        out["uncertain"] = self.uncertain
        out["likeliest"] = [{"class": name, "probability": p} for name, p in self.likeliest]
        out["correction"] = None if self.correction is None else correction_dict(self.correction)
        return out


@dataclass(frozen=True)
class AnalysisResult:
    """What `analyze` found in one clip."""

    source: str
    fps: float  # real-time frame rate (the clip's times `slow_motion`)
    n_frames: int
    slow_motion: float
    handedness: str
    model: str
    strokes: list[StrokeResult] = field(default_factory=list)
    reference: str = ""
    mode: str = ""
    hand_model: str = ""  # the model that read the hitting side ("" when it was given)
    contact_model: str = ""  # the model that placed the contacts ("" for the speed peaks)
    # the factor the ball's fall gives (`SlowMotionEstimate.to_dict`, with "applied": whether it
    # is the clip's `slow_motion`); None when not measured (a factor was given, or no video)
    slow_motion_estimate: dict[str, Any] | None = None
    # the cleaned skeleton in the clip's own orientation (not mirrored), for drawing; not saved
    skeleton: SkeletonSequence | None = field(default=None, repr=False, compare=False)
    # why no stroke was looked for: the clip is too short to hold one, or its skeleton is seen
    # in too few frames (`segment.short_clip_reason`); "" when they were looked for
    no_stroke_reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        out = {f.name: getattr(self, f.name) for f in fields(self)
               if f.name not in ("strokes", "skeleton")}
        out["strokes"] = [s.to_dict() for s in self.strokes]
        return out

    def save(self, path: str | Path) -> Path:
        """Write `to_dict()` as JSON, atomically."""
        write_atomic(path, json.dumps(self.to_dict(), indent=2))
        return Path(path)

    def summary(self) -> str:
        """A few terminal lines: one per stroke, then the file."""
        lines = [f"{Path(self.source).name}: {len(self.strokes)} stroke(s), "
                 f"{self.handedness}-handed, {self.n_frames} "
                 f"frame{'s' if self.n_frames != 1 else ''} at {self.fps:g} fps"
                 + (f", slow motion x{self.slow_motion:g}" if self.slow_motion != 1 else "")
                 + (" (from the ball's fall)" if (self.slow_motion_estimate or {}).get("applied")
                    and self.slow_motion != 1 else "")]
        for s in self.strokes:
            top = ", ".join(f"{name} {p:.0%}" for name, p in ranked(s.probabilities)[:3])
            lines.append(f"  #{s.index + 1} {s.start_s:6.2f}-{s.end_s:6.2f} s (contact "
                         f"{s.contact_s:.2f} s): {s.label} {s.probability:.0%}   ("
                         + (uncertain_text(s.probabilities) if s.uncertain else top) + ")")
            lines += _correction_lines(s.correction, s.label)
        return "\n".join(lines)


def analyze(path: str | Path, model: StrokeModel | str | Path | None = None,
            handedness: str = "auto", slow_motion: float | str | None = None,
            pose_options: Any = None,
            segment_config: SegmentConfig = SegmentConfig(), progress: bool = False,
            reference: ReferenceLibrary | str | Path | None = None,
            correction: CorrectionConfig | None = CorrectionConfig(),
            stroke_class: str | None = None,
            hand_model: HandModel | str | Path | bool | None = None,
            contact_model: ContactModel | str | Path | bool | None = None) -> AnalysisResult:
    """Find, classify and score every stroke of a video or keypoint file.

    `slow_motion` (default: that of `pose_options`, else 1) says how many times slower than
    real time the clip plays; "auto" takes the factor the ball's fall gives
    (`tennis_coach.slow_motion`; a video only). Without a factor, a video's ball is measured too
    and a warning says when the clip seems to play slowed. `pose_options` is a
    `pipeline.PoseOptions`; `reference` is a library or its file (default: the shipped one);
    `correction=None` skips the scores; `stroke_class` scores every stroke against that
    class's reference (the coach knows which stroke was filmed) instead of the classifier's
    label. With `handedness` "auto" the hitting
    side is read from the strokes by `hand_model` (a `HandModel` or its file; default: the
    shipped one; False: the faster wrist's side only), after a first segmentation on the
    faster wrist's side. Each stroke's contact is then the frame `contact_model` finds most
    likely (a `ContactModel` or its file; default: the shipped one; False: the segmenter's
    wrist-speed peak).
    """
    from tennis_coach.pipeline import (KEYPOINT_SUFFIXES, PoseOptions, at_real_time,
                                       check_clip, release_chunks)
    from tennis_coach.slow_motion import check_measurable_input, factor_from_balls

    options = pose_options or PoseOptions()
    auto = slow_motion == "auto"
    if auto:
        check_measurable_input(path)
    if slow_motion is not None:
        options = replace(options, slow_motion=1.0 if auto else slow_motion)
    if not options.slow_motion > 0:
        raise InputError(None, f"slow_motion must be positive, got {options.slow_motion}")
    measure_ball = auto or (slow_motion is None and options.slow_motion == 1.0
                            and Path(path).suffix.lower() not in KEYPOINT_SUFFIXES)
    if handedness not in ("auto", "right", "left"):
        raise InputError(None, f"handedness must be auto, right or left, got {handedness!r}")
    check_clip(path)
    library, reference_name = _library(reference) if correction else (None, "")
    if library is not None and stroke_class is not None and library.get(stroke_class) is None:
        raise InputError(None, f"no reference for stroke class {stroke_class!r} in the library "
                               f"(it has {', '.join(library.classes)})")
    _check_model_paths(model, hand_model, contact_model)
    skeleton, (stroke_model, correct_stroke, hands, contacts), balls = _skeleton_and_models(
        path, options, progress, model, library is not None,
        (hand_model if handedness == "auto" else False, contact_model), measure_ball)
    estimate = None if balls is None else factor_from_balls(balls, skeleton)
    if estimate is not None and estimate.slowed:
        if auto:
            options = replace(options, slow_motion=estimate.factor)
            skeleton = at_real_time(skeleton, estimate.factor)
        else:
            warn(path, f"the ball falls as in a clip played about {estimate.factor:g} times "
                       f"slower than real time: if it is slow motion, run again with "
                       f"--slow-motion auto (or --slow-motion {estimate.factor:g})")
    decoded_frames = skeleton.n_frames
    too_short = short_clip_reason(skeleton, segment_config, options.slow_motion != 1)
    skeleton = skeleton.uniform()  # variable frame rate: a regular grid, source frame numbers
    cleaned = (skeleton if skeleton.cleaned  # `pose` output: cleaning it again would change it
               else clean(skeleton, stroke_model.feature_config.kinematics)[0])
    if too_short:  # the stages below need more frames: no stroke to look for
        warn(path, too_short)
        release_chunks(path, options)
        return AnalysisResult(
            str(path), skeleton.fps, decoded_frames, options.slow_motion,
            to_right_handed(cleaned, handedness)[1],
            str(stroke_model.info.get("name", "stroke model")), reference=reference_name,
            mode=correction.mode if correction else "",
            slow_motion_estimate=None if estimate is None else {**estimate.to_dict(),
                                                                 "applied": auto},
            skeleton=cleaned, no_stroke_reason=too_short)
    side, prepared, strokes = side_and_strokes(skeleton, cleaned, handedness, hands,
                                               segment_config)
    results = [_classify(skeleton, stroke, k, stroke_model) for k, stroke in enumerate(strokes)]
    results, strokes = one_hit_per_overhead(results, strokes, prepared.fps)
    if contacts is not None:  # after classifying: the stroke model reads speed-peak windows
        strokes = contacts.refine(prepared, strokes, segment_config)
    results = [replace(result, **_span(stroke, prepared))
               for result, stroke in zip(results, strokes)]
    if library is not None:
        angles = StrokeAngles.from_skeleton(prepared, side)
        results = [replace(result, correction=correct_stroke(
            prepared, stroke, stroke_class or result.label, side, library, correction,
            reference_name, angles, None if stroke_class else result.probabilities))
            for result, stroke in zip(results, strokes)]
    release_chunks(path, options)  # the run is complete: a long clip's chunks go
    return AnalysisResult(str(path), skeleton.fps, decoded_frames, options.slow_motion, side,
                          str(stroke_model.info.get("name", "stroke model")), results,
                          reference_name, correction.mode if correction else "",
                          _model_name(hands), _model_name(contacts),
                          None if estimate is None else {**estimate.to_dict(), "applied": auto},
                          cleaned)


def _model_name(model: Any) -> str:
    """The name a hand or contact model's card gives it ("" for none)."""
    return "" if model is None else str(model.info.get("name", type(model).__name__))


def _classify(skeleton: SkeletonSequence, stroke: Stroke, index: int, model: StrokeModel
              ) -> StrokeResult:
    """Class probabilities of one stroke from the features of its window around contact.

    The model averages over the stroke and its mirror image, so the hitting side found for
    segmentation does not change the class.
    """
    window, contact = stroke_window(skeleton, stroke.contact, model.feature_config)
    proba = model.predict_proba(mirror_pair(window, contact, model.feature_config))
    best = int(np.argmax(proba))
    span = stroke.to_dict(skeleton)
    return StrokeResult(
        index=index, start_frame=span["start_frame"], contact_frame=span["contact_frame"],
        end_frame=span["end_frame"], start_s=span["start_s"], contact_s=span["contact_s"],
        end_s=span["end_s"], label=model.classes[best], probability=round(float(proba[best]), 4),
        probabilities={c: round(float(p), 4) for c, p in zip(model.classes, proba)},
        peak_wrist_speed=span["peak_wrist_speed"], phases=span["phases"])


def one_hit_per_overhead(results: list[StrokeResult], strokes: list[Stroke], fps: float
                         ) -> tuple[list[StrokeResult], list[Stroke]]:
    """The classified strokes without any overhead that another overhead follows within
    `OVERHEAD_GAP_S` (see there), renumbered."""
    kept = [k for k, result in enumerate(results)
            if not (result.label in OVERHEADS and k + 1 < len(results)
                    and results[k + 1].label in OVERHEADS
                    and strokes[k + 1].contact - strokes[k].contact < OVERHEAD_GAP_S * fps)]
    return ([replace(results[k], index=n) for n, k in enumerate(kept)],
            [strokes[k] for k in kept])


def _check_model_paths(model: Any, hand_model: Any, contact_model: Any) -> None:
    """The cheap part of the model files' checks, before any work (the rest while pose runs)."""
    for given, kind in ((model, "stroke"), (hand_model, "hand"), (contact_model, "contact")):
        if isinstance(given, (str, Path)) and not Path(given).is_file():
            # imported here: the modules load scikit-learn, which the pose start must not wait for
            from tennis_coach.classify.contact import RETRAIN_CONTACTS
            from tennis_coach.classify.handedness import RETRAIN_HANDS
            from tennis_coach.classify.model_files import RETRAIN

            retrain = {"stroke": RETRAIN, "hand": RETRAIN_HANDS, "contact": RETRAIN_CONTACTS}
            raise InputError(given, f"model file not found ({retrain[kind]})")


def _span(stroke: Stroke, sequence: SkeletonSequence) -> dict[str, Any]:
    """The `StrokeResult` fields of a stroke's frames, times and phases."""
    span = stroke.to_dict(sequence)
    return {name: span[name] for name in ("start_frame", "contact_frame", "end_frame", "start_s",
                                          "contact_s", "end_s", "phases")}


def _skeleton_and_models(path: str | Path, options: Any, progress: bool, model: Any,
                         correcting: bool, helpers: tuple[Any, Any] = (None, None),
                         measure_ball: bool = False
                         ) -> tuple[SkeletonSequence, tuple[Any, Any, Any, Any],
                                    BallDetections | None]:
    """The clip's skeleton and the models, side by side: the stroke model (scikit-learn) and
    the tracking model (numba) load while the pose runs. A video's pose runs in a forked
    process when that is safe (`_can_fork`): two threads of one process take turns at the
    interpreter lock, which the imports and the kernel load hold for long stretches; otherwise
    (keypoint files, a program with other threads, a batch worker reusing its pose model) the
    pose runs in this process and the models load in a thread. With `measure_ball` the ball
    is found in the frames too (`tennis_coach.ball`), after the models."""
    from tennis_coach.pipeline import load_skeleton

    if _can_fork(path):
        context = multiprocessing.get_context("fork")
        receiver, sender = context.Pipe(duplex=False)
        child = context.Process(target=_pose_in_child, args=(sender, path, options, progress))
        child.start()
        sender.close()
        try:
            models = _load_models(model, correcting, helpers)
            balls = _find_balls(path, options) if measure_ball else None
            status, value = receiver.recv()
        finally:
            receiver.close()
            child.terminate()  # done, or (an error here) not needed: stopped with its workers
            child.join()
        if status == "error":
            raise value
        return value, models, balls
    with ThreadPoolExecutor(max_workers=1) as pool:
        loading = pool.submit(_load_models, model, correcting, helpers)
        skeleton, _ = load_skeleton(path, options, progress)
        balls = _find_balls(path, options) if measure_ball else None
        return skeleton, loading.result(), balls


def _find_balls(path: str | Path, options: Any) -> BallDetections:
    """The ball tracks of the frames the pose reads (a long clip's: a sample of them)."""
    from tennis_coach.ball import find_balls_in_clip

    return find_balls_in_clip(path, options.start_frame, options.end_frame, options.max_side_px)


def _can_fork(path: str | Path) -> bool:
    """Fork only a single-threaded, non-daemon process that would load a fresh pose model for a
    video (forking beside other threads can inherit their held locks)."""
    from tennis_coach import pipeline

    return (FORK_POSE and hasattr(os, "fork") and threading.active_count() == 1
            and not multiprocessing.current_process().daemon
            and pipeline.pose_model is pipeline.new_pose_model
            and Path(path).suffix.lower() not in pipeline.KEYPOINT_SUFFIXES)


def _pose_in_child(sender: Any, path: str | Path, options: Any, progress: bool) -> None:
    """In the forked process: the skeleton, or the error, sent back through the pipe."""
    from tennis_coach.pipeline import load_skeleton

    try:
        sender.send(("ok", load_skeleton(path, options, progress)[0]))
    except BaseException as error:  # the parent raises it, whatever it is
        try:
            sender.send(("error", error))
        except Exception:  # an exception that does not pickle: its text
            sender.send(("error", RuntimeError(f"{type(error).__name__}: {error}")))
    finally:
        sender.close()


def _load_models(model: Any, correcting: bool, helpers: tuple[Any, Any] = (None, None)
                 ) -> tuple[Any, Any, Any, Any]:
    """The stroke model, the correction's entry point with its compiled kernel loaded (when
    `correcting`), and the hand and contact models (`models_read_once`: each file read once
    per process)."""
    from tennis_coach.classify.helpers import models_read_once

    stroke_model, hands, contacts = models_read_once(model, *helpers)
    if not correcting:
        return stroke_model, None, hands, contacts
    from tennis_coach.correction.correct import correct_stroke
    from tennis_coach.correction.target import warm_up

    warm_up()
    return stroke_model, correct_stroke, hands, contacts


def _library(reference: ReferenceLibrary | str | Path | None) -> tuple[ReferenceLibrary, str]:
    """The library and the name the results give it."""
    if isinstance(reference, ReferenceLibrary):
        return reference, str(reference.card.get("name", "custom library"))
    path = default_library_path() if reference is None else Path(reference)
    name = "shipped strokes7 experts" if reference is None else str(path)
    return load_library(path), name


def _correction_lines(correction: StrokeCorrection | None, label: str) -> list[str]:
    """Score and advice lines of one stroke for the terminal."""
    if correction is None:
        return []
    if not correction.scored:
        return [f"     not scored: {correction.reason}"]
    a = correction.assessment
    against = "" if correction.label == label else f", as {correction.label}"
    lines = [f"     score {a.score:.0f}/100, {a.grade} ({correction.mode} mode{against})",
             "     joints: " + ", ".join(f"{joint} {score:.0f}"
                                      for joint, score in a.joint_scores.items())]
    if correction.class_choice:
        lines.append(f"     {correction.class_choice['why']}")
    lines.append(f"     reference: {correction.reference_view}")
    lines += [f"     {item.priority}. {item.message}" for item in a.advice]
    if not a.advice:
        lines.append("     no correction needed: every joint is within the expert range")
    lines += [f"     left out: {joint}: {why}" for joint, why in a.not_scored.items()]
    return lines
