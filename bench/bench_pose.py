"""Issue 2 measurements: detection, agreement with other estimators, foreground IoU, speed.

    python bench/bench_pose.py detection   # strokes7, 140 clips, with and without the crop
    python bench/bench_pose.py agreement   # vs shipped MediaPipe and AlphaPose keypoints
    python bench/bench_pose.py foreground  # THETIS masks vs MediaPipe segmentation
    python bench/bench_pose.py speed       # `tennis-coach pose` vs a bare decode+MediaPipe loop

`detection` also caches each clip's skeleton (crop run) in .cache/strokes7/ for the classifier.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _shared import ROOT, require_shared_data, save_results  # noqa: E402

from tennis_coach.datasets import pose_cache_path  # noqa: E402
from tennis_coach.pipeline import PoseOptions, extract_skeleton  # noqa: E402
from tennis_coach.pose import load_keypoints  # noqa: E402
from tennis_coach.pose.skeleton import BODY12_JOINTS  # noqa: E402

TRAIN_CACHE = ROOT / ".cache"  # `tennis-coach train --cache-dir` default


def box_containment(run, min_conf: float = 0.5) -> tuple[int, int]:
    """(inside, total) confident body keypoints inside the frame's player box."""
    idx = [run.skeleton.joint_names.index(n) for n in BODY12_JOINTS]
    pts = run.skeleton.points[:, idx]
    boxes = run.boxes_px
    ok = (pts[..., 2] > min_conf) & np.isfinite(boxes).all(axis=1)[:, None]
    x, y = pts[..., 0], pts[..., 1]
    inside = ((x >= boxes[:, None, 0]) & (x <= boxes[:, None, 2]) &
              (y >= boxes[:, None, 1]) & (y <= boxes[:, None, 3]))
    return int((inside & ok).sum()), int(ok.sum())


BLANK_MEAN_LEVEL = 2.0  # a frame whose mean grey level is below this shows nothing


def blank_frames(clip: Path) -> np.ndarray:
    """(T,) True for frames that are black (these clips end on a black frame)."""
    from tennis_coach.video import iter_frames

    return np.array([f.image.mean() < BLANK_MEAN_LEVEL for f in iter_frames(clip)])


def detection() -> dict:
    data = require_shared_data() / "strokes7"
    rows = []
    clips = sorted(data.glob("*/*.mp4"))
    for k, clip in enumerate(clips):
        blank = blank_frames(clip)
        for use_crop in (True, False):
            run = extract_skeleton(clip, PoseOptions(use_crop=use_crop))
            detected = run.skeleton.detected()
            row = {"class": clip.parent.name, "clip": clip.name, "crop": use_crop,
                   "frames": run.n_frames, "detected": int(detected.sum()),
                   "blank": int(blank.sum()), "detected_in_blank": int((detected & blank).sum())}
            if use_crop:
                row["box_inside"], row["box_total"] = box_containment(run)
                row["fg_ms"] = float(np.median(run.foreground_ms))
                run.skeleton.save(pose_cache_path(clip, TRAIN_CACHE))  # what `train` reads
            rows.append(row)
        print(f"[{k + 1}/{len(clips)}] {clip.parent.name}/{clip.name}", file=sys.stderr)
    table = pd.DataFrame(rows)
    per_class = table.groupby(["class", "crop"])[
        ["frames", "detected", "blank", "detected_in_blank"]].sum()
    per_class["rate_all_frames"] = per_class["detected"] / per_class["frames"]
    per_class["rate"] = ((per_class["detected"] - per_class["detected_in_blank"])
                         / (per_class["frames"] - per_class["blank"]))
    names = {True: "with crop", False: "full frame"}
    print("fraction of frames with a skeleton, black frames excluded:")
    print(per_class["rate"].unstack().rename(columns=names).round(4))
    print("fraction over all frames (each clip ends on a black frame):")
    print(per_class["rate_all_frames"].unstack().rename(columns=names).round(4))
    crop, full = table[table["crop"]], table[~table["crop"]]

    def rate(part: pd.DataFrame) -> float:
        shown = part["frames"].sum() - part["blank"].sum()
        return float((part["detected"].sum() - part["detected_in_blank"].sum()) / shown)

    results = {
        "rate_with_crop": rate(crop), "rate_full_frame": rate(full),
        "rate_all_frames_with_crop": float(crop["detected"].sum() / crop["frames"].sum()),
        "rate_all_frames_full_frame": float(full["detected"].sum() / full["frames"].sum()),
        "black_frames": int(crop["blank"].sum()),
        "per_class": {f"{c}|{'crop' if k else 'full'}": float(v)
                      for (c, k), v in per_class["rate"].items()},
        "box_contains_confident_keypoints": float(crop["box_inside"].sum() / crop["box_total"].sum()),
        "region_growing_ms_median": float(crop["fg_ms"].median()),
    }
    print({k: v for k, v in results.items() if k != "per_class"})
    return results


def _median_distance_pct(ours, theirs, joints) -> dict:
    """Per-joint median distance (% of our torso length) on frames both have."""
    common = np.intersect1d(ours.frame_index, theirs.frame_index)
    a = ours.slice_frames(0, ours.n_frames)
    ia = np.searchsorted(a.frame_index, common)
    ib = np.searchsorted(theirs.frame_index, common)
    torso = ours.torso_length()
    out = {}
    for name in joints:
        j = ours.joint_names.index(name)
        d = np.linalg.norm(ours.xy[ia, j] - theirs.xy[ib, j], axis=1)
        out[name] = float(np.nanmedian(d) / torso * 100)
    out["all_median"] = float(np.nanmedian([out[n] for n in joints]))
    return out


def agreement() -> dict:
    data = require_shared_data()
    results = {}
    clip = data / "rallies" / "demo_forehand.mp4"
    ours = extract_skeleton(clip).skeleton
    theirs = load_keypoints(data / "rallies" / "demo_forehand_pipeline.json",
                            image_size=ours.image_size)
    results["demo_forehand_vs_mediapipe_pct_torso"] = _median_distance_pct(ours, theirs,
                                                                          BODY12_JOINTS)
    clip = data / "serves" / "federer_2.mp4"
    ours = extract_skeleton(clip).skeleton
    theirs = load_keypoints(data / "serves" / "federer_2.alphapose.json")
    shared = ("nose",) + BODY12_JOINTS
    results["federer_2_vs_alphapose_pct_torso"] = _median_distance_pct(ours, theirs, shared)
    for key, value in results.items():
        print(key, f"median over joints {value['all_median']:.1f} %")
        print("   ", {k: round(v, 1) for k, v in value.items()})
    return results


def foreground(config=None) -> dict:
    """IoU of our region-growing mask against MediaPipe's segmentation mask (threshold 0.5)."""
    from tennis_coach.foreground import ForegroundConfig, RegionGrower, mask_iou
    from tennis_coach.pipeline import PRIME_FRAMES, landmark_joints
    from tennis_coach.pose.mediapipe_backend import BlazePose
    from tennis_coach.video import iter_frames

    data = require_shared_data() / "thetis_clips"
    per_clip = {}
    for clip in sorted(p for p in data.iterdir() if p.suffix in (".mp4", ".avi")):
        frames = list(iter_frames(clip))
        grower = RegionGrower(config or ForegroundConfig())
        grower.prime([f.image for f in frames[:PRIME_FRAMES]])
        ious, joints = [], None
        with BlazePose(enable_segmentation=True) as pose:
            for frame in frames:
                fg = grower.process(frame.image, joints)
                found = pose.process(frame.image)
                if found is None or pose.segmentation is None:
                    joints = None
                    continue
                h, w = frame.image.shape[:2]
                ious.append(mask_iou(fg.full_mask(w, h), pose.segmentation > 0.5))
                joints = landmark_joints(found.points)
        per_clip[clip.name] = float(np.median(ious)) if ious else float("nan")
        print(f"{clip.name}: median IoU {per_clip[clip.name]:.3f} over {len(ious)} frames")
    overall = float(np.median(list(per_clip.values())))
    print(f"median over clips: {overall:.3f}")
    return {"iou_per_clip": per_clip, "iou_median": overall}


# OpenCV decoding plus MediaPipe on full frames, for the clip at `clip_path`: run in this
# process (`bare_loop`) or as a fresh one (`bare_loop_process`), the same code.
BARE_LOOP = """
import cv2
from tennis_coach.pose.mediapipe_backend import BlazePose
capture = cv2.VideoCapture(clip_path)
with BlazePose() as pose:
    while True:
        ok, image = capture.read()
        if not ok:
            break
        pose.process(image)
"""
CORE = 1  # every timed process is pinned to this one core


def _timed_process(command: list[str]) -> float:
    """Wall time of a fresh process from start to exit, pinned to one core."""
    import os
    import subprocess

    started = time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL,
                   preexec_fn=lambda: os.sched_setaffinity(0, {CORE}))
    return time.perf_counter() - started


def bare_loop(clip: Path) -> float:
    """Frames per second of `BARE_LOOP`, model loading included, in this process (imports
    warm)."""
    from tennis_coach.video import probe

    started = time.perf_counter()
    exec(BARE_LOOP, {"clip_path": str(clip)})
    return probe(clip).n_frames / (time.perf_counter() - started)


def pose_command(clip: Path, outdir: Path, options: tuple[str, ...] = ()) -> float:
    """Frames per second of the whole `tennis-coach pose` command (without --video) in this
    process (imports warm): model loading, frame loop, cleaning, every output file."""
    import contextlib
    import io

    from tennis_coach.cli import main
    from tennis_coach.video import probe

    started = time.perf_counter()
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["pose", str(clip), "-o", str(outdir), "--quiet", *options]) == 0
    return probe(clip).n_frames / (time.perf_counter() - started)


def bare_loop_process(clip: Path) -> float:
    """`bare_loop` as a whole fresh process pinned to one core (its imports counted)."""
    from tennis_coach.video import probe

    code = "import sys\nclip_path = sys.argv[1]\n" + BARE_LOOP
    return probe(clip).n_frames / _timed_process([sys.executable, "-P", "-c", code, str(clip)])


def pose_process(clip: Path, outdir: Path, options: tuple[str, ...] = ()) -> float:
    """`pose_command` as a whole fresh `tennis-coach pose` process pinned to one core."""
    from tennis_coach.video import probe

    return probe(clip).n_frames / _timed_process(
        [sys.executable, "-P", "-m", "tennis_coach.cli", "pose", str(clip), "-o", str(outdir),
         "--quiet", *options])


def speed_ratio(clip: Path, repeats: int) -> dict:
    """Medians over interleaved runs of our frame rate over the bare loop's: the whole command
    in this process (imports warm, as issues 2 and 10 measured it), with the crop and with
    --no-crop; and fresh processes on one core (every import counted)."""
    import tempfile

    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        pose_command(clip, out)  # warm-up (imports, model files and the clip in the page cache)
        for _ in range(repeats):
            runs.append({"bare": bare_loop(clip), "crop": pose_command(clip, out),
                         "no_crop": pose_command(clip, out, ("--no-crop",)),
                         "bare_process": bare_loop_process(clip),
                         "crop_process": pose_process(clip, out)})
    ratios = {"crop": [r["crop"] / r["bare"] for r in runs],
              "no_crop": [r["no_crop"] / r["bare"] for r in runs],
              "crop_process": [r["crop_process"] / r["bare_process"] for r in runs]}
    medians = {k: float(np.median(v)) for k, v in ratios.items()}
    print(f"{clip.name}: `tennis-coach pose` frame rate / bare loop's, median of {repeats} "
          f"interleaved runs: whole command {medians['crop']:.3f} with the crop, "
          f"{medians['no_crop']:.3f} with --no-crop; fresh processes on one core (imports "
          f"counted) {medians['crop_process']:.3f} (bare "
          f"{np.median([r['bare'] for r in runs]):.1f} fps)")
    return {"runs_fps": runs, "ratios": ratios, "ratio_medians": medians}


def region_growing_ms(clip: Path) -> float:
    """Median region-growing time per frame, seeded by the cached skeleton of the clip."""
    from tennis_coach.foreground import RegionGrower
    from tennis_coach.video import iter_frames

    frames = [f.image for f in iter_frames(clip)]
    skeleton = extract_skeleton(clip).skeleton
    joints = [{n: skeleton.xy[i, j] for j, n in enumerate(skeleton.joint_names)
               if skeleton.confidence[i, j] > 0.5} for i in range(skeleton.n_frames)]
    grower = RegionGrower()
    grower.prime(frames[:15])
    times = []
    for _ in range(3):
        for image, seeds in zip(frames, [None] + joints[:-1]):
            t0 = time.perf_counter()
            grower.process(image, seeds)
            times.append((time.perf_counter() - t0) * 1000)
    return float(np.median(times))


def speed() -> dict:
    data = require_shared_data()
    short = data / "strokes7" / "forehand" / "forehand1.mp4"  # 2 s, 852x480
    long = data / "rallies" / "demo_forehand.mp4"  # 647 frames, 852x480
    results = {"short_clip": speed_ratio(short, repeats=5),
               "long_clip": speed_ratio(long, repeats=3),
               "region_growing_ms_median": region_growing_ms(short)}
    print(f"region growing: {results['region_growing_ms_median']:.2f} ms per 852x480 frame")
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["detection", "agreement", "foreground", "speed"])
    what = parser.parse_args().what
    results = {"detection": detection, "agreement": agreement, "foreground": foreground,
               "speed": speed}[what]()
    print("saved", save_results(f"pose_{what}", results))
