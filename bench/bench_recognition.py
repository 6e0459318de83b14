"""Stroke recognition through the path a user runs (issues 9, 19): strokes7's tuning folds and
its development hold-out.

    python bench/bench_recognition.py cv        # n = 1..20, block 5-fold CV: analyze's path vs
                                                # the classifier on the true window (tuning)
    python bench/bench_recognition.py holdout   # n = 21..35 through analyze, a model trained on
                                                # n = 1..20 (`--model M`: that model instead)
    python bench/bench_recognition.py cv --world  # the same with the 3D channels in the features
    python bench/bench_recognition.py cv --shots-per-match 4  # also trained on keypoints_movenet
                                                # shots, as `train --extra-shots` does
    python bench/bench_recognition.py segment   # stroke counts: strokes7 and serves
    python bench/bench_recognition.py grid      # PSOSVC vs GridSearchCV, same budget and folds
    python bench/bench_recognition.py labels    # contact and hitting hand vs by-eye labels
    python bench/bench_recognition.py hands     # hand model: leave-one-group-out, through analyze
    python bench/bench_recognition.py label-files  # the hand and contact models' training CSVs
    python bench/bench_recognition.py slow-motion  # ball-fall factor on every clip; counts with auto
    python bench/bench_recognition.py unseen    # shipped vs 3D-channel model on THETIS and serves

strokes7 clips n = 1..20 choose every constant, feature and member (`cv`); n = 21..35 are the
development hold-out, measured once (`holdout`) and never tuned on.

`cv`: for each block k (clip numbers 1-4, ..., 17-20 of every class), a model is trained as
`tennis-coach train` does on the other blocks; every held-out clip then goes through analyze's
path (clean, hitting side, segmentation, features of each stroke's window, classifier): a clip
with no stroke found counts as wrong; with several, the most confident stroke counts. The same
model is also given the true one-stroke window (contact at the wrist's peak speed over the clip,
as in training), which separates segmentation from classification errors. The segmentation
thresholds were tuned on these same 140 clips (there is no other labelled one-stroke set):
say so when quoting the counts. Results in bench/results/recognition_<what>.json.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _shared import TUNING_MAX_NUMBER, require_shared_data, save_results  # noqa: E402

from tennis_coach.analysis import _classify, one_hit_per_overhead  # noqa: E402
from tennis_coach.segment import side_and_strokes  # noqa: E402
from tennis_coach.classify.confidence import is_uncertain  # noqa: E402
from tennis_coach.classify.model_files import StrokeModel  # noqa: E402
from tennis_coach.classify.training import TrainingOptions  # noqa: E402
from tennis_coach.classify.validation import STROKE_FAMILIES  # noqa: E402
from tennis_coach.datasets import (block_groups, cached_skeleton, discover, load_skeletons)  # noqa: E402
from tennis_coach.segment import stroke_contacts  # noqa: E402
from tennis_coach.features import FeatureConfig, pair_matrix  # noqa: E402
from tennis_coach.kinematics import clean, to_right_handed  # noqa: E402
from tennis_coach.segment import strokes_in  # noqa: E402

CACHE = Path(".cache")
OPTIONS = TrainingOptions()
SURE_FROM = 0.8  # issue 19: among strokes at least this sure, at least 90 % named right


def strokes7(part: str = "tuning"):
    """Skeletons, labels, block-fold groups (5 blocks of the clips kept) and paths of the
    strokes7 clips of `part`: "tuning" (n = 1..20), "hold-out" (n = 21..35) or "all"."""
    found = discover(require_shared_data() / "strokes7")
    tuning = found.clip_numbers <= TUNING_MAX_NUMBER
    keep = {"tuning": tuning, "hold-out": ~tuning, "all": np.ones_like(tuning)}[part]
    dataset, skeletons, _ = load_skeletons(found.subset(np.flatnonzero(keep)), CACHE,
                                           progress=False)
    groups = block_groups(np.array(dataset.labels), np.array(dataset.clip_numbers), 5)
    return skeletons, np.array(dataset.labels), groups, [str(p) for p in dataset.paths]


def analyze_path(skeleton, model: StrokeModel, hands=None
                 ) -> tuple[str | None, float, int, bool]:
    """(label of the most confident stroke or None, its probability, strokes found, whether it is
    uncertain); the hitting side read by the hand model `hands` as `analyze` does (none: the
    wrist-speed side)."""
    cleaned, _ = clean(skeleton, model.feature_config.kinematics)
    _, _, strokes = side_and_strokes(skeleton, cleaned, "auto", hands)
    results = [_classify(skeleton, stroke, k, model) for k, stroke in enumerate(strokes)]
    results, _ = one_hit_per_overhead(results, strokes, cleaned.fps)
    if not results:
        return None, 0.0, 0, True
    best = max(results, key=lambda r: r.probability)
    return best.label, best.probability, len(results), is_uncertain(best.probabilities)


def scores(truth: np.ndarray, predicted: list) -> dict:
    """Accuracy (7 classes, 5 families) with their bootstrap 95 % intervals, per-class recall."""
    predicted = np.array([p if p is not None else "none" for p in predicted])
    family = np.vectorize(STROKE_FAMILIES.get)
    right = predicted == truth
    family_right = family(predicted, "none") == family(truth)
    recall = {c: round(float((predicted[truth == c] == c).mean()), 3) for c in np.unique(truth)}
    return {"accuracy": round(float(right.mean()), 3),
            "accuracy_interval_95": bootstrap_interval(right),
            "family_accuracy": round(float(family_right.mean()), 3),
            "family_accuracy_interval_95": bootstrap_interval(family_right),
            "recall": recall}


def bootstrap_interval(*columns: np.ndarray, statistic=np.mean, resamples: int = 2_000
                       ) -> list[float]:
    """2.5th and 97.5th percentiles of `statistic(*columns)` over clips drawn with replacement
    (the same rows of every column): how far the figure moves with which clips were filmed."""
    n = len(columns[0])
    draws = np.random.default_rng(0).integers(0, n, (resamples, n))
    values = [statistic(*(column[d] for column in columns)) for d in draws]
    return [round(float(q), 3) for q in np.percentile(values, [2.5, 97.5])]


def cmd_cv(shots_per_match: int = 0) -> dict:
    """Each block: a stroke model trained as `tennis-coach train` does on the other blocks (and,
    with `shots_per_match`, as `train --extra-shots keypoints_movenet --shots-per-match N` does:
    those shots added to the training blocks), and a hand model trained without the block's
    clips; the block's clips through analyze's path with both."""
    skeletons, labels, groups, paths = strokes7()
    X = pair_matrix(skeletons, OPTIONS.feature_config,
                    contacts=stroke_contacts(skeletons, OPTIONS.feature_config))
    n = len(labels)
    user, window, confidence, counts = [None] * n, [None] * n, [0.0] * n, [0] * n
    unsure = [True] * n
    hand_labels, hand_X = _hand_training_set()
    shots = _shot_rows(shots_per_match, labels)
    for block in np.unique(groups):
        train = groups != block
        hands = _hand_model_without(hand_labels, hand_X, f"strokes7 clips {4 * block + 1}-"
                                                         f"{4 * block + 4}")
        estimator = _fitted(X[train], labels[train], groups[train], shots)
        model = StrokeModel(estimator, OPTIONS.feature_config, {"name": f"block {block}"})
        for i in np.flatnonzero(~train):
            user[i], confidence[i], counts[i], unsure[i] = analyze_path(skeletons[i], model,
                                                                        hands)
            window[i] = model.classes[int(np.argmax(model.predict_proba(X[i])))]
        print(f"  block {block}: done", flush=True)
    out = {"analyze_path": scores(labels, user), "true_window": scores(labels, window),
           "no_stroke_found": int(sum(c == 0 for c in counts)),
           "several_strokes": int(sum(c > 1 for c in counts))}
    right = np.array([u == t for u, t in zip(user, labels)])
    conf = np.array(confidence)
    found = conf > 0
    out["median_top_probability"] = {"right": round(float(np.median(conf[right])), 3),
                                     "wrong": round(float(np.median(conf[~right & found])), 3)}
    out["expected_calibration_error"] = round(expected_calibration_error(conf[found],
                                                                         right[found]), 3)
    out["expected_calibration_error_interval_95"] = bootstrap_interval(
        conf[found], right[found], statistic=expected_calibration_error)
    unsure = np.array(unsure)
    out["uncertain"] = {"share": round(float(unsure[found].mean()), 3),
                        "accuracy_when_sure": round(float(right[found & ~unsure].mean()), 3)}
    sure = found & (conf >= SURE_FROM)
    out["sure"] = {"from": SURE_FROM, "share": round(float(sure[found].mean()), 3),
                   "right": round(float(right[sure].mean()), 3)}
    out["clips"] = [{"clip": Path(path).name, "true": str(truth), "analyze_path": found,
                     "probability": round(float(p), 3), "strokes": int(count),
                     "true_window": str(w)}
                    for path, truth, found, p, count, w in zip(paths, labels, user, confidence,
                                                              counts, window)]
    out["confusion_analyze_path"] = pd.crosstab(pd.Series(labels, name="true"),
                                                pd.Series([u or "none" for u in user],
                                                          name="predicted")).to_dict()
    for name in ("analyze_path", "true_window"):
        s = out[name]
        print(f"  {name}: 7 classes {s['accuracy']:.3f} {s['accuracy_interval_95']}, 5 families "
              f"{s['family_accuracy']:.3f} {s['family_accuracy_interval_95']} (95 % bootstrap); "
              "recall " + ", ".join(f"{c} {r:.2f}" for c, r in s["recall"].items()))
    print(f"  expected calibration error {out['expected_calibration_error']} "
          f"{out['expected_calibration_error_interval_95']}; "
          f"{out['uncertain']['share']:.0%} marked uncertain, accuracy of the others "
          f"{out['uncertain']['accuracy_when_sure']:.3f}; top probability >= {SURE_FROM}: "
          f"{out['sure']['share']:.0%}, {out['sure']['right']:.3f} right")
    print(f"  no stroke found in {out['no_stroke_found']} clips, several in "
          f"{out['several_strokes']}; median top probability right "
          f"{out['median_top_probability']['right']} vs wrong {out['median_top_probability']['wrong']}")
    return out


HOLDOUT_MODEL = Path("bench/results/holdout_stroke_model.skops")


# hold-out clips whose folder class the by-eye review (bench/labels/strokes7_holdout.csv notes)
# disputes: forehand-side volleys in b_volley, serve-like overheads in smash. The figures keep the
# folder's class; the accuracy without these clips is printed beside them, for reading only.
DISPUTED_BY_EYE = {**{f"b_volley{n}.mp4": "f_volley" for n in (21, 23, 24, 25, 26, 27)},
                   **{f"smash{n}.mp4": "serve" for n in (21, 23, 31, 32, 33, 34, 35)}}


def _shot_rows(shots_per_match: int, labels: np.ndarray):
    """The keypoints_movenet shots `train --extra-shots --shots-per-match` adds, or None."""
    from tennis_coach.classify.training import ShotRows

    if not shots_per_match:
        return None
    return ShotRows.read(str(require_shared_data() / "keypoints_movenet"), shots_per_match,
                         sorted(set(labels)), OPTIONS.feature_config, OPTIONS.random_state)


def _fitted(X: np.ndarray, labels: np.ndarray, groups: np.ndarray, shots):
    """The stroke ensemble fitted as `train` fits its final model, with `shots` added."""
    if shots is None:
        return OPTIONS.estimator().fit(X, labels, groups=groups)
    return shots.fitted(OPTIONS.estimator(), X, labels, groups)


def cmd_holdout(model_path: Path | None = None, shots_per_match: int = 0) -> dict:
    """The development hold-out (strokes7 n = 21..35) through `tennis_coach.analyze` (the cached
    skeleton of each clip, the shipped hand and contact models) with a stroke model trained as
    `tennis-coach train` does on n = 1..20 only (or `model_path`); the most confident stroke
    counts, a clip without one is wrong. Measure once: nothing may be tuned on these figures."""
    import tennis_coach
    from tennis_coach.classify.model_files import load_model
    from tennis_coach.datasets import pose_cache_path

    if model_path is None:
        skeletons, labels, groups, _ = strokes7("tuning")
        X = pair_matrix(skeletons, OPTIONS.feature_config,
                        contacts=stroke_contacts(skeletons, OPTIONS.feature_config))
        estimator = _fitted(X, labels, groups, _shot_rows(shots_per_match, labels))
        model_path = (HOLDOUT_MODEL if not shots_per_match else
                      HOLDOUT_MODEL.with_name(f"holdout_stroke_model_shots_{shots_per_match}.skops"))
        StrokeModel(estimator, OPTIONS.feature_config,
                    {"name": "strokes7 n = 1..20" + (f" + {shots_per_match} keypoints_movenet "
                                                    "shots per class and match"
                                                    if shots_per_match else "")}
                    ).save(model_path)
    model = load_model(model_path)
    _, labels, _, paths = strokes7("hold-out")
    rows = []
    for path, truth in zip(map(Path, paths), labels):
        cached_skeleton(path, CACHE)
        result = tennis_coach.analyze(pose_cache_path(path, CACHE), model, correction=None)
        best = max(result.strokes, key=lambda s: s.probability, default=None)
        ranked = sorted(best.probabilities.items(), key=lambda kv: -kv[1]) if best else []
        rows.append({"clip": path.name, "true": str(truth),
                     "predicted": best.label if best else None,
                     "probability": round(best.probability, 3) if best else 0.0,
                     "second": ranked[1][0] if best else None,
                     "second_probability": round(ranked[1][1], 3) if best else 0.0,
                     "strokes": len(result.strokes), "hand": result.handedness,
                     "contact_frame": best.contact_frame if best else None,
                     "uncertain": best.uncertain if best else True})
    table = pd.DataFrame(rows)
    out = {"model": str(model_path), "clips": len(table),
           "analyze_path": scores(labels, list(table.predicted))}
    right = (table.predicted == table["true"]).to_numpy()
    conf = table.probability.to_numpy()
    sure = conf >= SURE_FROM
    out["expected_calibration_error"] = round(expected_calibration_error(conf, right), 3)
    out["expected_calibration_error_interval_95"] = bootstrap_interval(
        conf, right, statistic=expected_calibration_error)
    out["sure"] = {"from": SURE_FROM, "share": round(float(sure.mean()), 3),
                   "right": round(float(right[sure].mean()), 3) if sure.any() else None}
    out["uncertain_share"] = round(float(table.uncertain.mean()), 3)
    out["accuracy_when_not_uncertain"] = round(float(right[~table.uncertain.to_numpy()].mean()), 3)
    out["no_stroke_found"] = int((table.strokes == 0).sum())
    out["several_strokes"] = int((table.strokes > 1).sum())
    out["confusion"] = pd.crosstab(table["true"], table.predicted.fillna("none")).to_dict()
    undisputed = ~table["clip"].isin(list(DISPUTED_BY_EYE)).to_numpy()
    out["without_disputed"] = {"clips": int(undisputed.sum()),
                               **scores(labels[undisputed],
                                        list(table.predicted[undisputed]))}
    out["disputed_predicted"] = {clip: table.predicted[table["clip"] == clip].item()
                                 for clip in DISPUTED_BY_EYE}
    out.update(_holdout_labels_check(table))
    out["clips_found"] = table.to_dict("records")
    s = out["analyze_path"]
    print(f"  hold-out n=21..35 through analyze ({len(table)} clips): 7 classes "
          f"{s['accuracy']:.3f} {s['accuracy_interval_95']}, 5 families "
          f"{s['family_accuracy']:.3f} {s['family_accuracy_interval_95']}; recall "
          + ", ".join(f"{c} {r:.2f}" for c, r in s["recall"].items()))
    print(f"  ECE {out['expected_calibration_error']} "
          f"{out['expected_calibration_error_interval_95']}; top probability >= {SURE_FROM}: "
          f"{out['sure']['share']:.0%} of strokes, {out['sure']['right']} right; uncertain "
          f"{out['uncertain_share']:.0%} (the others {out['accuracy_when_not_uncertain']:.3f} "
          f"right); no stroke {out['no_stroke_found']}"
          f", several {out['several_strokes']}")
    print(pd.crosstab(table["true"], table.predicted.fillna("none")).to_string())
    w = out["without_disputed"]
    print(f"  without the {len(DISPUTED_BY_EYE)} clips whose class the by-eye review disputes "
          f"(reading only): 7 classes {w['accuracy']:.3f}, 5 families {w['family_accuracy']:.3f}"
          f"; recall " + ", ".join(f"{c} {r:.2f}" for c, r in w["recall"].items()))
    print(f"  the disputed clips were named: {out['disputed_predicted']}")
    return out


def _holdout_labels_check(table: pd.DataFrame) -> dict:
    """Hitting hand and contact frame against the by-eye labels of the hold-out, if made."""
    labels = LABELS / "strokes7_holdout.csv"
    if not labels.is_file():
        print(f"  {labels}: no by-eye labels yet (hand and contact not checked)")
        return {}
    merged = table.rename(columns={"contact_frame": "found_contact"}).merge(
        pd.read_csv(labels), on="clip")
    hand_ok = merged.hand == merged.hitting_hand
    off = (merged.found_contact - merged.contact_frame).abs()
    out = {"labelled": len(merged), "hand_right": round(float(hand_ok.mean()), 3),
           "hand_wrong": merged["clip"][~hand_ok].tolist()}
    if off.notna().any():
        out["contact_within_3_frames"] = round(float((off <= CONTACT_TOLERANCE_FRAMES).mean()), 3)
    print(f"  by-eye labels ({len(merged)} clips): hitting hand right in {hand_ok.mean():.1%}"
          + (f", contact within {CONTACT_TOLERANCE_FRAMES} frames in "
             f"{out['contact_within_3_frames']:.1%}" if off.notna().any() else ""))
    return out


THETIS_CLASSES = {"backhand": "backhand", "foreopen": "forehand", "serkick": "serve"}


def cmd_unseen() -> dict:
    """The shipped model against one trained the same way on all of strokes7 with the 3D
    channels, through `analyze`, on footage of other kinds: the THETIS clips (class from the
    file name) and the serves; the most confident stroke counts."""
    import tennis_coach
    from tennis_coach.classify.model_files import load_model
    from tennis_coach.datasets import pose_cache_path

    config = FeatureConfig(world=True)
    skeletons, labels, groups, _ = strokes7()
    X = pair_matrix(skeletons, config, contacts=stroke_contacts(skeletons, config))
    estimator = TrainingOptions(feature_config=config).estimator().fit(X, labels, groups=groups)
    models = {"shipped": load_model(), "with_3d": StrokeModel(estimator, config, {"name": "3d"})}
    data = require_shared_data()
    clips = [c for c in sorted((data / "thetis_clips").iterdir())
             if c.suffix in (".mp4", ".avi")] + sorted((data / "serves").glob("*.mp4"))
    rows = []
    for clip in clips:
        cached_skeleton(clip, CACHE)
        truth = next((t for key, t in THETIS_CLASSES.items() if key in clip.stem), "serve")
        row = {"clip": clip.name, "true": truth}
        for name, model in models.items():
            result = tennis_coach.analyze(pose_cache_path(clip, CACHE), model, correction=None)
            best = max(result.strokes, key=lambda s: s.probability, default=None)
            row[name] = best.label if best else "none"
        rows.append(row)
        print(f"  {clip.name}: {truth}; shipped {row['shipped']}, with 3D {row['with_3d']}",
              flush=True)
    out: dict = {"clips": rows}
    for name in models:
        out[name] = {"classes": sum(r[name] == r["true"] for r in rows),
                     "families": sum(STROKE_FAMILIES.get(r[name]) == STROKE_FAMILIES[r["true"]]
                                     for r in rows), "of": len(rows)}
        print(f"  {name}: {out[name]['classes']} of {len(rows)} classes, "
              f"{out[name]['families']} families")
    return out


def expected_calibration_error(confidence: np.ndarray, right: np.ndarray, bins: int = 10
                               ) -> float:
    """Mean |accuracy - confidence| over 10 equal-width confidence bins, weighted by count."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    error = 0.0
    for low, high in zip(edges[:-1], edges[1:]):
        inside = (confidence > low) & (confidence <= high)
        if inside.any():
            error += inside.mean() * abs(right[inside].mean() - confidence[inside].mean())
    return float(error)


def cmd_segment() -> dict:
    skeletons, labels, groups, paths = strokes7("all")
    counts = np.array([len(strokes_in(to_right_handed(clean(s)[0])[0])) for s in skeletons])
    tuning = np.array([int(re.search(r"(\d+)$", Path(p).stem)[1]) <= TUNING_MAX_NUMBER
                       for p in paths])
    out = {"strokes7_exactly_one": round(float((counts == 1).mean()), 3),
           "strokes7_none": int((counts == 0).sum()), "strokes7_several": int((counts > 1).sum()),
           "strokes7_exactly_one_by_class": {c: round(float((counts[labels == c] == 1).mean()), 3)
                                             for c in np.unique(labels)},
           "strokes7_exactly_one_by_part": {
               part: round(float((counts[keep] == 1).mean()), 3)
               for part, keep in (("tuning", tuning), ("hold-out", ~tuning))},
           "strokes7_not_one": {Path(p).stem: int(c) for p, c in zip(paths, counts) if c != 1},
           "serves": {}}
    print(f"  strokes7: exactly one stroke in {out['strokes7_exactly_one']:.1%} "
          f"({out['strokes7_none']} none, {out['strokes7_several']} several); by class "
          + ", ".join(f"{c} {v:.2f}" for c, v in out["strokes7_exactly_one_by_class"].items()))
    print("  by part: " + ", ".join(f"{part} {v:.1%}" for part, v
                                     in out["strokes7_exactly_one_by_part"].items())
          + f"; not one: {out['strokes7_not_one']}")
    for clip in sorted((require_shared_data() / "serves").glob("*.mp4")):
        skeleton = cached_skeleton(clip, CACHE)
        found = strokes_in(to_right_handed(clean(skeleton)[0])[0])
        out["serves"][clip.name] = len(found)
    right = sum(n == 1 for n in out["serves"].values())
    print(f"  serves: one stroke in {right} of {len(out['serves'])} clips: {out['serves']}")
    return out


def cmd_slow_motion() -> dict:
    """The factor `analyze` measures from the ball's fall (its ball pass on the video, with the
    cached skeleton for the body check) on every clip of strokes7, serves and rallies (all but
    the rallies and serves/video002 play in real time); then `tennis-coach analyze
    --slow-motion auto --no-correction` on the serves and rallies, counting the strokes."""
    import subprocess
    import tempfile
    import time

    from tennis_coach.ball import find_balls_in_clip
    from tennis_coach.slow_motion import factor_from_balls

    data = require_shared_data()
    clips = (sorted((data / "rallies").glob("*.mp4")) + sorted((data / "serves").glob("*.mp4"))
             + sorted((data / "strokes7").glob("*/*.mp4")))
    out: dict = {"clips": {}, "counts": {}}
    for clip in clips:
        skeleton = cached_skeleton(clip, CACHE)
        started = time.perf_counter()
        estimate = factor_from_balls(find_balls_in_clip(clip), skeleton)
        out["clips"][clip.name] = {**estimate.to_dict(),
                                   "seconds": round(time.perf_counter() - started, 2)}
    slowed = {name: r["factor"] for name, r in out["clips"].items() if r["factor"] > 1}
    measured = sum(r["measured"] for r in out["clips"].values())
    out["slowed"] = slowed
    print(f"  {len(clips)} clips, a flight measured in {measured}; read as slowed: {slowed}")
    for clip in clips[:2] + [c for c in clips if c.parent.name == "serves"]:
        with tempfile.TemporaryDirectory() as outdir:
            done = subprocess.run(["tennis-coach", "analyze", str(clip), "-o", outdir, "--quiet",
                                   "--slow-motion", "auto", "--no-correction"],
                                  capture_output=True, text=True)
            if done.returncode:
                out["counts"][clip.name] = done.stderr.strip()
                continue
            result = json.loads((Path(outdir) / f"{clip.stem}.analysis.json").read_text())
        out["counts"][clip.name] = {"factor": result["slow_motion"],
                                    "strokes": [s["label"] for s in result["strokes"]]}
    print("  analyze --slow-motion auto: " + "; ".join(
        f"{name} x{r['factor']:g} {len(r['strokes'])} ({', '.join(r['strokes'])})"
        if isinstance(r, dict) else f"{name}: {r}" for name, r in out["counts"].items()))
    return out


def cmd_grid() -> dict:
    """PSOSVC against GridSearchCV at the same budget on the same block folds (final features)."""
    from bench_classify import GridSVC

    from tennis_coach.classify.ensemble import MirrorAveragedClassifier
    from tennis_coach.classify.validation import grouped_cv

    skeletons, labels, groups, _ = strokes7()
    X = pair_matrix(skeletons, OPTIONS.feature_config,
                    contacts=stroke_contacts(skeletons, OPTIONS.feature_config))
    pso = OPTIONS.svm()
    grid = MirrorAveragedClassifier(GridSVC(**pso.estimator.get_params()))
    pso_cv, grid_cv = grouped_cv(pso, X, labels, groups), grouped_cv(grid, X, labels, groups)
    budget = OPTIONS.n_particles * OPTIONS.n_iterations
    out = {"n_cost_evaluations": budget,
           "pso": {"accuracy": round(pso_cv.accuracy, 3), "seconds": round(pso_cv.fit_seconds, 1)},
           "grid": {"accuracy": round(grid_cv.accuracy, 3),
                    "seconds": round(grid_cv.fit_seconds, 1)}}
    print(f"  strokes7: PSO {out['pso']['accuracy']} in {out['pso']['seconds']} s, grid "
          f"{out['grid']['accuracy']} in {out['grid']['seconds']} s ({budget} evaluations each)")
    return out


LABELS = Path(__file__).resolve().parent / "labels"
CONTACT_TOLERANCE_FRAMES = 3


def _analyzed(clip: Path):
    """`tennis_coach.analyze` (no correction) on the clip's cached skeleton: the strokes and
    hitting side a user gets; the most confident stroke's contact frame, or None."""
    import tennis_coach
    from tennis_coach.datasets import pose_cache_path

    cached_skeleton(clip, CACHE)  # makes sure the cache file exists
    result = tennis_coach.analyze(pose_cache_path(clip, CACHE), correction=None)
    best = max(result.strokes, key=lambda s: s.probability, default=None)
    return (None if best is None else best.contact_frame), result.handedness, len(result.strokes)


def cmd_labels() -> dict:
    """Contact frame and hitting hand against the by-eye labels (bench/labels/README.md), and
    the hitting side on nadal (left-handed) in keypoints_movenet."""
    import tennis_coach

    data = require_shared_data()
    out: dict = {}
    for name, folder in (("strokes7", None), ("serves", data / "serves")):
        labels = pd.read_csv(LABELS / f"{name}_contacts.csv")
        if labels.empty:
            print(f"  {name}: no labels yet")
            continue
        rows = []
        for row in labels.to_dict("records"):
            clip = (folder or data / "strokes7" / row["class"]) / row["clip"]
            contact, hand, n = _analyzed(clip)
            rows.append({"clip": row["clip"], "label_frame": int(row["contact_frame"]),
                         "found_frame": contact, "label_hand": row["hitting_hand"],
                         "found_hand": hand, "strokes": n, "sure": row["confidence"] == "sure"})
        table = pd.DataFrame(rows)
        off = (table.found_frame - table.label_frame).abs()
        within = off <= CONTACT_TOLERANCE_FRAMES
        hand_ok = table.found_hand == table.label_hand
        out[name] = {"clips": len(table), "contact_within_3_frames": round(float(within.mean()), 3),
                     "contact_within_3_frames_sure_labels": round(float(within[table.sure].mean()), 3),
                     "median_abs_offset_frames": float(off.median()),
                     "handedness_right": round(float(hand_ok.mean()), 3),
                     "misses": table[~within | ~hand_ok].to_dict("records")}
        print(f"  {name}: contact within {CONTACT_TOLERANCE_FRAMES} frames of the by-eye label in "
              f"{within.mean():.1%} of {len(table)} clips ({within[table.sure].mean():.1%} of the "
              f"'sure' labels; median offset {off.median():.0f} frames); hitting hand right in "
              f"{hand_ok.mean():.1%} (the shipped hand model, trained on these labels: `hands` "
              f"gives the held-out figures)")
        for miss in out[name]["misses"]:
            print(f"    {miss['clip']}: contact {miss['found_frame']} vs {miss['label_frame']}, "
                  f"hand {miss['found_hand']} vs {miss['label_hand']}")
    shots = sorted(p for p in (data / "keypoints_movenet" / "nadal" / "shots").glob("*.csv")
                   if not p.name.startswith("neutral"))
    sides = [tennis_coach.analyze(p, correction=None).handedness for p in shots]
    out["nadal_left"] = round(float(np.mean([s == "left" for s in sides])), 3)
    print(f"  nadal (left-handed), keypoints_movenet: read as left-handed in "
          f"{out['nadal_left']:.1%} of {len(shots)} shots (the shipped hand model, trained on them)")
    return out


HAND_LABELS = LABELS / "hands_training.csv"
LEFT_HANDED_MATCHES = ("nadal",)  # keypoints_movenet: the other matches' players are right-handed


def hand_label_table(data: Path) -> pd.DataFrame:
    """file (relative to the shared data folder), hitting_hand, group of every hand-labelled
    stroke: the by-eye labels of strokes7 (groups: blocks of 4 clip numbers; the hold-out's
    n = 21..35 were added after the hold-out was measured with the model trained without them)
    and serves, and
    keypoints_movenet's forehand, backhand and serve shots (groups: matches)."""
    rows = []
    for name in ("strokes7_contacts.csv", "strokes7_hands.csv", "strokes7_holdout.csv"):
        for row in pd.read_csv(LABELS / name).to_dict("records"):
            block = (int(re.search(r"(\d+)\.", row["clip"]).group(1)) - 1) // 4
            rows.append((f"strokes7/{row['class']}/{row['clip']}", row["hitting_hand"],
                         f"strokes7 clips {4 * block + 1}-{4 * block + 4}"))
    for row in pd.read_csv(LABELS / "serves_contacts.csv").to_dict("records"):
        rows.append((f"serves/{row['clip']}", row["hitting_hand"], "serves"))
    for match in sorted(p for p in (data / "keypoints_movenet").iterdir() if p.is_dir()):
        hand = "left" if match.name in LEFT_HANDED_MATCHES else "right"
        rows += [(str(shot.relative_to(data)), hand, f"movenet {match.name}")
                 for shot in sorted((match / "shots").glob("*.csv"))
                 if not shot.name.startswith("neutral")]
    return pd.DataFrame(rows, columns=["file", "hitting_hand", "group"])


CONTACT_LABELS = LABELS / "contacts_training.csv"


def contact_label_table() -> pd.DataFrame:
    """file (relative to the shared data folder), contact_frame, group of the by-eye contacts
    the contact model is trained on: the 105 strokes7 clips of `strokes7_contacts_more.csv`
    (the 35 of `strokes7_contacts.csv` and the serves are kept for measuring; retrained with the
    hold-out's 105 contacts added, its leave-one-block-out figure stayed the same, 83.3 % within
    3 frames against 82.9 %, and it placed the rendered strokes' contacts differently, so the
    shipped one was kept)."""
    rows = []
    for row in pd.read_csv(LABELS / "strokes7_contacts_more.csv").to_dict("records"):
        block = (int(re.search(r"(\d+)\.", row["clip"]).group(1)) - 1) // 4
        rows.append((f"strokes7/{row['class']}/{row['clip']}", int(row["contact_frame"]),
                     f"strokes7 clips {4 * block + 1}-{4 * block + 4}"))
    return pd.DataFrame(rows, columns=["file", "contact_frame", "group"])


def cmd_label_files() -> dict:
    """Write the training label files of the hand and contact models (`bench/labels/`)."""
    hands, contacts = hand_label_table(require_shared_data()), contact_label_table()
    hands.to_csv(HAND_LABELS, index=False)
    contacts.to_csv(CONTACT_LABELS, index=False)
    print(f"  {HAND_LABELS}: {len(hands)} files; {CONTACT_LABELS}: {len(contacts)} files")
    return {"hand_labels": len(hands), "contact_labels": len(contacts)}


def _source(group: str) -> str:
    return ("nadal" if group == "movenet nadal" else "movenet others" if group.startswith("movenet")
            else group.split()[0])


def _hand_training_set():
    """The hand labels of `HAND_LABELS` (written by `label-files`) and their mirror-pair
    features."""
    from tennis_coach.classify.handedness import label_pairs, read_hand_labels

    labels = read_hand_labels(HAND_LABELS, require_shared_data())
    return labels, label_pairs(labels, CACHE, FeatureConfig(), progress=False)


def _hand_model_without(labels, X: np.ndarray, group: str):
    """A hand model trained on every labelled file outside `group` (a held-out fold)."""
    from tennis_coach.classify.handedness import HandednessClassifier, HandModel

    train = labels.groups != group
    if train.all():
        raise ValueError(f"no hand label in group {group!r}")
    return HandModel(HandednessClassifier().fit(X[train], labels.values[train]))


def cmd_hands() -> dict:
    """The hand model, leave-one-group-out: the hand `tennis_coach.analyze` reports with the
    model trained on the other groups, the model alone on the main stroke, and the wrist-speed
    rule, per source (strokes7 by-eye, serves by-eye, nadal, the other matches)."""
    import tennis_coach
    from tennis_coach.classify.model_files import load_model
    from tennis_coach.datasets import pose_cache_path
    from tennis_coach.kinematics import detect_handedness

    labels, X = _hand_training_set()
    data = require_shared_data()
    stroke_model = load_model()
    rows = []
    for group in np.unique(labels.groups):
        test = np.flatnonzero(labels.groups == group)
        fold = _hand_model_without(labels, X, group)
        alone = fold.estimator.predict(X[test])
        for k, hand in zip(test, alone):
            path = labels.paths[k]
            source = pose_cache_path(path, CACHE) if path.suffix == ".mp4" else path
            result = tennis_coach.analyze(source, stroke_model, correction=None, hand_model=fold,
                                          contact_model=False)  # the side does not need it
            rule = detect_handedness(clean(cached_skeleton(path, CACHE).uniform())[0])
            rows.append({"file": str(path.relative_to(data)), "source": _source(group),
                         "label": labels.values[k], "analyze": result.handedness,
                         "model_alone": hand, "wrist_speed": rule})
    found = pd.DataFrame(rows)
    out: dict = {"files": len(found), "labels": str(HAND_LABELS.relative_to(LABELS.parent.parent))}
    for source, part in found.groupby("source"):
        out[source] = {way: {"correct": round(float((part[way] == part.label).mean()), 3),
                             "wrong": int((part[way] != part.label).sum())}
                       for way in ("analyze", "model_alone", "wrist_speed")}
        out[source]["files"] = len(part)
        out[source]["wrong_through_analyze"] = part[part.analyze != part.label].file.tolist()
        print(f"  {source} ({len(part)}): through analyze {out[source]['analyze']['correct']:.1%}"
              f", model alone {out[source]['model_alone']['correct']:.1%}, wrist-speed rule "
              f"{out[source]['wrist_speed']['correct']:.1%}")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=["cv", "holdout", "segment", "grid", "labels", "hands",
                                         "label-files", "slow-motion", "unseen"])
    parser.add_argument("--world", action="store_true",
                        help="cv: the stroke model also reads the 3D channels "
                             "(FeatureConfig.world)")
    parser.add_argument("--shots-per-match", type=int, default=0, metavar="N",
                        help="cv, holdout: also train on N keypoints_movenet shots of each "
                             "shared class from every match (as `train --extra-shots`)")
    parser.add_argument("--model", type=Path, default=None,
                        help="holdout: this stroke model instead of one trained on n = 1..20")
    args = parser.parse_args()
    if args.world and args.what != "cv":
        parser.error("--world goes with cv")
    if args.shots_per_match and args.what not in ("cv", "holdout"):
        parser.error("--shots-per-match goes with cv or holdout")
    name = args.what.replace("-", "_")
    if args.world:
        global OPTIONS
        OPTIONS = TrainingOptions(feature_config=FeatureConfig(world=True))
        name += "_world"
    if args.shots_per_match:
        name += f"_shots_{args.shots_per_match}"
    commands = {"cv": lambda: cmd_cv(args.shots_per_match),
                "holdout": lambda: cmd_holdout(args.model, args.shots_per_match),
                "segment": cmd_segment,
                "grid": cmd_grid, "labels": cmd_labels, "hands": cmd_hands,
                "label-files": cmd_label_files, "slow-motion": cmd_slow_motion,
                "unseen": cmd_unseen}
    save_results(f"recognition_{name}", commands[args.what]())


if __name__ == "__main__":
    main()
