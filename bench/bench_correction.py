"""Correction and scores (issue 7): held-out experts, injected faults, amateurs, invariance, speed.

    python bench/bench_correction.py experts     # held-out strokes7 blocks: scores per class
    python bench/bench_correction.py faults      # injected faults of 5-30 deg: advice and scores
    python bench/bench_correction.py amateurs    # THETIS clips vs held-out experts; Kinect AUC
    python bench/bench_correction.py invariance  # mirrored clip, two runs identical
    python bench/bench_correction.py speed       # analyze vs pose on a 2 s clip; one correction

Tuning and reporting data are the same strokes7 clips here (there is no second expert set): the
score constants were set on the held-out-block figures of `experts`, so say so when quoting them.
Each figure is printed and saved in bench/results/correction_<what>.json.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _shared import SHARED_DATA as DATA, RESULTS  # noqa: E402

from tennis_coach.classify.training import (block_groups, clip_number, discover,  # noqa: E402
                                            load_skeletons)
from tennis_coach.correction.build import expert_window  # noqa: E402
from tennis_coach.correction.correct import correct_stroke  # noqa: E402
from tennis_coach.correction.reference import GRID_S, build_library  # noqa: E402
from tennis_coach.kinematics import clean  # noqa: E402
from tennis_coach.pose.sequence import SkeletonSequence  # noqa: E402
from tennis_coach.segment import main_stroke  # noqa: E402
from tennis_coach.analysis import helper_models, side_and_strokes  # noqa: E402

CACHE = Path(".cache")
HELPERS = helper_models()  # the shipped hand and contact models, loaded once
FAULT_SIZES_DEG = (0, 5, 10, 20, 30)
FAULT_JOINTS = {"knee": ("knee", ("ankle", "heel", "foot_index"), "right_knee", -1.0),
                "hip": ("hip", ("knee", "ankle", "heel", "foot_index"), "right_hip", 1.0),
                "elbow": ("elbow", ("wrist", "index"), "elbow", 1.0),
                "shoulder": ("shoulder", ("elbow", "wrist", "index"), "shoulder", 1.0)}
FAULT_PHASES = ("backswing", "forward_swing", "follow_through")
RAMP_FRAMES = 2
FAULT_STROKE_STRIDE = 3  # every third held-out stroke (47 of 140) keeps the run near 5 minutes


def strokes7() -> tuple[list[str], list[int], list[SkeletonSequence], list[str]]:
    dataset = discover(DATA / "strokes7")
    kept, skeletons, _ = load_skeletons(dataset, CACHE, progress=False)
    numbers = np.array([clip_number(p) for p in kept.paths])
    groups = block_groups(np.array(kept.labels), numbers, 5)
    return list(kept.labels), list(groups), skeletons, [str(p) for p in kept.paths]


def prepare(skeleton: SkeletonSequence):
    """Cleaned right-handed sequence, side, and its main stroke (segmenter, else peak speed),
    on the side and at the contact `analyze` finds (the shipped hand and contact models)."""
    hands, contacts = HELPERS
    side, prepared, _ = side_and_strokes(skeleton, clean(skeleton)[0], "auto", hands)
    stroke, found = main_stroke(prepared)
    return prepared, side, contacts.refine(prepared, [stroke])[0], found


def reference_window(skeleton: SkeletonSequence, source: str):
    """The expert window `tennis-coach reference build` takes from a clip."""
    return expert_window(skeleton, source, hand_model=HELPERS[0], contact_model=HELPERS[1])


def held_out_libraries(labels, groups, skeletons, paths):
    windows = [reference_window(s, p) for s, p in zip(skeletons, paths)]
    libraries = {}
    for block in sorted(set(groups)):
        train: dict[str, list] = {}
        for label, group, window in zip(labels, groups, windows):
            if group != block:
                train.setdefault(label, []).append(window)
        libraries[block] = build_library(train)
    return libraries


def score(skeleton: SkeletonSequence, label: str, library):
    prepared, side, stroke, found = prepare(skeleton)
    return correct_stroke(prepared, stroke, label, side, library), found


def run_experts() -> dict:
    labels, groups, skeletons, paths = strokes7()
    libraries = held_out_libraries(labels, groups, skeletons, paths)
    per_class: dict[str, list[float]] = {}
    not_found = 0
    for label, group, skeleton in zip(labels, groups, skeletons):
        correction, found = score(skeleton, label, libraries[group])
        not_found += not found
        per_class.setdefault(label, []).append(
            correction.assessment.score if correction.scored else float("nan"))
    table = {label: {"median": round(float(np.nanmedian(v)), 1),
                     "p10": round(float(np.nanpercentile(v, 10)), 1), "n": len(v),
                     "not_scored": int(np.isnan(v).sum())} for label, v in per_class.items()}
    for label, row in table.items():
        print(f"  {label:>9}: median {row['median']:5.1f}  10th percentile {row['p10']:5.1f}  "
              f"({row['n']} held-out strokes, {row['not_scored']} not scored)")
    allv = np.concatenate(list(per_class.values()))
    print(f"  all: median {np.nanmedian(allv):.1f}, 10th percentile {np.nanpercentile(allv, 10):.1f};"
          f" segmenter found no stroke in {not_found} clips (scored around the peak speed)")
    return {"per_class": table, "segmenter_missed": not_found}


def inject(skeleton: SkeletonSequence, side: str, joint: str, frames: tuple[int, int],
           size_deg: float, direction: float) -> SkeletonSequence | None:
    """Rotate the distal keypoints of `side`'s joint during frames [a, b) so its unsigned 2D
    angle changes by `direction * size_deg` (smooth onset and offset); None if that would fold
    the angle through 0 or 180 deg."""
    from tennis_coach.kinematics import joint_angles

    centre, distal, _, _ = FAULT_JOINTS[joint]
    names = skeleton.joint_names
    points = skeleton.points.copy()
    a, b = frames
    frame = np.arange(skeleton.n_frames)
    inside = np.minimum(frame - a + 1, b - frame) / (RAMP_FRAMES + 1)  # 1 = a full ramp in
    weight = 0.5 - 0.5 * np.cos(np.pi * np.clip(inside, 0, 1))  # raised-cosine onset, offset
    column = f"{side}_{joint}_deg"
    before = joint_angles(skeleton)[column].to_numpy()

    def rotated(sign: float) -> np.ndarray:
        out = points.copy()
        c = out[:, names.index(f"{side}_{centre}"), :2]
        angle = np.radians(sign * size_deg * weight)
        cos, sin = np.cos(angle)[:, None], np.sin(angle)[:, None]
        for name in distal:
            j = names.index(f"{side}_{name}")
            v = out[:, j, :2] - c
            out[:, j, :2] = c + np.column_stack([cos[:, 0] * v[:, 0] - sin[:, 0] * v[:, 1],
                                                 sin[:, 0] * v[:, 0] + cos[:, 0] * v[:, 1]])
        return out

    for sign in (1.0, -1.0):
        moved = rotated(sign)
        after = joint_angles(skeleton.replace(points=moved))[column].to_numpy()
        change = after[a:b] - before[a:b]
        if not np.isfinite(change).any():
            return None
        if np.nanmedian(change) * direction > 0:
            full = np.abs(np.nanmedian(change[weight[a:b] == 1.0])) if (weight[a:b] == 1).any() else 0
            return skeleton.replace(points=moved) if full >= 0.8 * size_deg else None
    return None


def _plain(value):
    return value.item() if hasattr(value, "item") else str(value)


def _cells(correction) -> list[tuple]:
    return [(c.channel, c.phase, c.mean_z, c.rms_z, c.mean_deviation)
            for c in correction.assessment.cells]


def run_faults(stride: int = FAULT_STROKE_STRIDE) -> dict:
    labels, groups, skeletons, paths = strokes7()
    libraries = held_out_libraries(labels, groups, skeletons, paths)
    cases, skipped = [], 0
    for k, (label, group, skeleton) in enumerate(zip(labels, groups, skeletons)):
        if k % stride:
            continue
        library = libraries[group]
        clean_run, _ = score(skeleton, label, library)
        if not clean_run.scored:
            continue
        prepared, side, stroke, _ = prepare(skeleton)
        fps = prepared.fps
        for joint, (_, _, channel, flex_sign) in FAULT_JOINTS.items():
            if channel in clean_run.deviation.unreliable:
                continue
            for phase in FAULT_PHASES:
                span = clean_run.deviation.phases.get(phase)
                if span is None or span[1] - span[0] < 3:
                    continue
                frames = tuple(int(round(stroke.contact + GRID_S[min(i, len(GRID_S) - 1)] * fps))
                               for i in span)
                frames = (max(frames[0], 0), min(frames[1], skeleton.n_frames))
                for direction in (1.0, -1.0):
                    scores, top = [clean_run.assessment.score], {}
                    cells = {0: _cells(clean_run)}
                    for size in FAULT_SIZES_DEG[1:]:
                        faulted = inject(skeleton, side, joint, frames, size, direction)
                        if faulted is None:
                            break
                        result, _ = score(faulted, label, library)
                        if not result.scored:
                            break
                        scores.append(result.assessment.score)
                        cells[size] = _cells(result)
                        advice = result.assessment.advice
                        first = advice[0] if advice else None
                        top[size] = (first is not None and first.channel == channel
                                     and first.phase == phase,
                                     first is not None and first.channel == channel
                                     and np.sign(first.deviation) == direction * flex_sign,
                                     any(a.channel == channel for a in advice))
                    if len(scores) < len(FAULT_SIZES_DEG):
                        skipped += 1
                        continue
                    rho = (spearmanr(FAULT_SIZES_DEG, scores).statistic if np.ptp(scores) > 0
                           else np.nan)
                    cases.append({"label": label, "joint": joint, "phase": phase,
                                  "direction": direction, "scores": scores,
                                  "spearman": None if np.isnan(rho) else float(rho),
                                  "top": {str(k): v for k, v in top.items()},
                                  "channel": channel, "sign": direction * flex_sign,
                                  "cells": cells})
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "correction_fault_cases.json").write_text(json.dumps(cases, default=_plain))
    out: dict = {"cases": len(cases), "skipped_cases": skipped}
    for size in FAULT_SIZES_DEG[1:]:
        named = [c["top"][str(size)][0] for c in cases]
        direction_ok = [c["top"][str(size)][1] for c in cases if c["top"][str(size)][0]]
        cost = [c["scores"][0] - c["scores"][FAULT_SIZES_DEG.index(size)] for c in cases]
        in_advice = float(np.mean([c["top"][str(size)][2] for c in cases]))
        out[f"{size}deg"] = {"top_advice_names_joint_and_phase": round(float(np.mean(named)), 3),
                             "direction_right_when_named": round(float(np.mean(direction_ok)), 3)
                             if direction_ok else None,
                             "mean_score_cost": round(float(np.nanmean(cost)), 2),
                             "joint_in_any_advice": round(in_advice, 3)}
        print(f"  {size:2d} deg: top advice names joint and phase {np.mean(named):.1%}, direction "
              f"right when named {np.mean(direction_ok) if direction_ok else float('nan'):.1%}, "
              f"mean score cost {np.nanmean(cost):.1f}; the joint in any of the advice {in_advice:.1%}")
    rhos = [c["spearman"] for c in cases if c["spearman"] is not None]
    out["median_spearman"] = round(float(np.median(rhos)), 3) if rhos else None
    print(f"  {len(cases)} cases ({skipped} skipped: the fault would fold the angle through "
          f"straight, or a stroke was not scored); median Spearman(size, score) "
          f"{out['median_spearman']}")
    return out


def run_speed() -> dict:
    clip = DATA / "strokes7" / "forehand" / "forehand1.mp4"
    exe = str(Path(sys.executable).with_name("tennis-coach"))
    times: dict[str, list[float]] = {"pose": [], "analyze": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(3):
            for name, args in (("pose", ["pose", str(clip), "-o", tmp, "--quiet"]),
                               ("analyze", ["analyze", str(clip), "-o", tmp, "--quiet"])):
                start = time.perf_counter()
                subprocess.run([exe, *args], check=True, capture_output=True)
                times[name].append(time.perf_counter() - start)
    labels, groups, skeletons, paths = strokes7()
    library = build_library({l: [reference_window(s, p) for ll, s, p in zip(labels, skeletons, paths)
                                 if ll == l] for l in set(labels)})
    prepared, side, stroke, _ = prepare(skeletons[0])
    correct_stroke(prepared, stroke, labels[0], side, library)  # warm-up
    one = []
    for skeleton, label in zip(skeletons[:40], labels[:40]):
        prepared, side, stroke, _ = prepare(skeleton)
        start = time.perf_counter()
        correct_stroke(prepared, stroke, label, side, library)
        one.append(time.perf_counter() - start)
    out = {"pose_s": [round(t, 3) for t in times["pose"]],
           "analyze_s": [round(t, 3) for t in times["analyze"]],
           "ratio_of_medians": round(float(np.median(times["analyze"]) / np.median(times["pose"])), 3),
           "one_correction_ms_median": round(1000 * float(np.median(one)), 2),
           "one_correction_ms_max": round(1000 * float(np.max(one)), 2)}
    print(f"  analyze / pose on {clip.name} (interleaved, 3 runs, medians): "
          f"{out['ratio_of_medians']}  ({np.median(times['analyze']):.2f} s vs "
          f"{np.median(times['pose']):.2f} s)")
    print(f"  one stroke's correction (3 chains x 2 modes, alignment, scores): median "
          f"{out['one_correction_ms_median']} ms, max {out['one_correction_ms_max']} ms (40 strokes)")
    return out


def run_invariance() -> dict:
    from tennis_coach.analysis import analyze
    from tennis_coach.kinematics import mirror
    from tennis_coach.pose.sequence import load_keypoints

    labels, groups, skeletons, paths = strokes7()
    diffs, identical = [], True
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(0, len(skeletons), 7):
            original = Path(tmp) / f"clip{k}.json"
            mirrored = Path(tmp) / f"mirror{k}.json"
            skeletons[k].save(original)
            mirror(load_keypoints(original)).save(mirrored)  # the mirror of that very file
            a = analyze(original)
            b = analyze(mirrored, handedness="left" if a.handedness == "right" else "right")
            again = analyze(original)
            identical &= json.dumps(a.to_dict()) == json.dumps(again.to_dict())
            for sa, sb in zip(a.strokes, b.strokes):
                if sa.correction and sb.correction and sa.correction.scored and sb.correction.scored:
                    diffs.append(abs(sa.correction.assessment.score - sb.correction.assessment.score))
    out = {"strokes_compared": len(diffs), "max_score_difference": round(float(max(diffs)), 2),
           "two_runs_identical_json": bool(identical)}
    print(f"  mirrored clip (other hand): max score difference {out['max_score_difference']} over "
          f"{len(diffs)} strokes; two runs identical JSON: {identical}")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["experts", "faults", "amateurs", "invariance", "speed"])
    parser.add_argument("--stride", type=int, default=FAULT_STROKE_STRIDE,
                        help="faults: every STRIDE-th stroke (default 3)")
    args = parser.parse_args()
    if not DATA.exists():
        sys.exit(f"needs the real data in {DATA}")
    runs = {"experts": run_experts, "faults": lambda: run_faults(args.stride),
            "amateurs": run_amateurs, "invariance": run_invariance, "speed": run_speed}
    result = runs[args.what]()
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"correction_{args.what}.json").write_text(json.dumps(result, indent=2))


THETIS_CLASSES = {"backhand": "backhand", "foreopen": "forehand", "serkick": "serve"}


def run_amateurs() -> dict:
    """THETIS amateur clips (whole video pipeline) against held-out experts of the same class."""
    from tennis_coach.correction.reference import load_library
    from tennis_coach.pipeline import extract_skeleton

    experts = run_experts()["per_class"]
    library = load_library()
    rows = []
    for clip in sorted((DATA / "thetis_clips").glob("*.*")):
        label = next((v for k, v in THETIS_CLASSES.items() if k in clip.stem), None)
        if label is None:
            continue
        correction, _ = score(extract_skeleton(clip).skeleton, label, library)
        rows.append({"clip": clip.name, "class": label,
                     "score": correction.assessment.score if correction.scored else None,
                     "reason": correction.reason,
                     "top_advice": correction.assessment.advice[0].message
                     if correction.scored and correction.assessment.advice else ""})
    out: dict = {"clips": rows, "by_class": {}}
    for label in sorted({r["class"] for r in rows}):
        scores = [r["score"] for r in rows if r["class"] == label and r["score"] is not None]
        out["by_class"][label] = {"amateur_median": float(np.median(scores)) if scores else None,
                                  "held_out_expert_median": experts[label]["median"]}
        print(f"  {label:>9}: amateurs median {out['by_class'][label]['amateur_median']} "
              f"({len(scores)} clips) vs held-out experts {experts[label]['median']}")
    for r in rows:
        print(f"    {r['clip']}: {r['score']} {r['reason']} {r['top_advice']}")
    out["kinect_auc"] = kinect_auc()
    return out


# THETIS Kinect skeletons: 225 values = 5 key postures x 15 joints x (x, y, z). The joint order
# is not documented; it was read from the data (mean positions and the most rigid joint pairs):
KINECT_JOINTS = {"head": 0, "l_elbow": 1, "l_foot": 2, "l_hand": 3, "l_hip": 4, "l_knee": 5,
                 "l_shoulder": 6, "neck": 7, "r_elbow": 8, "r_foot": 9, "r_hand": 10, "r_hip": 11,
                 "r_knee": 12, "r_shoulder": 13, "torso": 14}


def kinect_angles(values: np.ndarray) -> np.ndarray:
    """(n, 5, 9) 3D angles (deg) at the key postures: elbow, knee, shoulder, hip of the hitting
    side (the hand that travels more across the postures), then of the other side, then the
    trunk's inclination from the vertical."""
    joints = values.reshape(len(values), 5, 15, 3)

    def at(name: str) -> np.ndarray:
        return joints[:, :, KINECT_JOINTS[name]]

    def between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        cos = (u * v).sum(-1) / np.linalg.norm(u, axis=-1) / np.linalg.norm(v, axis=-1)
        return np.degrees(np.arccos(np.clip(cos, -1, 1)))

    down = at("torso") - at("neck")
    sides = {}
    for side in ("l", "r"):
        def j(name: str, side: str = side) -> np.ndarray:
            return at(f"{side}_{name}")
        sides[side] = [180 - between(j("hand") - j("elbow"), j("shoulder") - j("elbow")),
                       180 - between(j("foot") - j("knee"), j("hip") - j("knee")),
                       between(j("elbow") - j("shoulder"), down),
                       between(j("knee") - j("hip"), down)]
    travel = {side: np.linalg.norm(np.diff(at(f"{side}_hand"), axis=1), axis=-1).sum(1)
              for side in ("l", "r")}
    right = travel["r"] >= travel["l"]
    hitting = [np.where(right[:, None], r, l) for r, l in zip(sides["r"], sides["l"])]
    other = [np.where(right[:, None], l, r) for r, l in zip(sides["r"], sides["l"])]
    trunk = between(at("neck") - at("torso"), np.array([0.0, 1.0, 0.0]))
    return np.stack(hitting + other + [trunk], axis=-1)


def kinect_auc() -> dict:
    """Amateurs vs experts on the Kinect key postures: our deviation formula (whole-stroke
    offsets and local deviations in expert spreads, RMS with the score's tolerance) and the plain
    median/MAD baseline, each sequence against its class's experts without itself."""
    from scipy.io import loadmat
    from sklearn.metrics import roc_auc_score

    from tennis_coach.correction.reference import SPREAD_FLOOR_DEG, spreads
    from tennis_coach.correction.scoring import POWER, TOLERANCE_Z

    folder = DATA / "thetis_skeleton_features"
    sets = [loadmat(folder / f"Normal_{kind}_Files.mat") for kind in ("Amateurs", "Experts")]
    angles = np.concatenate([kinect_angles(m["Input_Activities"]) for m in sets])
    labels = np.concatenate([m["Input_Labels"].ravel() for m in sets])
    expert = np.concatenate([np.zeros(len(sets[0]["Input_Labels"])),
                             np.ones(len(sets[1]["Input_Labels"]))]).astype(bool)
    ours, plain = np.zeros(len(angles)), np.zeros(len(angles))
    for i in range(len(angles)):
        others = (labels == labels[i]) & expert
        others[i] = False
        experts = angles[others]
        median = np.median(experts, axis=0)
        local_spread, offset_spread = spreads(experts - median)
        deviation = angles[i] - median
        offset = np.median(deviation, axis=0)
        z = np.concatenate([np.abs(offset / offset_spread),
                            np.abs((deviation - offset) / local_spread).ravel()])
        ours[i] = np.mean(z ** POWER) ** (1 / POWER)
        mad = np.maximum(1.4826 * np.median(np.abs(experts - median), axis=0), 1e-6)
        plain[i] = np.mean(np.abs(deviation / mad))
    result = {"ours": round(float(roc_auc_score(~expert, ours)), 3),
              "plain_median_mad": round(float(roc_auc_score(~expert, plain)), 3),
              "tolerance_z": TOLERANCE_Z, "spread_floor_deg": SPREAD_FLOOR_DEG,
              "n_amateurs": int((~expert).sum()), "n_experts": int(expert.sum())}
    print(f"  Kinect key postures, amateurs vs experts AUC: our formula {result['ours']}, plain "
          f"median/MAD {result['plain_median_mad']} ({result['n_amateurs']} amateur and "
          f"{result['n_experts']} expert sequences, each against its class's other experts)")
    return result


if __name__ == "__main__":
    main()
