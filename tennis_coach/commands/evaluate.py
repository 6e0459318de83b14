"""`tennis-coach evaluate ROSTER -o OUT`: a whole class on Dask, Table 1/2-style scores."""

from __future__ import annotations

import argparse


def run(args: argparse.Namespace) -> None:
    from tennis_coach.evaluation import evaluate

    result = evaluate(args.roster, args.outdir, workers=args.workers, scheduler=args.scheduler,
                      model=args.model, reference=args.reference, config=args.config,
                      mode=args.mode, body_mass_kg=args.body_mass_kg,
                      missing_ok=args.missing_ok, progress=not args.quiet)
    print(result.describe())
