"""Correction and scores (issues 7, 18): experts, spreads, injected faults, amateurs, invariance.

    python bench/bench_correction.py experts     # strokes7 professionals: tuning folds, hold-out
    python bench/bench_correction.py spreads     # deviations per joint: pooled 2D, same view, 3D
    python bench/bench_correction.py faults      # faults of 10-50 deg: smallest detected per joint
    python bench/bench_correction.py fallback    # class fallback: nearest reference, swing side
    python bench/bench_correction.py amateurs    # THETIS clips vs hold-out experts; Kinect AUC
    python bench/bench_correction.py invariance  # mirrored clip, two runs identical
    python bench/bench_correction.py speed       # analyze vs pose on a 2 s clip; one correction

The data are used as the recognition issue defines: strokes7 clips n = 1..20 are the tuning set
(5 block folds of consecutive clip numbers, each block scored against a library of the others);
n = 21..35 are the hold-out, scored against a library of n = 1..20, on which nothing is tuned.
The score constants were chosen on the tuning folds of `experts`; say which set a figure comes
from when quoting it. Each figure is printed and saved in bench/results/correction_<what>.json.
"""

from __future__ import annotations

import argparse
import multiprocessing
import warnings
from collections import Counter
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _shared import SHARED_DATA as DATA, RESULTS, TUNING_MAX_NUMBER  # noqa: E402

from tennis_coach.datasets import block_groups, clip_number, discover, load_skeletons  # noqa: E402
from tennis_coach.correction.build import expert_windows  # noqa: E402
from tennis_coach.correction.chains import (CHANNELS, StrokeAngles,  # noqa: E402
                                            angle_between_deg)
from tennis_coach.correction.compare import align_student  # noqa: E402
from tennis_coach.correction.correct import correct_stroke  # noqa: E402
from tennis_coach.correction.view import stroke_view  # noqa: E402
from tennis_coach.correction.reference import (build_library, MIN_VIEW_EXPERTS, StrokeWindow)  # noqa: E402
from tennis_coach.correction.warping import GRID_S  # noqa: E402
from tennis_coach.kinematics import clean, to_right_handed  # noqa: E402
from tennis_coach.pose.sequence import SkeletonSequence  # noqa: E402
from tennis_coach.segment import main_stroke  # noqa: E402
from tennis_coach.classify.helpers import helper_models  # noqa: E402
from tennis_coach.segment import side_and_strokes  # noqa: E402

CACHE = Path(".cache")
HELPERS = helper_models()  # the shipped hand and contact models, loaded once
FAULT_SIZES_DEG = (10, 20, 30, 40, 50)
FAULT_MIN_COST = 10.0  # points a detected fault costs
WHOLE_FAULT_DEG = 20.0
# joint -> (centre, distal joints turned about it, channel, channel sign of the unsigned angle,
# the reference direction's (from, to) joints: the unsigned 3D angle is the one between that
# direction and centre -> first distal joint, as `chains.world_angles_deg` measures it)
FAULT_JOINTS = {"knee": ("knee", ("ankle", "heel", "foot_index"), "right_knee", -1.0,
                         ("hip", "knee")),
                "hip": ("hip", ("knee", "ankle", "heel", "foot_index"), "right_hip", 1.0,
                        ("neck", "pelvis")),
                "elbow": ("elbow", ("wrist", "index"), "elbow", 1.0, ("shoulder", "elbow")),
                "shoulder": ("shoulder", ("elbow", "wrist", "index"), "shoulder", 1.0,
                             ("neck", "pelvis"))}
FAULT_PHASES = ("backswing", "forward_swing", "follow_through")
RAMP_FRAMES = 2


N_BLOCKS = 5


def strokes7() -> tuple[list[str], list[int], list[SkeletonSequence], list[str]]:
    """Every strokes7 clip: labels, block of the tuning folds (-1 for the hold-out), raw
    skeletons, paths."""
    dataset = discover(DATA / "strokes7")
    kept, skeletons, _ = load_skeletons(dataset, CACHE, progress=False)
    numbers = np.array([clip_number(p) for p in kept.paths])
    labels = np.array(kept.labels)
    tuning = numbers <= TUNING_MAX_NUMBER
    groups = np.full(len(labels), -1)
    groups[tuning] = block_groups(labels[tuning], numbers[tuning], N_BLOCKS)
    return list(labels), list(groups), skeletons, [str(p) for p in kept.paths]


def prepare(skeleton: SkeletonSequence):
    """Cleaned right-handed sequence, side, and its main stroke (segmenter, else peak speed),
    on the side and at the contact `analyze` finds (the shipped hand and contact models)."""
    hands, contacts = HELPERS
    side, prepared, _ = side_and_strokes(skeleton, clean(skeleton)[0], "auto", hands)
    stroke, found = main_stroke(prepared)
    return prepared, side, contacts.refine(prepared, [stroke])[0], found


def reference_window(skeleton: SkeletonSequence, source: str) -> dict:
    """The expert windows (2D, and 3D with world landmarks) `tennis-coach reference build`
    takes from a clip."""
    return expert_windows(skeleton, source, hand_model=HELPERS[0], contact_model=HELPERS[1])


def held_out_libraries(labels, groups, windows, min_view_experts: int = 0,
                       blocks: set[int] | None = None) -> dict[int, object]:
    """Per tuning block, the library of the other tuning blocks; for the hold-out (-1), the
    library of every tuning clip. Hold-out clips never enter a library. `windows`: per clip,
    angle source -> window (`reference_window`)."""
    libraries = {}
    for block in sorted(set(groups) if blocks is None else blocks):
        train: dict[str, dict[str, list]] = {"image": {}, "world": {}}
        for label, group, by_source in zip(labels, groups, windows):
            if group != block and group >= 0:
                for name, window in by_source.items():
                    train[name].setdefault(label, []).append(window)
        libraries[block] = build_library(train["image"], min_view_experts=min_view_experts,
                                         world_windows=train["world"])
    return libraries


def score(skeleton: SkeletonSequence, label: str, library):
    prepared, side, stroke, found = prepare(skeleton)
    return correct_stroke(prepared, stroke, label, side, library), found


def score_as_clean(faulted: SkeletonSequence, label: str, library, side: str, stroke):
    """A faulted copy of a clip scored on the clean clip's hitting side and stroke (contact):
    the fault a coach would see, cleaned as any skeleton is, without the hand and contact
    models' second look (which would move the window under the fault)."""
    prepared, _ = to_right_handed(clean(faulted)[0], side)
    return correct_stroke(prepared, stroke, label, side, library)


def expert_rows(which: str = "both", min_view_experts: int = 0) -> list[dict]:
    """Every strokes7 stroke of `which` set ("tuning", "hold-out" or "both") scored as its true
    class against a library without it: the tuning clips by block folds, the hold-out against
    the tuning clips."""
    labels, groups, skeletons, paths = strokes7()
    windows = [reference_window(s, p) if g >= 0 else {}
               for s, p, g in zip(skeletons, paths, groups)]  # hold-out clips build nothing
    blocks = {g for g in groups if which == "both" or (g < 0) == (which == "hold-out")}
    libraries = held_out_libraries(labels, groups, windows, min_view_experts, blocks)
    rows = []
    for label, group, skeleton, path in zip(labels, groups, skeletons, paths):
        if which != "both" and (group < 0) != (which == "hold-out"):
            continue
        correction, found = score(skeleton, label, libraries[group])
        a = correction.assessment
        rows.append({"clip": Path(path).name, "label": label,
                     "set": "tuning" if group >= 0 else "hold-out", "found": bool(found),
                     "score": a.score if a else None, "reason": correction.reason,
                     "view": correction.view.view if correction.view else "unknown",
                     "reference_view": correction.reference_view,
                     "angles": correction.window.angle_source if correction.window else None,
                     "advice": [[a.channel, a.phase, a.deviation, a.z] for a in a.advice]
                     if a else [],
                     "cells": [[c.channel, c.phase, c.z, c.mean_deviation] for c in a.cells]
                     if a else [],
                     "first_advice_z": a.advice[0].z if a and a.advice else 0.0,
                     "first_advice": a.advice[0].message if a and a.advice else ""})
    return rows


def score_table(rows: list[dict]) -> dict:
    """Median and 10th percentile of the scores per class."""
    table = {}
    for label in sorted({r["label"] for r in rows}):
        values = np.array([r["score"] if r["score"] is not None else np.nan
                           for r in rows if r["label"] == label], dtype=float)
        table[label] = {"median": round(float(np.nanmedian(values)), 1),
                        "p10": round(float(np.nanpercentile(values, 10)), 1), "n": len(values),
                        "not_scored": int(np.isnan(values).sum())}
    return table


def consistency(rows: list[dict]) -> dict:
    """Strokes whose first advice lies beyond 4 spreads, how many score below 75, and
    Spearman(score, |z| of the first advice)."""
    scored = [r for r in rows if r["score"] is not None]
    far = [r for r in scored if abs(r["first_advice_z"]) > 4]
    rho = spearmanr([r["score"] for r in scored],
                    [abs(r["first_advice_z"]) for r in scored]).statistic
    return {"first_advice_beyond_4": len(far),
            "of_those_below_75": sum(r["score"] < 75 for r in far),
            "spearman_score_first_advice_z": round(float(rho), 3), "strokes": len(scored)}


def run_experts(which: str = "both") -> dict:
    rows = expert_rows(which)
    out: dict = {"rows": rows}
    sets = [name for name in ("tuning", "hold-out") if which in (name, "both")]
    for name in sets:
        part = [r for r in rows if r["set"] == name]
        out[name] = {"per_class": score_table(part), "consistency": consistency(part)}
    print("  class    " + "".join(f"{name:>38}" for name in sets))
    for label in out[sets[0]]["per_class"]:
        print(f"  {label:>9}: " + "   ".join(
            f"median {t['median']:5.1f} p10 {t['p10']:5.1f} ({t['n']}, {t['not_scored']} not "
            f"scored)" for t in (out[name]["per_class"][label] for name in sets)))
    for name in sets:
        c = out[name]["consistency"]
        print(f"  {name}: {c['of_those_below_75']} of {c['first_advice_beyond_4']} strokes whose "
              f"first advice lies beyond 4 spreads score below 75; Spearman(score, |z| of the "
              f"first advice) {c['spearman_score_first_advice_z']} over {c['strokes']} strokes")
    return out


def inject(skeleton: SkeletonSequence, side: str, joint: str, frames: tuple[int, int],
           size_deg: float, direction: float) -> SkeletonSequence | None:
    """Turn the distal 3D world joints of `side`'s joint about it during frames [a, b) (smooth
    onset and offset), in the plane of its two segments, so that its unsigned 3D angle changes
    by `direction * size_deg`; None if that would fold the angle through 0 or 180 deg. The 2D
    keypoints are left as they are: the scores read the 3D angles."""
    centre, distal, _, _, (ref_a, ref_b) = FAULT_JOINTS[joint]
    names = skeleton.joint_names
    world = skeleton.world_xyz.copy()
    a, b = frames
    frame = np.arange(skeleton.n_frames)
    inside = np.minimum(frame - a + 1, b - frame) / (RAMP_FRAMES + 1)  # 1 = a full ramp in
    weight = 0.5 - 0.5 * np.cos(np.pi * np.clip(inside, 0, 1))  # raised-cosine onset, offset
    side_of = {name: f"{side}_{name}" if name not in ("neck", "pelvis") else name
               for name in (centre, *distal, ref_a, ref_b)}
    at = {name: names.index(full) for name, full in side_of.items()}
    reference = world[:, at[ref_b]] - world[:, at[ref_a]]
    before = angle_between_deg(reference, world[:, at[distal[0]]] - world[:, at[centre]])
    turn_in_plane(world, at[centre], [at[d] for d in distal], reference,
                  np.radians(direction * size_deg * weight))
    after = angle_between_deg(reference, world[:, at[distal[0]]] - world[:, at[centre]])
    plateau = (weight == 1.0) & (frame >= a) & (frame < b)
    change = (after - before)[plateau] * direction
    if not np.isfinite(change).any() or np.nanmedian(change) < 0.8 * size_deg:
        return None
    return skeleton.replace(world_xyz=world)


def turn_in_plane(world: np.ndarray, centre: int, moved: list[int], reference: np.ndarray,
                  angle_rad: np.ndarray) -> None:
    """Rotate the joints `moved` of (T, J, 3) `world` about joint `centre`, in place, by
    `angle_rad` (T,) about the normal of (reference, centre -> first moved joint): a positive
    angle opens the angle between the two."""
    c = world[:, centre]
    normal = np.cross(reference, world[:, moved[0]] - c)
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.where(length > 1e-9, normal / np.maximum(length, 1e-12), 0.0)
    angle = np.where(length[:, 0] > 1e-9, np.nan_to_num(angle_rad), 0.0)[:, None]
    cos, sin = np.cos(angle), np.sin(angle)
    for j in moved:
        v = world[:, j] - c
        world[:, j] = c + (v * cos + np.cross(normal, v) * sin
                           + normal * (normal * v).sum(axis=1, keepdims=True) * (1 - cos))


def _plain(value):
    return value.item() if hasattr(value, "item") else str(value)


def detected(result, clean_score: float, channel: str, phase: str, sign: float) -> dict:
    """Is the fault among the first three advice (joint, phase, direction), does the score
    fall by at least 10 points, and both."""
    advice = result.assessment.advice
    named = any(a.channel == channel and a.phase == phase and np.sign(a.deviation) == sign
                for a in advice)
    cost = clean_score - result.assessment.score
    return {"named": bool(named), "cost": round(float(cost), 2),
            "detected": bool(named and cost >= FAULT_MIN_COST)}


_FAULT_STATE: dict = {}  # what the forked workers of `fault_cases` read


def fault_cases(labels, groups, skeletons, libraries, which: str, workers: int) -> list[dict]:
    """Every stroke of `which` set, every joint, main phase, direction and size of fault; the
    strokes shared out over `workers` forked processes."""
    _FAULT_STATE.update(labels=labels, groups=groups, skeletons=skeletons, libraries=libraries)
    chosen = [k for k, group in enumerate(groups) if (group < 0) == (which == "hold-out")]
    with multiprocessing.get_context("fork").Pool(workers) as pool:
        per_stroke = list(tqdm(pool.imap(_stroke_faults, chosen), total=len(chosen),
                               desc="faults"))
    return [case for cases in per_stroke for case in cases]


def _stroke_faults(k: int) -> list[dict]:
    """The fault cases of stroke k (`fault_cases`)."""
    label, group = _FAULT_STATE["labels"][k], _FAULT_STATE["groups"][k]
    skeleton, library = _FAULT_STATE["skeletons"][k], _FAULT_STATE["libraries"][group]
    clean_run, _ = score(skeleton, label, library)
    if not clean_run.scored:
        return []
    prepared, side, stroke, _ = prepare(skeleton)
    cases = []
    for joint, (_, _, channel, flex_sign, _) in FAULT_JOINTS.items():
        if channel in clean_run.deviation.unreliable:
            continue
        for phase in FAULT_PHASES:
            span = clean_run.deviation.phases.get(phase)
            if span is None or span[1] - span[0] < 3:
                continue
            frames = tuple(int(round(stroke.contact + GRID_S[min(i, len(GRID_S) - 1)]
                                     * prepared.fps)) for i in span)
            frames = (max(frames[0], 0), min(frames[1], skeleton.n_frames))
            for direction in (1.0, -1.0):
                case = {"clip": k, "label": label, "joint": joint, "phase": phase,
                        "direction": direction, "by_size": {}}
                for size in FAULT_SIZES_DEG:
                    faulted = inject(skeleton, side, joint, frames, size, direction)
                    result = (None if faulted is None
                              else score_as_clean(faulted, label, library, side, stroke))
                    if result is None or not result.scored:
                        break  # the angle would fold through straight: no larger size
                    case["by_size"][size] = detected(result, clean_run.assessment.score,
                                                     channel, phase, direction * flex_sign)
                cases.append(case)
    return cases


def sensitivity_table(cases: list[dict]) -> dict:
    """Per joint and size: share detected (named with the direction, and 10 points lost); the
    smallest size detected in at least 90 % of the cases."""
    table = {}
    for joint in FAULT_JOINTS:
        rows = {}
        for size in FAULT_SIZES_DEG:
            found = [c["by_size"][size] for c in cases
                     if c["joint"] == joint and size in c["by_size"]]
            if found:
                rows[size] = {"cases": len(found),
                              "named": round(float(np.mean([f["named"] for f in found])), 3),
                              "cost_10": round(float(np.mean([f["cost"] >= FAULT_MIN_COST
                                                              for f in found])), 3),
                              "detected": round(float(np.mean([f["detected"] for f in found])), 3),
                              "mean_cost": round(float(np.mean([f["cost"] for f in found])), 1)}
        smallest = next((size for size, row in rows.items() if row["detected"] >= 0.9), None)
        table[joint] = {"by_size": rows, "smallest_detected_deg": smallest}
    return table


def whole_stroke_knees(labels, groups, skeletons, libraries, which: str) -> dict:
    """Both knees `WHOLE_FAULT_DEG` straighter in every frame: points lost, knee first."""
    costs, first_knee = [], []
    for label, group, skeleton in zip(labels, groups, skeletons):
        if (group < 0) != (which == "hold-out"):
            continue
        clean_run, _ = score(skeleton, label, libraries[group])
        _, side, stroke, _ = prepare(skeleton)
        result = score_as_clean(straighter_knees(skeleton, WHOLE_FAULT_DEG), label,
                                libraries[group], side, stroke)
        if not (clean_run.scored and result.scored):
            continue
        costs.append(clean_run.assessment.score - result.assessment.score)
        advice = result.assessment.advice
        first_knee.append(bool(advice) and advice[0].channel in ("right_knee", "left_knee")
                          and advice[0].deviation > 0)
    out = {"strokes": len(costs), "median_cost": round(float(np.median(costs)), 1),
           "share_cost_10": round(float(np.mean(np.array(costs) >= FAULT_MIN_COST)), 3),
           "knee_first_advice": round(float(np.mean(first_knee)), 3)}
    print(f"  both knees {WHOLE_FAULT_DEG:g} deg straighter all stroke ({which}, {out['strokes']} "
          f"strokes): median cost {out['median_cost']} points, >= 10 points in "
          f"{out['share_cost_10']:.0%}, a knee first in the advice in {out['knee_first_advice']:.0%}")
    return out


def straighter_knees(skeleton: SkeletonSequence, size_deg: float) -> SkeletonSequence:
    """Both shanks turned in 3D about the knee towards the thigh's line by `size_deg` in every
    frame (at most to straight): a student who does not bend."""
    world = skeleton.world_xyz.copy()
    names = skeleton.joint_names
    for side in ("left", "right"):
        hip, knee, ankle = (names.index(f"{side}_{j}") for j in ("hip", "knee", "ankle"))
        thigh = world[:, knee] - world[:, hip]
        flexion = angle_between_deg(thigh, world[:, ankle] - world[:, knee])
        turn_in_plane(world, knee, [ankle] + [names.index(f"{side}_{j}")
                                             for j in ("heel", "foot_index")], thigh,
                      -np.radians(np.minimum(size_deg, np.nan_to_num(flexion))))
    return skeleton.replace(world_xyz=world)


def run_faults(which: str = "hold-out", workers: int = 2) -> dict:
    labels, groups, skeletons, _ = strokes7()
    blocks = {g for g in groups if (g < 0) == (which == "hold-out")}
    libraries = held_out_libraries(labels, groups, [reference_window(s, "") if g >= 0 else {}
                                                    for s, g in zip(skeletons, groups)],
                                   blocks=blocks)
    cases = fault_cases(labels, groups, skeletons, libraries, which, workers)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"correction_fault_cases_{which}.json").write_text(json.dumps(cases, default=_plain))
    table = sensitivity_table(cases)
    print(f"  {which}: fault in one joint and phase, detected = among the first 3 advice with "
          f"its phase and direction, and >= {FAULT_MIN_COST:g} points lost ({len(cases)} cases)")
    for joint, row in table.items():
        print(f"  {joint:>8}: smallest size detected in >= 90 %: {row['smallest_detected_deg']} "
              f"deg; " + ", ".join(f"{size} deg {r['detected']:.0%} (named {r['named']:.0%}, "
                                   f"-10 {r['cost_10']:.0%}, n {r['cases']})"
                                   for size, r in row["by_size"].items()))
    return {"set": which, "cases": len(cases), "per_joint": table,
            "whole_stroke_knees": whole_stroke_knees(labels, groups, skeletons, libraries,
                                                     which)}


def spread_rows(labels, groups, skeletons, source: str) -> list[dict]:
    """Per held-out stroke of the tuning folds: its median |deviation| (deg) per channel from
    the pooled reference and, where the fold's library has one, from the same-view reference;
    `source` "2d" (image angles) or "3d" (world-landmark angles, pooled only)."""
    windows = []
    for skeleton in skeletons:
        prepared, side, stroke, _ = prepare(skeleton)
        angles = StrokeAngles.from_skeleton(prepared, side,
                                            source="world" if source == "3d" else "image")
        view = stroke_view(prepared, stroke.contact).view
        windows.append({angles.source: StrokeWindow.around(angles, stroke, prepared.fps, "",
                                                           view)})
    libraries = held_out_libraries(labels, groups, windows,
                                   MIN_VIEW_EXPERTS if source == "2d" else 0,
                                   {g for g in groups if g >= 0})
    rows = []
    for label, group, by_source in zip(labels, groups, windows):
        if group < 0:
            continue
        library = libraries[group]
        window = next(iter(by_source.values()))
        row = {"label": label, "view": window.view}
        pooled = library.world.get(label) if source == "3d" else library.get(label)
        for name, reference in (("pooled", pooled),
                                ("same_view", library.views.get(label, {}).get(window.view))):
            if reference is not None:
                deviation = np.abs(window.angle_deg - align_student(window, reference).reference_deg)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    row[name] = dict(zip(CHANNELS, np.nanmedian(deviation, axis=0)))
        rows.append(row)
    return rows


def _median_table(rows: list[dict], key: str) -> dict:
    table = {}
    for label in sorted({r["label"] for r in rows}):
        mine = [r[key] for r in rows if r["label"] == label and key in r]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            table[label] = {"strokes": len(mine), **{c: round(float(np.nanmedian(
                [m[c] for m in mine])), 1) if mine else None for c in CHANNELS}}
    return table


def run_spreads() -> dict:
    """Median over held-out experts (tuning folds) of their median |deviation| per joint and
    class: pooled 2D references (every stroke), pooled vs same-view 2D on the strokes whose
    view has a reference (>= 8 experts of it in the fold's library), pooled 3D."""
    labels, groups, skeletons, _ = strokes7()
    rows_2d = spread_rows(labels, groups, skeletons, "2d")
    views = {label: dict(Counter(r["view"] for r in rows_2d if r["label"] == label))
             for label in sorted(set(labels))}
    both = [r for r in rows_2d if "same_view" in r]
    out = {"views_of_tuning_clips": views,
           "pooled_2d": _median_table(rows_2d, "pooled"),
           "pooled_2d_where_same_view": _median_table(both, "pooled"),
           "same_view_2d": _median_table(both, "same_view"),
           "pooled_3d": _median_table(spread_rows(labels, groups, skeletons, "3d"), "pooled")}
    print("  views of the tuning clips:", json.dumps(views))
    for name in ("pooled_2d", "pooled_2d_where_same_view", "same_view_2d", "pooled_3d"):
        print(f"  {name}:")
        for label, row in out[name].items():
            print(f"    {label:>9} ({row['strokes']:3d}): " + ", ".join(
                f"{c} {row[c]}" for c in CHANNELS))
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
    from tennis_coach.correction.reference import load_library

    labels, groups, skeletons, paths = strokes7()
    library = load_library()  # the shipped one: every strokes7 clip, 2D and 3D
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


def run_fallback() -> dict:
    """Tuning folds: is a stroke's own class the reference it matches best (the class fallback's
    distance), 3D against 2D angles, and with the likely classes cut to its swing side."""
    from dataclasses import replace

    from tennis_coach.correction.correct import _match_distance
    from tennis_coach.correction.swing import MIN_SPEED_TORSO_PER_S, SWING_SIDE, across_speed

    labels, groups, skeletons, paths = strokes7()
    libraries = held_out_libraries(labels, groups, [reference_window(s, p) if g >= 0 else {}
                                                    for s, p, g in zip(skeletons, paths, groups)],
                                   blocks={g for g in groups if g >= 0})
    rows = []
    for label, group, skeleton in zip(labels, groups, skeletons):
        if group < 0:
            continue
        prepared, side, stroke, _ = prepare(skeleton)
        row = {"label": label, "speed": across_speed(prepared, stroke.contact)}
        for name, library in (("3d", libraries[group]), ("2d", replace(libraries[group], world={}))):
            row[name] = {c: _match_distance(correct_stroke(prepared, stroke, c, side, library))
                         for c in library.classes}
        rows.append(row)
    out = {}
    for name, cut in (("3d", False), ("2d", False), ("3d", True)):
        top, pairs = [], []
        for r in rows:
            fast = abs(r["speed"]) >= MIN_SPEED_TORSO_PER_S if np.isfinite(r["speed"]) else False
            swing = ("backhand" if r["speed"] > 0 else "forehand") if cut and fast else ""
            keep = [c for c in r[name] if not swing or SWING_SIDE.get(c, swing) == swing]
            top.append(min(keep or list(r[name]), key=r[name].get) == r["label"])
            for c in r[name]:
                if c != r["label"]:
                    pair = [x for x in (r["label"], c) if x in keep] or [r["label"], c]
                    pairs.append(min(pair, key=r[name].get) == r["label"])
        key = name + ("_swing_side" if cut else "")
        out[key] = {"nearest_is_true": round(float(np.mean(top)), 3),
                    "true_beats_wrong": round(float(np.mean(pairs)), 3)}
        print(f"  {key}: nearest reference is the true class in {np.mean(top):.1%}; the true "
              f"class beats a wrong one in {np.mean(pairs):.1%} of pairs ({len(rows)} strokes)")
    fast = [r for r in rows if np.isfinite(r["speed"]) and abs(r["speed"]) >= MIN_SPEED_TORSO_PER_S]
    right = [SWING_SIDE[r["label"]] == ("backhand" if r["speed"] > 0 else "forehand") for r in fast]
    out["swing_side"] = {"strokes_over_threshold": len(fast), "right": round(float(np.mean(right)), 3)}
    print(f"  swing side over {MIN_SPEED_TORSO_PER_S} torso/s: {len(fast)} strokes, right in "
          f"{np.mean(right):.1%}")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["experts", "spreads", "faults", "fallback", "amateurs",
                                         "invariance", "speed"])
    parser.add_argument("--set", default=None, choices=["hold-out", "tuning"],
                        help="faults: the strokes7 hold-out n=21..35 (default) or the tuning "
                             "folds; experts: only that set (default both)")
    parser.add_argument("--workers", type=int, default=2,
                        help="faults: processes sharing the strokes (default 2)")
    args = parser.parse_args()
    if not DATA.exists():
        sys.exit(f"needs the real data in {DATA}")
    runs = {"experts": lambda: run_experts(args.set or "both"), "spreads": run_spreads,
            "faults": lambda: run_faults(args.set or "hold-out", args.workers),
            "fallback": run_fallback,
            "amateurs": run_amateurs, "invariance": run_invariance, "speed": run_speed}
    result = runs[args.what]()
    RESULTS.mkdir(parents=True, exist_ok=True)
    suffix = f"_{args.set}" if args.set and args.what == "experts" else ""
    (RESULTS / f"correction_{args.what}{suffix}.json").write_text(json.dumps(result, indent=2))


THETIS_CLASSES = {"backhand": "backhand", "foreopen": "forehand", "serkick": "serve"}


def run_amateurs() -> dict:
    """THETIS amateur clips (whole video pipeline) against held-out experts of the same class."""
    from tennis_coach.correction.reference import load_library
    from tennis_coach.pipeline import extract_skeleton

    experts = run_experts()["hold-out"]["per_class"]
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
    offsets and local deviations in expert spreads, the score's soft maximum) and the plain
    median/MAD baseline, each sequence against its class's experts without itself."""
    from scipy.io import loadmat
    from sklearn.metrics import roc_auc_score

    from tennis_coach.correction.reference import SPREAD_FLOOR_DEG, spreads
    from tennis_coach.correction.scoring import NORM_ORDER, soft_max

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
        z = np.concatenate([offset / offset_spread,
                            ((deviation - offset) / local_spread).ravel()])
        ours[i] = soft_max(z)
        mad = np.maximum(1.4826 * np.median(np.abs(experts - median), axis=0), 1e-6)
        plain[i] = np.mean(np.abs(deviation / mad))
    result = {"ours": round(float(roc_auc_score(~expert, ours)), 3),
              "plain_median_mad": round(float(roc_auc_score(~expert, plain)), 3),
              "norm_order": NORM_ORDER, "spread_floor_deg": SPREAD_FLOOR_DEG,
              "n_amateurs": int((~expert).sum()), "n_experts": int(expert.sum())}
    print(f"  Kinect key postures, amateurs vs experts AUC: our formula {result['ours']}, plain "
          f"median/MAD {result['plain_median_mad']} ({result['n_amateurs']} amateur and "
          f"{result['n_experts']} expert sequences, each against its class's other experts)")
    return result


if __name__ == "__main__":
    main()
