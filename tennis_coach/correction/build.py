"""Expert reference libraries from a folder of class subfolders (`tennis-coach reference build`).

Every clip (video or keypoint file; videos go through the pose cache of `train`) is cleaned,
made right-handed (hitting side read by the shipped hand model), its stroke found
(`segment.main_stroke`) and its contact placed by the shipped contact model, as `analyze` does.
Its `StrokeWindow`s join its class: that of the 2D image angles, and that of the 3D angles when
the skeleton has the pose model's world landmarks (`chains.StrokeAngles.source`).
"""

from __future__ import annotations

import datetime
from pathlib import Path
from typing import Any

from tqdm import tqdm

from tennis_coach.classify.helpers import helper_models
from tennis_coach.classify.model_files import library_versions
from tennis_coach.correction.chains import StrokeAngles
from tennis_coach.correction.view import stroke_view
from tennis_coach.correction.reference import (MIN_EXPERTS, ReferenceLibrary, StrokeWindow,
                                               build_library)
from tennis_coach.datasets import discover, load_skeletons
from tennis_coach.errors import InputError
from tennis_coach.kinematics import KinematicsConfig, clean
from tennis_coach.pose.sequence import SkeletonSequence
from tennis_coach.segment import SegmentConfig, main_stroke, side_and_strokes

CARD_LIBRARIES = ("tennis-coach", "numpy", "scipy", "dtaidistance", "mediapipe")


def expert_windows(skeleton: SkeletonSequence, source: str = "", handedness: str = "auto",
                   kinematics: KinematicsConfig = KinematicsConfig(),
                   segment: SegmentConfig = SegmentConfig(), hand_model: Any = None,
                   contact_model: Any = None) -> dict[str, StrokeWindow]:
    """Angle source (`image`, and `world` with 3D landmarks) -> the window of the main stroke
    of a one-stroke clip (raw skeleton, real-time fps) on the hitting side and around the
    contact `analyze` finds (`hand_model`, `contact_model`: as in `analyze`; None: the shipped
    ones, False: none)."""
    hands, contacts = helper_models(hand_model if handedness == "auto" else False, contact_model)
    cleaned, _ = clean(skeleton, kinematics)
    side, prepared, _ = side_and_strokes(skeleton, cleaned, handedness, hands, segment)
    stroke, _ = main_stroke(prepared, segment)
    if contacts is not None:
        stroke = contacts.refine(prepared, [stroke], segment)[0]
    view = stroke_view(prepared, stroke.contact).view
    sources = ("image",) if prepared.world_xyz is None else ("image", "world")
    return {name: StrokeWindow.around(StrokeAngles.from_skeleton(prepared, side, source=name),
                                      stroke, prepared.fps, source, view) for name in sources}


def build_from_folder(data: str | Path, cache_dir: str | Path = ".cache", command: str = "",
                      progress: bool = True, view_experts: int = 0) -> ReferenceLibrary:
    """Build a library from class subfolders of expert clips; bad clips are skipped and listed.
    With `view_experts`, also a reference per (class, view) with that many experts of it."""
    dataset = discover(data)
    kept, skeletons, skipped = load_skeletons(dataset, Path(cache_dir), progress)
    hands, contacts = helper_models()  # the shipped ones, loaded once
    windows: dict[str, dict[str, list[StrokeWindow]]] = {"image": {}, "world": {}}
    for path, label, skeleton in tqdm(list(zip(kept.paths, kept.labels, skeletons)),
                                      desc="references", disable=not progress):
        for name, window in expert_windows(skeleton, _relative(path, data), hand_model=hands,
                                           contact_model=contacts).items():
            windows[name].setdefault(label, []).append(window)
    return build_library(windows["image"], _card(data, command, windows["image"], skipped),
                         view_experts, windows["world"])


def _card(data: str | Path, command: str, windows: dict[str, list[StrokeWindow]],
          skipped: dict[str, str]) -> dict[str, Any]:
    """The library's card: source, command, date, clips used and skipped, versions."""
    too_few = sorted(label for label, items in windows.items() if len(items) < MIN_EXPERTS)
    if len(too_few) == len(windows):
        raise InputError(data, f"every class has fewer than {MIN_EXPERTS} usable clips")
    return {
        "source_folder": str(Path(data).resolve()), "command": command,
        "created": datetime.date.today().isoformat(),
        "clips_used": {label: [w.source for w in items] for label, items in sorted(windows.items())},
        "clips_skipped": skipped, "classes_with_too_few_clips": too_few,
        "versions": library_versions(CARD_LIBRARIES),
    }


def _relative(path: Path, root: str | Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(Path(root).resolve()))
    except ValueError:
        return str(path)


def card_markdown(library: ReferenceLibrary) -> str:
    """The library's card as markdown: source, command, versions, clips used and skipped."""
    card = library.card
    lines = ["# Expert reference library", "",
             f"- source folder: `{card.get('source_folder', '')}`",
             f"- command: `{card.get('command', '')}`", f"- created: {card.get('created', '')}",
             "- versions: " + ", ".join(f"{k} {v}" for k, v in card.get("versions", {}).items()),
             "", "| class | expert strokes | 3D reference (experts) | references of one view "
             "(experts) | phase starts (s from contact) |", "|---|---|---|---|---|"]
    for label in library.classes:
        ref = library.references[label]
        starts = ", ".join(f"{k} {v:+.2f}" for k, v in ref.phase_starts_s.items())
        views = ", ".join(f"{view} ({len(r.sources)})"
                          for view, r in library.views.get(label, {}).items()) or "none"
        world = library.world.get(label)
        lines.append(f"| {label} | {len(ref.sources)} | "
                     f"{len(world.sources) if world else 'none'} | {views} | {starts} |")
    skipped = card.get("clips_skipped", {})
    lines += ["", f"## Clips skipped ({len(skipped)})", ""]
    lines += [f"- `{path}`: {problem}" for path, problem in skipped.items()] or ["none"]
    too_few = card.get("classes_with_too_few_clips", [])
    if too_few:
        lines += ["", f"Classes left out (fewer than {MIN_EXPERTS} usable clips): "
                  + ", ".join(too_few)]
    return "\n".join(lines) + "\n"
