"""Issue 23 measurements: players filmed from afar (the small-player path, `small_player.py`).

    python bench/bench_far_players.py broadcast  # ../shared/data/broadcast: skeleton on the near
                                                 # player before/after, contact sheet, analyze
    python bench/bench_far_players.py identity   # 3 strokes7 clips: the same skeleton as cached
    python bench/bench_far_players.py speed      # strokes7 clips: pose time with and without the
                                                 # small-player check, paired, medians
    python bench/bench_far_players.py behind     # keypoints_movenet's match shots (the broadcast
                                                 # view from behind): analyze per match
    python bench/bench_far_players.py behind-training  # those shots in training: a quick screen

"Before" is the full-size path alone (`pipeline.run_if_small` switched off: the pose stage as it
was before issue 23). A skeleton is "on the near player" when its ankles lie on the near half of
the picture (below its middle: the net is above it in these clips, the far player's feet far
above) and its hips inside the near player's box found by the search (widened by half its
height); the contact sheet (`bench/results/far_players_contact.png`) shows it by eye. Frames the
overlay scan drops (dimmed by a video player, or a paused frame repeated) are left out of the
share (both counts are given).

`behind` (`--shots-per-match N`: with models trained on strokes7 and N shots per class of the
other five matches, as the shipped recipe does, one model per match left out): every forehand,
backhand and serve shot of keypoints_movenet (six matches of broadcast video, filmed from high
behind the baseline; 30 frames, about 1 s, each, in coordinates normalised to MoveNet's crop of
the player) goes through `tennis_coach.analyze` as a keypoint file, with the shipped stroke
model (or those models), hand and contact models: the strokes found, the most confident one's
name and the hitting side read (nadal is left-handed, the others right-handed), per match. The
shipped hand model was trained on these shots (its leave-one-match-out figure:
`bench_recognition.py hands`).

`behind-training`: a screen of what training on those shots would do, with one fast member (the
ensemble's extra trees, 300 trees, mirror-averaged) on the true windows: the shots of five
matches added to strokes7 n = 1..20 and the sixth match named (leave-one-match-out), and the
same shots added to every training fold of strokes7's block CV on n = 1..20, for 0, 2, 4, 8, 16
shots per class and match and for all of them; and a model of the shots alone (the other five
matches' shots, no strokes7), which tells whether the view is learnable on its own.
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
from _shared import RESULTS, TUNING_MAX_NUMBER, require_shared_data, save_results  # noqa: E402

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


def behind(shots_per_match: int = 0) -> dict:
    from tennis_coach.analysis import analyze
    from tennis_coach.classify.validation import STROKE_FAMILIES
    from tennis_coach.datasets import match_shots

    shots = match_shots(require_shared_data() / "keypoints_movenet")
    models = _models_without_each_match(shots_per_match) if shots_per_match else {}
    rows = []
    for path, label, match, hand in zip(shots.paths, shots.labels, shots.matches,
                                        shots.handedness):
        if label not in ("forehand", "backhand", "serve"):
            continue
        result = analyze(path, models.get(match), correction=None)
        best = max(result.strokes, key=lambda s: s.probability, default=None)
        rows.append({"shot": f"{match}/{path.name}", "match": match, "true": label,
                     "strokes": len(result.strokes), "named": best.label if best else "none",
                     "hand_true": hand, "hand_read": result.handedness})
    out: dict = {"shots": rows, "matches": {}}
    for match in [*sorted({r["match"] for r in rows}), "all"]:
        mine = [r for r in rows if match in ("all", r["match"])]
        n = len(mine)
        summary = {
            "shots": n,
            "exactly_one_stroke": round(sum(r["strokes"] == 1 for r in mine) / n, 3),
            "none_found": sum(r["strokes"] == 0 for r in mine),
            "class_right": round(sum(r["named"] == r["true"] for r in mine) / n, 3),
            "family_right": round(sum(STROKE_FAMILIES.get(r["named"]) ==
                                      STROKE_FAMILIES[r["true"]] for r in mine) / n, 3),
            "hand_right": round(sum(r["hand_read"] == r["hand_true"] for r in mine) / n, 3),
            "recall": {c: round(float(np.mean([r["named"] == c for r in mine if r["true"] == c])),
                                3) for c in ("forehand", "backhand", "serve")
                       if any(r["true"] == c for r in mine)},
            "named_as": {c: dict(zip(*np.unique([r["named"] for r in mine if r["true"] == c],
                                                return_counts=True)))
                         for c in ("forehand", "backhand", "serve")
                         if any(r["true"] == c for r in mine)}}
        summary["named_as"] = {c: {k: int(v) for k, v in d.items()}
                               for c, d in summary["named_as"].items()}
        out["matches"][match] = summary
        print(f"{match}: {n} shots; one stroke {summary['exactly_one_stroke']:.1%} "
              f"({summary['none_found']} none); class {summary['class_right']:.1%}, family "
              f"{summary['family_right']:.1%}, hand {summary['hand_right']:.1%}; recall "
              f"{summary['recall']}; named as {summary['named_as']}", flush=True)
    return out


def _models_without_each_match(shots_per_match: int) -> dict:
    """Per match, a stroke model trained as `train strokes7 --extra-shots keypoints_movenet
    --shots-per-match N` does, but without that match's shots."""
    from tennis_coach.classify.model_files import StrokeModel
    from tennis_coach.classify.training import ShotRows, TrainingOptions
    from tennis_coach.datasets import block_groups, discover, load_skeletons
    from tennis_coach.features import pair_matrix
    from tennis_coach.segment import stroke_contacts

    options = TrainingOptions()
    config = options.feature_config
    dataset, skeletons, _ = load_skeletons(discover(require_shared_data() / "strokes7"), CACHE,
                                           progress=False)
    labels = np.array(dataset.labels)
    groups = block_groups(labels, np.array(dataset.clip_numbers), options.n_blocks)
    X = pair_matrix(skeletons, config, contacts=stroke_contacts(skeletons, config))
    every = ShotRows.read(str(require_shared_data() / "keypoints_movenet"), shots_per_match,
                          sorted(set(labels)), config, options.random_state)
    models = {}
    for match in sorted(set(every.shots.matches)):
        keep = np.flatnonzero(every.shots.matches != match)
        rows = ShotRows(every.folder, every.shots.subset(keep), every.X[keep])
        estimator = rows.fitted(options.estimator(), X, labels, groups)
        models[match] = StrokeModel(estimator, config, {"name": f"without {match}"})
        print(f"  model without {match}'s shots: fitted", flush=True)
    return models


def behind_training() -> dict:
    from sklearn.ensemble import ExtraTreesClassifier

    from tennis_coach.classify.ensemble import MirrorAveragedClassifier
    from tennis_coach.classify.training import TrainingOptions
    from tennis_coach.classify.validation import STROKE_FAMILIES
    from tennis_coach.datasets import block_groups, discover, load_skeletons, match_shots
    from tennis_coach.features import pair_matrix
    from tennis_coach.segment import stroke_contacts

    config = TrainingOptions().feature_config
    found = discover(require_shared_data() / "strokes7")
    found = found.subset(np.flatnonzero(found.clip_numbers <= TUNING_MAX_NUMBER))
    dataset, skeletons, _ = load_skeletons(found, CACHE, progress=False)
    labels = np.array(dataset.labels)
    groups = block_groups(labels, np.array(dataset.clip_numbers), 5)
    X = pair_matrix(skeletons, config, contacts=stroke_contacts(skeletons, config))
    shots = match_shots(require_shared_data() / "keypoints_movenet")
    keep = np.isin(shots.labels, ["forehand", "backhand", "serve"])
    sequences = [load_keypoints(p) for p, k in zip(shots.paths, keep) if k]
    shot_X = pair_matrix(sequences, config, contacts=stroke_contacts(sequences, config))
    shot_labels, matches = shots.labels[keep], shots.matches[keep]
    family = np.vectorize(lambda c: STROKE_FAMILIES.get(c, c))
    rng = np.random.default_rng(0)

    def model():
        return MirrorAveragedClassifier(ExtraTreesClassifier(300, random_state=0, n_jobs=2))

    def drawn(mask: np.ndarray, cap: int | None) -> np.ndarray:
        """At most `cap` shots per class and match among `mask` (None: all of them)."""
        if cap is None:
            return np.flatnonzero(mask)
        return np.array([k for m in np.unique(matches[mask]) for c in np.unique(shot_labels)
                         for k in rng.permutation(np.flatnonzero(mask & (matches == m) &
                                                                 (shot_labels == c)))[:cap]],
                        dtype=int)

    def screen(cap: int | None) -> dict:
        named = np.empty(len(shot_labels), object)
        for match in np.unique(matches):
            extra = drawn(matches != match, cap) if cap != 0 else np.zeros(0, int)
            fitted = model().fit(np.concatenate([X, shot_X[extra]]),
                                 np.concatenate([labels, shot_labels[extra]]))
            named[matches == match] = fitted.predict(shot_X[matches == match])
        cv = np.empty(len(labels), object)
        extra = drawn(np.ones(len(shot_labels), bool), cap) if cap != 0 else np.zeros(0, int)
        for block in np.unique(groups):
            train = groups != block
            fitted = model().fit(np.concatenate([X[train], shot_X[extra]]),
                                 np.concatenate([labels[train], shot_labels[extra]]))
            cv[~train] = fitted.predict(X[~train])
        row = {"shots_in_training": len(extra), **named_right("shots", named),
               "strokes7_block_cv": round(float(np.mean(cv == labels)), 3),
               "strokes7_families": round(float(np.mean(family(cv) == family(labels))), 3)}
        print(f"shots per class and match {'all' if cap is None else cap}: {row}", flush=True)
        return row

    def named_right(name: str, named: np.ndarray) -> dict:
        return {f"{name}_leave_one_match_out": round(float(np.mean(named == shot_labels)), 3),
                f"{name}_families": round(float(np.mean(family(named) == family(shot_labels))),
                                          3)}

    rows = {str(cap): screen(cap) for cap in (0, 2, 4, 8, 16, None)}
    alone = np.empty(len(shot_labels), object)
    for match in np.unique(matches):
        fitted = model().fit(shot_X[matches != match], shot_labels[matches != match])
        alone[matches == match] = fitted.predict(shot_X[matches == match])
    rows["shots alone"] = named_right("shots", alone)
    print(f"a model of the shots alone: {rows['shots alone']}")
    return rows


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["broadcast", "identity", "speed", "behind",
                                         "behind-training"])
    parser.add_argument("--shots-per-match", type=int, default=0, metavar="N",
                        help="behind: models trained as `train --extra-shots "
                             "keypoints_movenet --shots-per-match N`, each without the match "
                             "it names")
    args = parser.parse_args()
    what = args.what
    if args.shots_per_match and what != "behind":
        parser.error("--shots-per-match goes with behind")
    runs = {"broadcast": broadcast, "identity": identity, "speed": speed,
            "behind": lambda: behind(args.shots_per_match), "behind-training": behind_training}
    name = what.replace("-", "_") + (f"_shots_{args.shots_per_match}" if args.shots_per_match
                                     else "")
    print("saved", save_results(f"far_players_{name}", runs[what]()))
