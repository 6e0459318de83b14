"""`tennis-coach reference build DATA -o LIBRARY`: an expert reference library and its card from
a folder of class subfolders of expert clips."""

from __future__ import annotations

import argparse
from pathlib import Path

from tennis_coach.correction.build import build_from_folder, card_markdown
from tennis_coach.correction.reference import ReferenceLibrary
from tennis_coach.files import write_atomic


def run(args: argparse.Namespace) -> None:
    command = f"tennis-coach reference build {args.data} -o {args.output}" + (
        f" --view-experts {args.view_experts}" if args.view_experts else "")
    run_build_command(args.data, args.output, args.cache_dir, command, progress=not args.quiet,
                      view_experts=args.view_experts)


def run_build_command(data: Path, output: Path, cache_dir: Path, command: str,
                      progress: bool = True, view_experts: int = 0) -> ReferenceLibrary:
    """The library JSON and its card (markdown) beside it; the skipped clips printed."""
    library = build_from_folder(data, cache_dir, command, progress, view_experts)
    library.save(output)
    card_path = output.with_suffix(".card.md")
    write_atomic(card_path, card_markdown(library))
    for path, problem in library.card["clips_skipped"].items():
        print(f"  skipped {path}: {problem}")
    print(f"{sum(len(r.sources) for r in library.references.values())} expert strokes in "
          f"{len(library.references)} classes: {', '.join(library.classes)}")
    print(f"wrote {output} and {card_path}")
    return library
