"""`tennis-coach simulate`: the paper's tracking-model figures (PNG and CSV) and their headline
numbers."""

from __future__ import annotations

import argparse


def run(args: argparse.Namespace) -> None:
    from tennis_coach.control.figures import run_figures

    headline = run_figures(args.figure, args.outdir, args.config)
    for name in headline:
        print(f"  {name}: {args.outdir / name}.png, {args.outdir / name}.csv")
    print(f"headline numbers: {args.outdir / 'figures.json'}")
