"""Issue 3 measurements: stroke classification on the shared real data.

    python bench/bench_classify.py strokes7   # video pipeline, 7 classes, block 5-fold CV
    python bench/bench_classify.py movenet    # MoveNet shots, 4 classes, leave-one-match-out
    python bench/bench_classify.py movenet-pairs  # the same without a handedness flag
    python bench/bench_classify.py thetis     # THETIS 225-value vectors, 12 classes
    python bench/bench_classify.py grid       # PSO vs GridSearchCV, same folds, same budget
    python bench/bench_classify.py torch      # 1D-CNN vs PSOSVC, same folds (needs torch)
    python bench/bench_classify.py speed      # `tennis-coach analyze` vs `tennis-coach pose`
    python bench/bench_classify.py segment    # stroke counts on the slow-motion rally demos

Every figure is printed and saved to bench/results/classify_<command>.json. strokes7 reads the
pose cache in .cache/strokes7/ (written by `bench_pose.py detection` or `tennis-coach train`).
Run single-threaded: OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.io import loadmat
from sklearn.model_selection import GridSearchCV, StratifiedKFold
from sklearn.svm import SVC

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _shared import ROOT, require_shared_data, save_results  # noqa: E402

from tennis_coach.classify.psosvc import PSOSVC, svc_pipeline  # noqa: E402
from tennis_coach.classify.ensemble import MirrorAveragedClassifier  # noqa: E402
from tennis_coach.classify.training import TrainingOptions  # noqa: E402
from tennis_coach.classify.validation import CVResult, grouped_cv  # noqa: E402
from tennis_coach.datasets import block_groups, discover, load_skeletons, match_shots  # noqa: E402
from tennis_coach.segment import stroke_contacts  # noqa: E402
from tennis_coach.features import (  # noqa: E402
    FeatureConfig, pair_matrix, stroke_channels, stroke_features)
from tennis_coach.kinematics import mirror  # noqa: E402
from tennis_coach.pose.sequence import load_keypoints  # noqa: E402

CACHE = ROOT / ".cache"
SEED = 0
OPTIONS = TrainingOptions()  # the budget `tennis-coach train` uses: 10 particles x 10 iterations
# keypoints_movenet has 10x more strokes: a smaller swarm keeps a run within minutes on one core.
MOVENET_OPTIONS = TrainingOptions(n_particles=6, n_iterations=5)


# ----- data ------------------------------------------------------------------------------------
def strokes7() -> tuple[list, np.ndarray, np.ndarray]:
    """Raw skeletons, labels and block folds of the 140 strokes7 clips (from the pose cache)."""
    dataset, skeletons, skipped = load_skeletons(discover(require_shared_data() / "strokes7"),
                                                 CACHE)
    if skipped:
        print(f"skipped clips: {skipped}")
    return skeletons, dataset.labels, block_groups(dataset.labels, dataset.clip_numbers, 5)


def movenet() -> tuple[list, np.ndarray, np.ndarray, tuple[str, ...]]:
    shots = match_shots(require_shared_data() / "keypoints_movenet")
    return [load_keypoints(p) for p in shots.paths], shots.labels, shots.matches, shots.handedness


def thetis() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    folder = require_shared_data() / "thetis_skeleton_features"
    out = {}
    for skill in ("Amateurs", "Experts"):
        mat = loadmat(folder / f"Normal_{skill}_Files.mat")
        out[skill.lower()] = (mat["Input_Activities"].astype(float),
                              mat["Input_Labels"].ravel().astype(int))
    return out


def stratified_groups(y: np.ndarray, n_splits: int = 5) -> np.ndarray:
    """Test-fold id of each sample under a seeded stratified n-fold split."""
    groups = np.empty(len(y), dtype=int)
    splitter = StratifiedKFold(n_splits, shuffle=True, random_state=SEED)
    for k, (_, test) in enumerate(splitter.split(np.zeros(len(y)), y)):
        groups[test] = k
    return groups


def psosvc(options: TrainingOptions = OPTIONS) -> PSOSVC:
    """PSOSVC with the budget and seed of `options` (default: those of `tennis-coach train`)."""
    return options.svm().estimator


def flagged_features(skeletons: list, hands: tuple[str, ...]) -> np.ndarray:
    """(n, F) features with the given per-stroke hitting side (no mirror pairs)."""
    return np.stack([stroke_features(s, h) for s, h in zip(skeletons, hands)])


def report(name: str, cv: CVResult) -> dict:
    scores = cv.to_dict()
    print(f"{name}: accuracy {scores['accuracy']:.3f}, per fold "
          + ", ".join(f"{k} {v:.3f}" for k, v in scores["fold_accuracy"].items())
          + f", mean over folds {scores['mean_fold_accuracy']:.3f} ({cv.fit_seconds:.0f} s)")
    return scores


# ----- commands --------------------------------------------------------------------------------
def cmd_strokes7() -> dict:
    skeletons, y, groups = strokes7()
    X = pair_matrix(skeletons, OPTIONS.feature_config, progress=True,
                    contacts=stroke_contacts(skeletons, OPTIONS.feature_config))
    cv = grouped_cv(OPTIONS.estimator(), X, y, groups)
    scores = report("strokes7 block 5-fold", cv)
    print(f"5 families: accuracy {scores['family_accuracy']:.3f}")
    print("recall: " + ", ".join(f"{k} {v:.2f}" for k, v in scores["recall"].items()))
    print(cv.confusion().to_string())
    return scores


def cmd_movenet() -> dict:
    """Leave-one-match-out with the coach's per-match handedness flag (nadal left-handed)."""
    skeletons, y, matches, hands = movenet()
    cv = grouped_cv(psosvc(MOVENET_OPTIONS), flagged_features(skeletons, hands), y, matches)
    scores = report("keypoints_movenet leave-one-match-out, per-match handedness flag", cv)
    print("recall: " + ", ".join(f"{k} {v:.2f}" for k, v in scores["recall"].items()))
    return scores


def cmd_movenet_pairs() -> dict:
    """Leave-one-match-out without any handedness flag: mirror pairs, as the shipped model.

    Twice the training rows: a smaller swarm (4 particles x 3 iterations) keeps it in minutes.
    """
    skeletons, y, matches, _ = movenet()
    options = TrainingOptions(n_particles=4, n_iterations=3)
    cv = grouped_cv(options.estimator(), pair_matrix(skeletons, progress=True), y, matches)
    return report("keypoints_movenet leave-one-match-out, handedness-free mirror pairs", cv)


def cmd_thetis() -> dict:
    data = thetis()
    X = np.vstack([data["amateurs"][0], data["experts"][0]])
    y = np.concatenate([data["amateurs"][1], data["experts"][1]])
    folds = stratified_groups(y)
    out = {"all_5fold": report("THETIS all 621, stratified 5-fold",
                               grouped_cv(psosvc(), X, y, folds)),
           "plain_svc_5fold": report("plain SVC (C=1, gamma='scale', raw vectors), same folds",
                                     grouped_cv(SVC(), X, y, folds))}
    Xa, ya = data["amateurs"]
    out["amateurs_5fold"] = report("THETIS amateurs 341, stratified 5-fold",
                                   grouped_cv(psosvc(), Xa, ya, stratified_groups(ya)))
    started = time.perf_counter()
    model = psosvc().fit(Xa, ya)
    Xe, ye = data["experts"]
    out["amateurs_to_experts"] = {"accuracy": float(np.mean(model.predict(Xe) == ye)),
                                  "best_params": model.best_params_,
                                  "seconds": time.perf_counter() - started}
    print(f"trained on amateurs, tested on experts: {out['amateurs_to_experts']['accuracy']:.3f}")
    return out


class GridSVC(PSOSVC):
    """PSOSVC with the swarm replaced by GridSearchCV: the same box, folds, cost and final
    (calibrated) model, n_particles values of log10 C x n_iterations values of log10 gamma,
    i.e. as many cost evaluations as the swarm."""

    def _search(self, X, y, folds, seed):
        low, high = self._bounds()
        grid = {"svc__C": np.logspace(low[0], high[0], self.n_particles),
                "svc__gamma": np.logspace(low[1], high[1], self.n_iterations)}
        search = GridSearchCV(svc_pipeline(1.0, 1.0), grid, cv=folds, n_jobs=1).fit(X, y)
        best = np.log10([search.best_params_["svc__C"], search.best_params_["svc__gamma"]])
        cost = 1.0 - search.best_score_
        return best, cost, [cost], len(search.cv_results_["params"])


def cmd_grid() -> dict:
    """PSO and grid search with the same number of cost evaluations on the same folds."""
    datasets = {}
    if (CACHE / "strokes7").is_dir():
        skeletons, y, groups = strokes7()
        datasets["strokes7"] = (pair_matrix(skeletons, progress=True,
                                            contacts=stroke_contacts(skeletons)),
                                y, groups, True, OPTIONS)
    skeletons, y, matches, hands = movenet()
    datasets["movenet"] = (flagged_features(skeletons, hands), y, matches, False,
                           MOVENET_OPTIONS)
    data = thetis()
    Xt = np.vstack([data["amateurs"][0], data["experts"][0]])
    yt = np.concatenate([data["amateurs"][1], data["experts"][1]])
    datasets["thetis"] = (Xt, yt, stratified_groups(yt), False, OPTIONS)
    out = {}
    for name, (X, y, groups, pairs, options) in datasets.items():
        pso = psosvc(options)
        grid = GridSVC(**pso.get_params())
        if pairs:
            pso, grid = MirrorAveragedClassifier(pso), MirrorAveragedClassifier(grid)
        pso_cv, grid_cv = grouped_cv(pso, X, y, groups), grouped_cv(grid, X, y, groups)
        budget = options.n_particles * options.n_iterations
        out[name] = {"n_cost_evaluations": budget,
                     "pso": {"accuracy": pso_cv.accuracy, "seconds": pso_cv.fit_seconds},
                     "grid": {"accuracy": grid_cv.accuracy, "seconds": grid_cv.fit_seconds}}
        print(f"{name}: PSO accuracy {pso_cv.accuracy:.3f} in {pso_cv.fit_seconds:.0f} s, "
              f"grid {grid_cv.accuracy:.3f} in {grid_cv.fit_seconds:.0f} s "
              f"({budget} cost evaluations each, same folds)")
    return out


def cmd_torch() -> dict:
    """The 1D-CNN on the per-frame channels against PSOSVC on the vectors, on the same folds:
    strokes7 with mirror pairs (as the shipped model), keypoints_movenet with the per-match
    handedness flag (as `movenet`)."""
    from tennis_coach.classify.sequence_model import SequenceCNNClassifier

    config = FeatureConfig(n_samples=32)
    out = {}
    if (CACHE / "strokes7").is_dir():
        skeletons, y, groups = strokes7()
        sequences = np.stack([[stroke_channels(seq, "right", config=config).to_numpy()
                               for seq in (s, mirror(s))] for s in skeletons])
        cnn = MirrorAveragedClassifier(SequenceCNNClassifier(random_state=SEED))
        vectors = pair_matrix(skeletons, progress=True)
        out["strokes7"] = {
            "psosvc": report("strokes7 PSOSVC", grouped_cv(OPTIONS.svm(), vectors, y,
                                                           groups)),
            "cnn": report("strokes7 1D-CNN", grouped_cv(cnn, sequences, y, groups))}
    skeletons, y, matches, hands = movenet()
    sequences = np.stack([stroke_channels(s, h, config=config).to_numpy()
                          for s, h in zip(skeletons, hands)])
    cnn = SequenceCNNClassifier(random_state=SEED)
    out["movenet"] = {
        "psosvc": report("movenet PSOSVC", grouped_cv(psosvc(MOVENET_OPTIONS),
                                                      flagged_features(skeletons, hands), y,
                                                      matches)),
        "cnn": report("movenet 1D-CNN", grouped_cv(cnn, sequences, y, matches))}
    return out


def cmd_speed() -> dict:
    clip = require_shared_data() / "strokes7" / "forehand" / "forehand1.mp4"
    exe = str(Path(sys.executable).with_name("tennis-coach"))
    times = {}
    with_env = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    for repeat in range(2):  # the first run warms the disk cache; keep the second
        for command in ("pose", "analyze"):
            outdir = ROOT / "bench" / "results" / f"speed_{command}"
            started = time.perf_counter()
            subprocess.run([exe, command, str(clip), "-o", str(outdir), "--quiet"], check=True,
                           env={**os.environ, **with_env}, stdout=subprocess.DEVNULL)
            times[command] = time.perf_counter() - started
    ratio = times["analyze"] / times["pose"]
    print(f"{clip.name}: pose {times['pose']:.2f} s, analyze {times['analyze']:.2f} s, "
          f"ratio {ratio:.2f} (limit 1.3)")
    return {"clip": str(clip), "seconds": times, "ratio": ratio}


def cmd_segment() -> dict:
    """Strokes found in the rally demos (our pose pipeline) for a range of slow-motion factors.

    By eye (contact sheets of every 5th frame): demo_forehand holds 2 forehands (contacts near
    frames 132 and 465), demo_serve 1 serve (contact near frame 405).
    """
    from tennis_coach.analysis import analyze
    from tennis_coach.pipeline import extract_skeleton
    from tennis_coach.segment import find_strokes

    expected = {"demo_forehand": 2, "demo_serve": 1}
    out = {}
    for clip, count in expected.items():
        video = require_shared_data() / "rallies" / f"{clip}.mp4"
        cache = CACHE / "rallies" / f"{clip}.json"
        if not cache.exists():
            extract_skeleton(video, progress=True).skeleton.save(cache)
        skeleton = load_keypoints(cache)
        found = {factor: [int(skeleton.frame_index[s.contact]) for s in
                          find_strokes(skeleton.replace(fps=skeleton.fps * factor), "auto")]
                 for factor in (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0)}
        labels = [s.label for s in analyze(cache, slow_motion=4.0).strokes]
        out[clip] = {"expected": count, "contact_frames_by_slow_motion": found,
                     "labels_at_slow_motion_4": labels}
        for factor, contacts in found.items():
            print(f"{clip} slow motion x{factor:g}: {len(contacts)} strokes (expected {count}), "
                  f"contact frames {contacts}")
        print(f"{clip} classes at slow motion x4: {labels}")
    return out


COMMANDS = {"strokes7": cmd_strokes7, "movenet": cmd_movenet, "movenet-pairs": cmd_movenet_pairs,
            "thetis": cmd_thetis,
            "grid": cmd_grid, "torch": cmd_torch, "speed": cmd_speed, "segment": cmd_segment}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=list(COMMANDS))
    args = parser.parse_args()
    results = COMMANDS[args.command]()
    name = "classify_" + args.command.replace("-", "_")
    print(f"saved {save_results(name, results)}")


if __name__ == "__main__":
    pd.set_option("display.width", 160)
    main()
