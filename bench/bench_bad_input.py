"""The bad-input corpus of issues 10 and 24, end to end through the CLI, one subprocess per case.

Inputs are generated in a temporary folder with the project's own code (`tennis_coach.synth`).
Prints one line per case (exit code, first line of stderr) and the totals that must all be zero:
tracebacks, internal errors, refusals that were not one `tennis-coach: error:` line with exit 2,
runs that exited 0 with wrong output, and files left in the output folders of refused runs.
Issue 24's short inputs (`short ...` cases: a video and each keypoint format cut to 0-10 frames
around the stroke, and the stroke with one joint or the whole skeleton seen in 1-2 frames,
through `pose`, `analyze` and one `evaluate` of them all) are counted apart too: results with
the reason, one-line errors with exit 2, other results.

    python bench/bench_bad_input.py [--keep]      # --keep: leave the temporary folder
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import re
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd

from _shared import save_results

from tennis_coach.features import contact_frame, prepare
from tennis_coach.files import output_stem
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.pose.skeleton import BLAZEPOSE_LANDMARKS, CANONICAL_JOINTS, COCO17_JOINTS
from tennis_coach.segment import min_stroke_frames
from tennis_coach.synth import (StrokeParams, SynthClip, render_background, render_stroke,
                                write_clip)

TIMEOUT_S = 300
REFUSED, OK = "refused", "ok"
SHORT_LENGTHS = range(0, 11)  # frames
SPARSE_JOINTS = ("right_wrist", "left_hip", "whole skeleton")  # seen in 1-2 frames only
SHORT_FORMATS = ("json", "csv", "coco.json", "mediapipe.json", "movenet.csv")
NO_STROKE = ("too short to hold a stroke", "too few to hold a stroke")
POSE_TOO_SHORT = "too short for angular velocities and the angle plot"
SHORT_OUTCOMES = ("result with the reason", "one error line, exit 2", "result, frames enough",
                  "other")


@dataclass
class Case:
    """One command line; `expect` REFUSED (exit 2, one error line) or OK (exit 0 and `check`)."""

    name: str
    argv: list[str]
    expect: str
    check: Callable[["Run"], bool] | None = None
    setup: Callable[[], None] | None = None


@dataclass
class Run:
    case: Case
    outdir: Path
    code: int = 0
    stdout: str = ""
    stderr: str = ""
    problems: list[str] = field(default_factory=list)


# ----- inputs ----------------------------------------------------------------------------------
def write_video(path: Path, frames: list[np.ndarray], fps: float = 30.0) -> Path:
    height, width = frames[0].shape[:2] if frames else (64, 64)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


def write_vfr_video(path: Path, frames: list[np.ndarray]) -> Path:
    """The frames with 20 and 60 fps spacings alternating (container timestamps in ms)."""
    import av

    with av.open(str(path), "w") as container:
        stream = container.add_stream("mpeg4", rate=60)
        stream.width, stream.height = frames[0].shape[1], frames[0].shape[0]
        stream.pix_fmt, stream.time_base = "yuv420p", Fraction(1, 1000)
        pts_ms = np.concatenate([[0], np.cumsum(np.where(np.arange(len(frames)) % 2, 50, 17))])
        for image, pts in zip(frames, pts_ms):
            frame = av.VideoFrame.from_ndarray(image, format="bgr24")
            frame.pts, frame.time_base = int(pts), stream.time_base
            container.mux(stream.encode(frame))
        container.mux(stream.encode())
    return path


def _vfr_rows_are_decoded_frames(run: "Run", frames: int) -> bool:
    angles = pd.read_csv(run.outdir / "vfr.angles.csv")
    times = pd.read_csv(run.outdir / "vfr.keypoints.csv")["time_s"].to_numpy()
    return (len(angles) == frames and (angles["frame"] == np.arange(frames)).all()
            and np.ptp(np.diff(times)) > 0.02)  # the container's uneven times, not a grid


class _RunsCode:
    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "code from a model file ran"))


def make_inputs(folder: Path) -> dict[str, Path]:
    """Every input file of the corpus, in `folder`."""
    clip = render_stroke(StrokeParams(duration_s=1.0, size=(320, 240)))
    paths = write_clip(clip, folder / "good")
    inputs = {"video": paths["video"], "keypoints": clip.truth.save(folder / "stroke.json")}
    data = inputs["video"].read_bytes()
    court = render_background((320, 240), seed=3)
    frames = list(clip.frames)
    inputs["truncated"] = _write_bytes(folder / "cut.mp4", data[: len(data) // 3])
    inputs["text_mp4"] = _write_bytes(folder / "notes.mp4", b"this is not a video\n" * 50)
    inputs["empty"] = _write_bytes(folder / "empty.mp4", b"")
    inputs["zero_frames"] = write_video(folder / "zero.mp4", [])
    inputs["no_person"] = write_video(folder / "court.mp4", [court] * 12)
    inputs["far_player"] = write_video(folder / "far.mp4", frames[:1] + [court] * 29)
    inputs.update(malformed_keypoints(folder, clip.truth.to_json_dict()))
    inputs["non_latin"] = clip.truth.save(folder / "日本語 $x$.json")
    inputs["vfr"] = write_vfr_video(folder / "vfr.mkv", frames)
    inputs["pickle_model"] = _write_bytes(folder / "club.skops",
                                          pickle.dumps(_RunsCode(folder / "pwned.txt")))
    inputs["text_model"] = _write_bytes(folder / "model.skops", b"not a model")
    inputs["labels_missing_file"] = _write_bytes(folder / "hands.csv",
                                                 b"file,hitting_hand\nnowhere.json,right\n")
    inputs["labels_bad_frame"] = _write_bytes(folder / "contacts.csv",
                                              b"file,contact_frame\nhands.csv,twelve\n")
    for name, text in TOML.items():
        inputs[f"toml_{name}"] = _write_bytes(folder / f"{name}.toml", text.encode())
    inputs["taken"] = _write_bytes(folder / "taken", b"a file where a folder should be")
    inputs["train_small"] = _small_dataset(folder / "small_dataset", clip.truth)
    inputs.update(short_inputs(folder / "short", clip))
    return inputs


# ----- issue 24: inputs too short to hold a stroke ---------------------------------------------
def short_inputs(folder: Path, clip: SynthClip) -> dict[str, Path]:
    """The clip as a video and in every keypoint format, cut to `SHORT_LENGTHS` frames around
    its contact; and whole, with each of `SPARSE_JOINTS` seen in only 1-2 frames."""
    folder.mkdir()
    truth, frames = clip.truth, list(clip.frames)
    contact = contact_frame(prepare(truth))
    inputs = {}
    for n in SHORT_LENGTHS:
        first = max(0, min(contact - n // 2, truth.n_frames - n))
        label = f"{n} frame{'' if n == 1 else 's'}"
        inputs[f"{label}: video"] = write_video(folder / f"frames{n}.mp4", frames[first:first + n])
        inputs.update(keypoint_formats(folder, f"frames{n}", truth.slice_frames(first, first + n),
                                       label))
    for joint in SPARSE_JOINTS:
        for seen in (1, 2):
            sparse = _seen_only(truth, joint, list(range(contact, contact + 2 * seen, 2)))
            label = f"{joint} seen in {seen} frame{'' if seen == 1 else 's'}"
            inputs.update(keypoint_formats(folder, f"{joint.replace(' ', '_')}{seen}", sparse,
                                           label))
    return inputs


def _seen_only(truth: SkeletonSequence, joint: str, seen: list[int]) -> SkeletonSequence:
    """`truth` with `joint` (or every joint) missing outside the frames `seen`."""
    points = truth.points.copy()
    hidden = np.ones(truth.n_frames, dtype=bool)
    hidden[seen] = False
    columns = slice(None) if joint == "whole skeleton" else CANONICAL_JOINTS.index(joint)
    points[hidden, columns] = [np.nan, np.nan, 0.0]
    return truth.replace(points=points)


def keypoint_formats(folder: Path, stem: str, seq: SkeletonSequence, label: str
                     ) -> dict[str, Path]:
    """`seq` in each of `SHORT_FORMATS`, written as the tools write a missing joint or frame."""
    writers = {"json": lambda path: seq.save(path), "csv": lambda path: seq.save(path),
               "coco.json": lambda path: _write_coco(path, seq),
               "mediapipe.json": lambda path: _write_mediapipe(path, seq),
               "movenet.csv": lambda path: _write_movenet(path, seq)}
    return {f"{label}: {name}": writers[name](folder / f"{stem}.{name}") for name in SHORT_FORMATS}


def _write_coco(path: Path, seq: SkeletonSequence) -> Path:
    """AlphaPose's way: no detection in a frame without a person, (0, 0, 0) for a missing joint."""
    columns = [CANONICAL_JOINTS.index(name) for name in COCO17_JOINTS]
    points = np.nan_to_num(seq.points[:, columns])
    detections = [{"image_id": f"{frame:06d}.jpg", "score": 2.0,
                   "keypoints": [float(v) for v in points[t].ravel()]}
                  for t, frame in enumerate(seq.frame_index) if seq.detected()[t]]
    return _write_bytes(path, json.dumps(detections).encode())


def _write_mediapipe(path: Path, seq: SkeletonSequence) -> Path:
    """MediaPipe's way: no landmarks in a frame without a person, visibility 0 for a joint it
    cannot see (at the image's centre)."""
    width, height = seq.image_size
    frames = []
    for t in range(seq.n_frames):
        marks = []
        for name in BLAZEPOSE_LANDMARKS:
            x, y, conf = (seq.points[t, CANONICAL_JOINTS.index(name)]
                          if name in CANONICAL_JOINTS else (np.nan, np.nan, 0.0))
            known = bool(np.isfinite(x) and np.isfinite(y))
            marks.append({"x": float(x) / width if known else 0.5,
                          "y": float(y) / height if known else 0.5,
                          "visibility": float(conf) if known else 0.0})
        frames.append({"frame": t, "landmarks": marks if seq.detected()[t] else []})
    return _write_bytes(path, json.dumps({"landmarks_data": frames}).encode())


def _write_movenet(path: Path, seq: SkeletonSequence) -> Path:
    """MoveNet CSV: normalised y, x per joint; an empty cell for a missing one."""
    width, height = seq.image_size
    columns = {}
    for name in COCO17_JOINTS:
        xy = seq.joint_xy(name)
        columns[f"{name}_y"], columns[f"{name}_x"] = xy[:, 1] / height, xy[:, 0] / width
    pd.DataFrame(columns).to_csv(path, index=False)
    return path


TOML = {
    "syntax": "[pose\nuse_crop = true\n",
    "unknown_key": "[pose]\nno_such_key = 1\n",
    "use_crop_string": '[pose]\nuse_crop = "no"\n',
    "cutoff_zero": "[kinematics]\ncutoff_hz = 0.0\n",
    "cutoff_nan": "[kinematics]\ncutoff_hz = nan\n",
    "cutoff_nyquist": "[kinematics]\ncutoff_hz = 15.0\n",
    "handedness_bool": "[pose]\nhandedness = true\n",
    "analyze_config": '[pose]\nuse_crop = false\nhandedness = "left"\n',
    "simulate_huge": "[simulation]\nduration_s = 1e9\n",
}


def _write_bytes(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def malformed_keypoints(folder: Path, ours: dict) -> dict[str, Path]:
    """Our JSON, MediaPipe JSON and COCO JSON with the mutations the issue names."""
    def dump(name: str, data: object) -> Path:
        return _write_bytes(folder / f"{name}.json", json.dumps(data).encode())

    no_joint = json.loads(json.dumps(ours))
    del no_joint["joint_names"][7]
    no_joint["points"] = [[p for j, p in enumerate(f) if j != 7] for f in no_joint["points"]]
    nulls, strings, huge = (json.loads(json.dumps(ours)) for _ in range(3))
    nulls["fps"] = None
    strings["points"][3][5][0] = "left"
    huge["points"][4][5][:2] = [1e308, -1e308]
    huge["points"][5][5][:2] = [-1e308, 1e308]
    cut = json.loads(json.dumps(ours))
    cut["points"] = cut["points"][:-3]
    marks = [{"x": 0.5, "y": 0.5, "visibility": 0.9}] * 33
    coco = [{"image_id": f"{i:06d}.jpg", "keypoints": [100.0, 100.0, 0.9] * 17}
            for i in range(5)]
    kp = [v for name in COCO17_JOINTS
          for v in (*ours["points"][0][CANONICAL_JOINTS.index(name)][:2], 0.9)]
    return {
        "kp_missing_joint": dump("kp_missing_joint", no_joint),
        "kp_null_fps": dump("kp_null_fps", nulls),
        "kp_string_value": dump("kp_string_value", strings),
        "kp_huge_numbers": dump("kp_huge_numbers", huge),
        "kp_cut_list": dump("kp_cut_list", cut),
        "mp_no_frames": dump("mp_no_frames", {"landmarks_data": []}),
        "mp_nan": dump("mp_nan", {"landmarks_data": [
            {"frame": 1, "landmarks": [{"x": float("nan"), "y": 0.5}] * 33}]}),
        "mp_string_frame": dump("mp_string_frame", {"landmarks_data": [
            {"frame": "one", "landmarks": marks}]}),
        "coco_extended": dump("coco_extended", [dict(coco[0], keypoints=[1.0] * 54)]),
        "coco_no_keypoints": dump("coco_no_keypoints", [{"image_id": 1}]),
        "coco_huge_id": dump("coco_huge_id", [dict(coco[0], image_id=10 ** 30)]),
        "coco_ok": dump("coco_ok", [dict(c, keypoints=kp) for c in coco]),
        "coco_one_point": dump("coco_one_point", coco),
    }


def _small_dataset(root: Path, truth) -> Path:
    for label, n in (("forehand", 5), ("serve", 2)):
        (root / label).mkdir(parents=True)
        for k in range(n):
            truth.save(root / label / f"{label}{k + 1}.json")
    return root


# ----- the corpus ------------------------------------------------------------------------------
def cases(inputs: dict[str, Path], work: Path) -> list[Case]:
    kp, video = str(inputs["keypoints"]), str(inputs["video"])

    def pose(name: str, *args: str, clip: str = kp, expect: str = REFUSED,
             check: Callable[[Run], bool] | None = None, setup=None) -> Case:
        return Case(name, ["pose", clip, "-o", "{out}", *args], expect, check, setup)

    def summary(run: Run, stem: str = "stroke") -> dict:
        return json.loads((run.outdir / f"{stem}.summary.json").read_text())

    def killed_run_left_a_temp_file() -> None:
        outdir = work / "out" / "stale_temp_file_of_a_killed_run"
        code = ("import os, signal, sys\nfrom tennis_coach.files import atomic_path\n"
                "with atomic_path(sys.argv[1]) as tmp:\n    tmp.write_text('half')\n"
                "    os.kill(os.getpid(), signal.SIGKILL)\n")
        subprocess.run([sys.executable, "-P", "-c", code, str(outdir / "stroke.annotated.mp4")])

    corpus = [
        # already handled before issue 10
        pose("missing file", clip=str(work / "absent.mp4")),
        pose("directory", clip=str(work)),
        pose("text as .mp4", clip=str(inputs["text_mp4"])),
        pose("empty file", clip=str(inputs["empty"])),
        pose("truncated video", clip=str(inputs["truncated"])),
        pose("zero frames", clip=str(inputs["zero_frames"])),
        pose("no person", clip=str(inputs["no_person"])),
        pose("bad TOML syntax", "--config", str(inputs["toml_syntax"])),
        pose("TOML unknown key", "--config", str(inputs["toml_unknown_key"])),
        # issue 10: exits 0 with wrong output
        *[pose(f"--cutoff-hz {v}", "--cutoff-hz", v) for v in ("0", "-1", "inf", "nan", "15")],
        pose("TOML cutoff_hz = 0", "--config", str(inputs["toml_cutoff_zero"])),
        pose("TOML cutoff_hz = nan", "--config", str(inputs["toml_cutoff_nan"])),
        pose("TOML cutoff_hz at Nyquist", "--config", str(inputs["toml_cutoff_nyquist"])),
        pose("TOML use_crop = \"no\"", "--config", str(inputs["toml_use_crop_string"])),
        pose("TOML handedness = true", "--config", str(inputs["toml_handedness_bool"])),
        Case("analyze --config use_crop/handedness",
             ["analyze", kp, "-o", "{out}", "--no-correction", "--config",
              str(inputs["toml_analyze_config"])], OK,
             lambda r: json.loads((r.outdir / "stroke.analysis.json").read_text())[
                 "handedness"] == "left"),
        pose("--start -5", "--start", "-5"),
        pose("--start 40 --end 10", "--start", "40", "--end", "10"),
        pose("--start 40 --end 10 (video)", "--start", "40", "--end", "10", clip=video),
        pose("--start 5 --end 20 on keypoints", "--start", "5", "--end", "20", expect=OK,
             check=lambda r: summary(r)["frames"] == 15),
        pose("player in 1 of 30 frames", clip=str(inputs["far_player"]), expect=OK,
             check=lambda r: "skeleton found in" in r.stderr
             and "skeleton found in" in (summary(r, "far")["warning"] or "")),
        pose("pose on its own output", clip="{work}/out/pose on its own output/stroke.keypoints.json",
             expect=OK, setup=lambda: _pose(kp, work / "out" / "pose on its own output"),
             check=lambda r: not list(r.outdir.glob("*.keypoints.keypoints.*"))
             and json.loads((r.outdir / "stroke.keypoints.json").read_text())["cleaned"]),
        pose("variable frame rate: rows are the decoded frames", clip=str(inputs["vfr"]),
             expect=OK, check=lambda r: _vfr_rows_are_decoded_frames(r, 30)),
        # issue 10: caught too late or with the wrong exit code
        Case("output path is a file", ["pose", kp, "-o", str(inputs["taken"])], REFUSED),
        Case("output under /proc", ["pose", kp, "-o", "/proc/tennis_coach_out"], REFUSED),
        Case("output under /sys", ["pose", kp, "-o", "/sys/tennis_coach_out"], REFUSED),
        pose("--slow-motion inf", "--slow-motion", "inf"),
        pose("--slow-motion 0", "--slow-motion", "0"),
        pose("keypoints with --video", "--video"),
        *[Case(f"train --blocks {n}", ["train", str(inputs["train_small"]), "-o",
                                       "{out}/m.skops", "--blocks", n], REFUSED)
          for n in ("0", "2")],
        Case("train --particles 0", ["train", str(inputs["train_small"]), "-o",
                                     "{out}/m.skops", "--particles", "0"], REFUSED),
        Case("train class with fewer clips than folds",
             ["train", str(inputs["train_small"]), "-o", "{out}/m.skops"], REFUSED),
        Case("simulate duration_s = 1e9",
             ["simulate", "-o", "{out}", "--config", str(inputs["toml_simulate_huge"])], REFUSED),
        pose("--debug after the subcommand", "--debug", expect=OK,
             check=lambda r: (r.outdir / "stroke.summary.json").is_file()),
        # malformed keypoint files: a result or a refusal, never an internal error
        *[pose(f"keypoints: {name}", clip=str(inputs[name]), expect=expect) for name, expect in (
            ("kp_missing_joint", OK), ("kp_null_fps", REFUSED), ("kp_string_value", REFUSED),
            ("kp_huge_numbers", OK), ("kp_cut_list", REFUSED), ("mp_no_frames", REFUSED),
            ("mp_nan", REFUSED), ("mp_string_frame", REFUSED), ("coco_extended", REFUSED),
            ("coco_no_keypoints", REFUSED), ("coco_huge_id", REFUSED), ("coco_ok", OK),
            ("coco_one_point", REFUSED))],
        # nothing stray, no library warnings
        pose("stale temp file of a killed run", expect=OK, setup=killed_run_left_a_temp_file,
             check=lambda r: not [p for p in r.outdir.iterdir() if ".tmp." in p.name]),
        pose("non-Latin file name", clip=str(inputs["non_latin"]), expect=OK,
             check=lambda r: "Warning" not in r.stderr),
        # installs like a package
        Case("model that would run code", ["analyze", kp, "-o", "{out}", "--model",
                                           str(inputs["pickle_model"])], REFUSED),
        Case("text file as model", ["analyze", kp, "-o", "{out}", "--model",
                                    str(inputs["text_model"])], REFUSED),
        Case("hand model that would run code", ["analyze", kp, "-o", "{out}", "--hand-model",
                                                str(inputs["pickle_model"])], REFUSED),
        Case("contact model that would run code", ["analyze", kp, "-o", "{out}",
                                                   "--contact-model",
                                                   str(inputs["pickle_model"])], REFUSED),
        Case("hand labels naming a missing file", ["handedness", "train",
                                                   str(inputs["labels_missing_file"]), "-o",
                                                   "{out}/hands.skops"], REFUSED),
        Case("contact labels with a word for a frame", ["contact", "train",
                                                        str(inputs["labels_bad_frame"]), "-o",
                                                        "{out}/contact.skops"], REFUSED),
        # analyze's own pass over the frames (the ball, for the slow-motion factor)
        *[Case(f"analyze: {name}", ["analyze", str(inputs[key]), "-o", "{out}",
                                    "--no-correction"], REFUSED)
          for name, key in (("truncated video", "truncated"), ("zero frames", "zero_frames"),
                            ("no person", "no_person"), ("text as .mp4", "text_mp4"))],
        Case("analyze --slow-motion auto (video)", ["analyze", video, "-o", "{out}",
                                                    "--no-correction", "--slow-motion", "auto"],
             OK, lambda r: json.loads((r.outdir / f"{Path(video).stem}.analysis.json")
                                      .read_text())["slow_motion_estimate"]["applied"]),
        Case("analyze --slow-motion auto on keypoints",
             ["analyze", kp, "-o", "{out}", "--slow-motion", "auto"], REFUSED),
        Case("analyze --slow-motion fast", ["analyze", kp, "-o", "{out}", "--slow-motion",
                                            "fast"], REFUSED),
        Case("--version", ["--version"], OK, lambda r: r.stdout.startswith("tennis-coach ")),
        pose("--quiet", "--quiet", expect=OK, check=lambda r: r.stdout == "" == r.stderr),
    ]
    return corpus + short_cases(inputs, work)


def short_cases(inputs: dict[str, Path], work: Path) -> list[Case]:
    """Issue 24: `pose` and `analyze` on every short input, then `evaluate` on them all."""
    short = {name: path for name, path in inputs.items() if path.parent == work / "short"}
    corpus = []
    for name, path in short.items():
        empty = name.startswith("0 frames")
        corpus += [Case(f"short {name}: pose", ["pose", str(path), "-o", "{out}"],
                        REFUSED if empty else OK, lambda r, p=path: _short_pose_ok(r, p)),
                   Case(f"short {name}: analyze", ["analyze", str(path), "-o", "{out}"],
                        REFUSED if empty else OK,
                        lambda r, p=path, n=name: _short_analysis_ok(r, p, _too_short(n)))]
    roster = _write_bytes(work / "short" / "roster.csv", (
        "student,clip,session\n" + "".join(f"{name.split(': ')[1]},{path.name},after\n"
                                           for name, path in short.items())).encode())
    return corpus + [Case("short inputs: evaluate", ["evaluate", str(roster), "-o", "{out}"], OK,
                          lambda r: _short_rows_ok(r, short))]


def _too_short(name: str) -> bool | None:
    """Whether the short input `name` ("3 frames: json") is too short for a stroke at 30 fps
    (None for a whole stroke with joints seen in few frames)."""
    return int(name.split()[0]) < min_stroke_frames(30.0) if name[0].isdigit() else None


def _short_pose_ok(run: Run, path: Path) -> bool:
    """Keypoints and angles always; the plot, or for one frame the warning saying why not."""
    stem = output_stem(path)
    one_frame = json.loads((run.outdir / f"{stem}.summary.json").read_text())["frames"] == 1
    return ((run.outdir / f"{stem}.angles.csv").is_file()
            and (run.outdir / f"{stem}.angles.png").is_file() != one_frame
            and (POSE_TOO_SHORT in run.stderr) == one_frame)


def _short_analysis_ok(run: Run, path: Path, expected: bool | None) -> bool:
    """No stroke and one warning line with the reason when too short; else a result."""
    analysis = json.loads((run.outdir / f"{output_stem(path)}.analysis.json").read_text())
    reason = analysis["no_stroke_reason"]
    warned = [line for line in run.stderr.splitlines() if any(p in line for p in NO_STROKE)]
    return ((expected is None or bool(reason) == expected)
            and (not reason or (analysis["strokes"] == []
                                and warned == [f"tennis-coach: warning: {path}: {reason}"])))


def _short_rows_ok(run: Run, short: dict[str, Path]) -> bool:
    """Every row as `_short_row_ok` wants it, and no warning printed (the workers keep them in
    the clips' records)."""
    clips = pd.read_csv(run.outdir / "clips.csv", keep_default_na=False)
    rows = dict(zip(clips["clip"].map(lambda c: Path(c).name), clips.itertuples()))
    return (len(rows) == len(short) and not run.stderr.strip()
            and all(_short_row_ok(name, rows[path.name]) for name, path in short.items()))


def _short_row_ok(name: str, row: Any) -> bool:
    """No internal error; an empty clip's row its error; a too-short one's the reason."""
    if "internal error" in row.status:
        return False
    if name.startswith("0 frames"):
        return row.status != "ok"
    return not _too_short(name) or (row.status == "ok"
                                    and any(p in row.not_scored for p in NO_STROKE))


def short_outcome(code: int, text: str) -> str:
    """Which of `SHORT_OUTCOMES` a short input's run (exit code, stderr) or row gave."""
    if code == 0 and any(p in text for p in (*NO_STROKE, POSE_TOO_SHORT)):
        return SHORT_OUTCOMES[0]
    lines = text.strip().splitlines()
    if code == 2 and len(lines) == 1 and lines[0].startswith("tennis-coach: error:"):
        return SHORT_OUTCOMES[1]
    return SHORT_OUTCOMES[2] if code == 0 else SHORT_OUTCOMES[3]


def short_counts(runs: list[Run]) -> dict[str, Any]:
    """Outcomes of the short inputs' runs and of the rows of their `evaluate`."""
    short = [r for r in runs if r.case.name.startswith("short ") and r.case.argv[0] != "evaluate"]
    counts = {"runs": len(short), **dict.fromkeys(SHORT_OUTCOMES, 0)}
    for run in short:
        counts[short_outcome(run.code, run.stderr)] += 1
    rows = {"rows": 0, **dict.fromkeys(SHORT_OUTCOMES, 0)}
    for run in runs:
        if run.case.name == "short inputs: evaluate" and (run.outdir / "clips.csv").is_file():
            clips = pd.read_csv(run.outdir / "clips.csv", keep_default_na=False)
            rows["rows"] = len(clips)
            for row in clips.itertuples():
                ok = row.status == "ok"
                text = row.not_scored if ok else f"tennis-coach: error: {row.status}"
                rows[short_outcome(0 if ok else 2, text)] += 1
    return {"commands": counts, "evaluate": rows}


def _pose(clip: str, outdir: Path) -> None:
    subprocess.run([sys.executable, "-P", "-m", "tennis_coach.cli", "pose", clip, "-o", str(outdir),
                    "--quiet"], check=True, timeout=TIMEOUT_S)


# ----- running ---------------------------------------------------------------------------------
def run_case(case: Case, work: Path, marker: Path) -> Run:
    outdir = work / "out" / case.name
    argv = [a.format(out=outdir, work=work) for a in case.argv]
    if case.setup:
        case.setup()
    done = subprocess.run([sys.executable, "-P", "-m", "tennis_coach.cli", *argv], cwd=work,
                          capture_output=True, text=True, timeout=TIMEOUT_S,
                          env={**os.environ, "PYTHONWARNINGS": "default"})
    run = Run(case, outdir, done.returncode, done.stdout, done.stderr)
    if "Traceback" in run.stderr:
        run.problems.append("traceback")
    if re.search(r"\w+Warning: ", run.stderr):
        run.problems.append("library warning")
    if "internal error" in run.stderr or run.code == 1:
        run.problems.append("internal error")
    if case.expect == REFUSED:
        lines = run.stderr.strip().splitlines()
        if run.code == 0:
            run.problems.append("exit 0 with wrong output")
        elif run.code != 2 or len(lines) != 1 or not lines[0].startswith("tennis-coach: error:"):
            run.problems.append("refusal not one error line with exit 2")
        if outdir.is_dir() and any(outdir.rglob("*")):
            run.problems.append("files left in the output folder")
    elif run.code != 0 or (case.check and not _passes(case.check, run)):
        run.problems.append("exit 0 with wrong output" if run.code == 0 else "refused a good run")
    if marker.exists():
        run.problems.append("code from a model file ran")
        marker.unlink()
    return run


def _passes(check: Callable[[Run], bool], run: Run) -> bool:
    try:
        return bool(check(run))
    except (OSError, ValueError, KeyError):
        return False


TOTALS = ("traceback", "internal error", "library warning", "refusal not one error line with exit 2",
          "exit 0 with wrong output", "refused a good run", "files left in the output folder",
          "code from a model file ran")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--keep", action="store_true", help="keep the temporary folder")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="tennis_bad_input_"))
    try:
        inputs = make_inputs(work)
        runs = [run_case(case, work, work / "pwned.txt") for case in cases(inputs, work)]
        short = short_counts(runs)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    for run in runs:
        message = (run.stderr.strip().splitlines() or run.stdout.strip().splitlines()
                   or [""])[0][:150]
        flag = "PROBLEM " + ", ".join(run.problems) if run.problems else "ok"
        print(f"{run.case.name:<42} exit {run.code:>3}  {flag:<10}  {message}")
    totals = {name: sum(name in r.problems for r in runs) for name in TOTALS}
    print(f"\n{len(runs)} cases; " + "; ".join(f"{name}: {n}" for name, n in totals.items()))
    for what, counts in short.items():
        print(f"short inputs, {what}: " + "; ".join(f"{k}: {n}" for k, n in counts.items()))
    save_results("bad_input", {"cases": len(runs), "totals": totals, "short_inputs": short,
                               "runs": [{"case": r.case.name, "exit": r.code,
                                         "stderr": r.stderr.strip()[-400:],
                                         "problems": r.problems} for r in runs]})
    return 1 if any(totals.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
