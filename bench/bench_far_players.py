"""Issue 23 measurements: players filmed from afar (the small-player path, `small_player.py`).

    python bench/bench_far_players.py broadcast  # ../shared/data/broadcast: skeleton on the near
                                                 # player before/after, contact sheet, analyze
    python bench/bench_far_players.py identity   # 3 strokes7 clips: the same skeleton as cached
    python bench/bench_far_players.py speed      # strokes7 clips: pose time with and without the
                                                 # small-player check, paired, medians

"Before" is the full-size path alone (`pipeline.run_if_small` switched off: the pose stage as it
was before issue 23). A skeleton is "on the near player" when its ankles lie on the near half of
the picture (below its middle: the net is above it in these clips, the far player's feet far
above) and its hips inside the near player's box found by the search (widened by half its
height); the contact sheet (`bench/results/far_players_contact.png`) shows it by eye. Frames the
overlay scan drops (dimmed by a video player, or a paused frame repeated) are left out of the
share (both counts are given).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _shared import RESULTS, require_shared_data, save_results  # noqa: E402

from tennis_coach import pipeline  # noqa: E402
from tennis_coach.datasets import pose_cache_path  # noqa: E402
from tennis_coach.pipeline import PoseOptions, extract_skeleton  # noqa: E402
from tennis_coach.pose import load_keypoints  # noqa: E402
from tennis_coach.small_player import search  # noqa: E402

CACHE = Path(".cache")
SHEET_FRAMES = 6  # frames per clip on the contact sheet
BONES = (("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"),
         ("left_shoulder", "left_hip"), ("right_shoulder", "right_hip"),
         ("left_shoulder", "left_elbow"), ("left_elbow", "left_wrist"),
         ("right_shoulder", "right_elbow"), ("right_elbow", "right_wrist"),
         ("left_hip", "left_knee"), ("left_knee", "left_ankle"),
         ("right_hip", "right_knee"), ("right_knee", "right_ankle"))


def full_size_only(clip: Path):
    """The pose run of the full-size path alone (as before issue 23)."""
    saved = pipeline.run_if_small
    pipeline.run_if_small = lambda *args: None
    try:
        return extract_skeleton(clip)
    except Exception as error:  # "no person detected in any frame": no skeleton
        return error
    finally:
        pipeline.run_if_small = saved


def on_player(skeleton, boxes_px: np.ndarray, height_px: int) -> np.ndarray:
    """(T,) a skeleton with its ankles on the near half and its hips in the near player's box."""
    xy = skeleton.xy
    ankles = xy[:, [skeleton.joint_names.index(n) for n in ("left_ankle", "right_ankle")]]
    hips = xy[:, [skeleton.joint_names.index(n) for n in ("left_hip", "right_hip")]].mean(axis=1)
    pad = 0.5 * (boxes_px[:, 3] - boxes_px[:, 1])
    inside = ((hips[:, 0] >= boxes_px[:, 0] - pad) & (hips[:, 0] <= boxes_px[:, 2] + pad) &
              (hips[:, 1] >= boxes_px[:, 1] - pad) & (hips[:, 1] <= boxes_px[:, 3] + pad))
    return skeleton.detected() & (np.nanmean(ankles[..., 1], axis=1) > height_px / 2) & inside


def analyzed(clip: Path) -> dict:
    """`tennis-coach analyze` on the clip: strokes, their names and the hitting side."""
    from tennis_coach.analysis import analyze

    result = analyze(clip)
    return {"strokes": len(result.strokes), "labels": [s.label for s in result.strokes],
            "handedness": result.handedness,
            "contacts": [s.contact_frame for s in result.strokes]}


def broadcast() -> dict:
    clips = sorted((require_shared_data() / "broadcast").glob("*.mp4"))
    out, sheet = {}, []
    for clip in clips:
        before = full_size_only(clip)
        scan, track, scale = search(clip, "near", 0, None, PoseOptions().max_side_px)
        after = extract_skeleton(clip)
        height = after.skeleton.image_size[1]
        boxes = track.boxes_px / scale  # original pixels
        kept = ~scan.dropped
        dimmed = scan.dimmed
        row = {"frames": int(after.n_frames), "dimmed": int(dimmed.sum()),
               "paused": int((scan.paused & ~dimmed).sum()), "player": after.player,
               "pose_s": {"before": None if isinstance(before, Exception) else before.elapsed_s,
                          "after": after.elapsed_s}}
        for name, run in (("before", before), ("after", after)):
            found = (np.zeros(len(kept), bool) if isinstance(run, Exception)
                     else on_player(run.skeleton, boxes, height))
            detected = (np.zeros(len(kept), bool) if isinstance(run, Exception)
                        else run.skeleton.detected())
            row[name] = {"skeleton": int(detected.sum()), "on_near_player": int(found.sum()),
                         "share_not_dimmed": round(float(found[~dimmed].mean()), 4),
                         "share_not_dropped": round(float(found[kept].mean()), 4)}
        row["analyze"] = analyzed(clip)
        out[clip.name] = row
        print(f"{clip.name}: on the near player, dimmed frames left out: before "
              f"{row['before']['share_not_dimmed']:.1%}, after {row['after']['share_not_dimmed']:.1%}"
              f" (all dropped frames left out: {row['before']['share_not_dropped']:.1%} -> "
              f"{row['after']['share_not_dropped']:.1%}); {row['dimmed']} dimmed, "
              f"{row['paused']} paused; analyze: {row['analyze']}")
        sheet.append(contact_row(clip, after.skeleton, boxes, kept))
    path = RESULTS / "far_players_contact.png"
    RESULTS.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), np.vstack(sheet))
    print("contact sheet:", path)
    return out


def contact_row(clip: Path, skeleton, boxes_px: np.ndarray, kept: np.ndarray) -> np.ndarray:
    """`SHEET_FRAMES` frames of the clip (not dropped ones), the skeleton drawn, cut around the
    near player's box and labelled with the frame number."""
    from tennis_coach.video import iter_frames

    frames = list(np.flatnonzero(kept)[np.linspace(0, kept.sum() - 1, SHEET_FRAMES).astype(int)])
    tiles = []
    for frame in iter_frames(clip):
        if frame.index not in frames:
            continue
        image = frame.image.copy()
        cv2.line(image, (0, image.shape[0] // 2), (image.shape[1], image.shape[0] // 2),
                 (0, 255, 255), 1)
        draw_skeleton(image, skeleton, frame.index)
        tile = cv2.resize(image, (424, 192))
        cv2.putText(tile, f"{clip.stem}:{frame.index}", (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.55,
                    (0, 0, 255), 2)
        tiles.append(tile)
    return np.vstack([np.hstack(tiles[:3]), np.hstack(tiles[3:6])])


def draw_skeleton(image: np.ndarray, skeleton, frame: int) -> None:
    """The frame's skeleton in red, its ankles in yellow."""
    k = int(np.flatnonzero(skeleton.frame_index == frame)[0])
    names = skeleton.joint_names
    xy = skeleton.xy[k]
    for a, b in BONES:
        p, q = xy[names.index(a)], xy[names.index(b)]
        if np.isfinite(p).all() and np.isfinite(q).all():
            cv2.line(image, tuple(int(v) for v in p), tuple(int(v) for v in q), (0, 0, 255), 2)
    for name in ("left_ankle", "right_ankle"):
        if np.isfinite(xy[names.index(name)]).all():
            cv2.circle(image, tuple(int(v) for v in xy[names.index(name)]), 3, (0, 255, 255), -1)


def strokes7_clips(n: int) -> list[Path]:
    """`n` strokes7 clips spread over the classes."""
    clips = sorted((require_shared_data() / "strokes7").glob("*/*.mp4"))
    return [clips[k] for k in np.linspace(0, len(clips) - 1, n).astype(int)]


def identity() -> dict:
    """extract_skeleton on 3 strokes7 clips against the cached skeletons (made before)."""
    out = {}
    for clip in strokes7_clips(3):
        cached = load_keypoints(pose_cache_path(clip, CACHE))
        with tempfile.TemporaryDirectory() as tmp:  # through the cache's file format (rounding)
            now = load_keypoints(extract_skeleton(clip).skeleton.save(Path(tmp) / "now.json"))
        same = np.array_equal(np.nan_to_num(cached.points, nan=-1.0),
                              np.nan_to_num(now.points, nan=-1.0))
        out[f"{clip.parent.name}/{clip.name}"] = {
            "identical": bool(same),
            "max_abs_diff_px": float(np.nanmax(np.abs(cached.points - now.points)))}
        print(f"{clip.parent.name}/{clip.name}: identical to the cached skeleton: {same}")
    return out


def speed(n_clips: int = 6, repeats: int = 3) -> dict:
    """Pose time per clip with the small-player check and without it (the path before issue 23),
    interleaved; the ratio of the medians per clip."""
    ratios, rows = [], {}
    for clip in strokes7_clips(n_clips):
        extract_skeleton(clip)  # warm: imports, model, the clip in the page cache
        times = {"before": [], "after": []}
        for _ in range(repeats):
            for name in ("before", "after"):
                t0 = time.perf_counter()
                full_size_only(clip) if name == "before" else extract_skeleton(clip)
                times[name].append(time.perf_counter() - t0)
        ratio = float(np.median(times["after"]) / np.median(times["before"]))
        ratios.append(ratio)
        rows[f"{clip.parent.name}/{clip.name}"] = {**times, "ratio": ratio}
        print(f"{clip.parent.name}/{clip.name}: after / before {ratio:.3f}")
    print(f"median ratio over {n_clips} clips: {np.median(ratios):.3f}")
    return {"clips": rows, "median_ratio": float(np.median(ratios))}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["broadcast", "identity", "speed"])
    what = parser.parse_args().what
    results = {"broadcast": broadcast, "identity": identity, "speed": speed}[what]()
    print("saved", save_results(f"far_players_{what}", results))
