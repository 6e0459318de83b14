"""`tennis_coach.evaluate(roster, outdir)`: every clip of a class analyzed on Dask, the class
tables as DataFrames, and all outputs written to OUTDIR.

Outputs (replaced all together at the end of a run, `files.OutputSet`):
`table1_action_correction.csv`, `table2_teaching_effect.csv`, `clips.csv`, `summary.csv`,
`scores.png`, `before_after.png`, `faults.png`, `report.html` (the class report), each analyzed
clip's page under `reports/`, and `evaluation.json` (the run: options, clips computed and
reused, files). Finished clips are kept in `OUTDIR/.clips` (`store.py`), so rerunning the same
command after an interruption computes only the clips not finished yet.
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from tennis_coach.errors import InputError
from tennis_coach.evaluation.roster import Roster, load_roster
from tennis_coach.evaluation.store import ClipStore
from tennis_coach.evaluation.teaching import CLASSES_DIFFER
from tennis_coach.evaluation.tasks import BatchOptions, ClipTask, clip_task, describe
from tennis_coach.files import OutputSet, check_output_dir, output_stem

TABLE_FILES = {"table1": "table1_action_correction.csv", "table2": "table2_teaching_effect.csv",
               "clips": "clips.csv", "summary": "summary.csv"}
RUN_FILE = "evaluation.json"
REPORT_FILE = "report.html"


@dataclass(frozen=True)
class ClassEvaluation:
    """The tables of a class (DataFrames) and what the run did."""

    table1: pd.DataFrame
    table2: pd.DataFrame
    clips: pd.DataFrame
    summary: pd.DataFrame
    strokes: pd.DataFrame  # one row per scored stroke
    outdir: Path
    computed: list[str] = field(default_factory=list)  # keys of the clips analyzed by this run
    reused: list[str] = field(default_factory=list)  # keys found finished in OUTDIR/.clips

    @property
    def report(self) -> Path:
        return self.outdir / REPORT_FILE

    def describe(self) -> str:
        """A few terminal lines: clips, the class's mean scores, the failed clips, the files."""
        ok = self.clips.status == "ok"
        lines = [f"{len(self.clips)} clips of {len(self.table1)} students: {ok.sum()} analyzed, "
                 f"{(~ok).sum()} failed; {len(self.computed)} computed, {len(self.reused)} "
                 "reused from an earlier run"]
        for row in self.summary.itertuples():
            if row.n:
                sd = f", SD {row.sd:g}" if row.n > 1 else ""
                lines.append(f"  {row.quantity}: mean {row.mean:g}{sd}, min {row.min:g}, "
                             f"max {row.max:g} (n = {row.n})")
        lines += [f"  failed: {row.line} {row.clip}: {row.status}"
                  for row in self.clips[~ok].itertuples()]
        mixed = self.table2.reason.fillna("").str.startswith(CLASSES_DIFFER)
        if mixed.any():
            lines.append(f"hint: {mixed.sum()} student(s) got different stroke classes in their "
                         "two sessions (Table 2's reason); a `stroke` column in the roster names "
                         "each clip's class")
        lines.append(f"wrote {self.outdir / TABLE_FILES['table1']}, "
                     f"{TABLE_FILES['table2']}, {TABLE_FILES['clips']}, "
                     f"{TABLE_FILES['summary']}, plots and {self.report}")
        return "\n".join(lines)


def evaluate(roster: str | Path | pd.DataFrame | Roster, outdir: str | Path, *,
             workers: int | None = None, scheduler: str | None = None,
             model: str | Path | None = None, reference: str | Path | None = None,
             config: str | Path | None = None, mode: str | None = None,
             body_mass_kg: float | None = None, missing_ok: bool = False,
             progress: bool = False) -> ClassEvaluation:
    """Analyze every clip of `roster` (a CSV file, a folder of student folders, a DataFrame
    with paths relative to the working folder, or a `Roster`) and write the class's tables.

    `workers` local worker processes (default: one per core) or the Dask cluster at
    `scheduler`; `model`, `reference`, `config`, `mode` and `body_mass_kg` as for
    `tennis-coach analyze` (a roster's own `body_mass_kg` wins). Everything is checked before
    any clip is analyzed (InputError). `missing_ok`: a missing clip gets its row instead.
    """
    outdir = check_output_dir(outdir)
    roster = roster if isinstance(roster, Roster) else load_roster(roster, missing_ok=missing_ok)
    options = BatchOptions(*(None if p is None else Path(p) for p in (model, reference, config)),
                           mode, body_mass_kg)
    _check(roster, options, workers)
    started = time.perf_counter()
    fingerprint = options.fingerprint()
    tasks = [clip_task(entry, options, fingerprint) for entry in roster.entries]
    store = ClipStore(outdir)
    found = {t.key: store.get(t.key) for t in tasks if t is not None}
    reused = [k for k, record in found.items() if record is not None]
    todo = list({t.key: t for t in tasks if t is not None and found[t.key] is None}.values())
    computed = _compute(todo, store, workers, scheduler, progress)
    records = [None if t is None else found[t.key] or computed[t.key] for t in tasks]
    run = {"roster": roster.source, "options": describe(options), "computed": list(computed),
           "reused": reused, "compute_s": round(time.perf_counter() - started, 3)}
    result = write_outputs(roster, records, store, outdir, run)
    return ClassEvaluation(**result, outdir=outdir, computed=list(computed), reused=reused)


def _check(roster: Roster, options: BatchOptions, workers: int | None) -> None:
    """Every option and every entry's stroke class, before any work."""
    from tennis_coach.correction.reference import load_library
    from tennis_coach.correction.config import load_correction_config
    from tennis_coach.evaluation.worker import stroke_model
    from tennis_coach.pipeline import PoseOptions

    if workers is not None and workers < 1:
        raise InputError("--workers", f"must be at least 1, got {workers}")
    PoseOptions.from_config(options.config)
    load_correction_config(options.config, mode=options.mode, body_mass_kg=options.body_mass_kg)
    stroke_model(options.model)
    library = load_library(options.reference)
    for entry in roster.entries:
        if entry.stroke is not None and library.get(entry.stroke) is None:
            raise InputError(roster.source, f"{entry.line}: no reference for stroke class "
                                            f"{entry.stroke!r} (the library has "
                                            f"{', '.join(library.classes)})")


def _compute(todo: list[ClipTask], store: ClipStore, workers: int | None,
             scheduler: str | None, progress: bool) -> dict[str, dict[str, Any]]:
    from tennis_coach.evaluation.engine import dask_client, run_tasks

    if not todo:
        return {}
    with dask_client(workers, scheduler) as client:
        return run_tasks(todo, store, client, progress)


def write_outputs(roster: Roster, records: list[dict[str, Any] | None], store: ClipStore,
                   outdir: Path, run: dict[str, Any]) -> dict[str, pd.DataFrame]:
    """Tables, plots, the clips' pages, the class report and the run's record (`run` and the
    files), replaced together."""
    from tennis_coach.evaluation import plots, tables
    from tennis_coach.report.class_report import class_report_html

    reports = [_report_name(i, e) if r is not None and store.report_path(r["key"]).exists()
               else None for i, (e, r) in enumerate(zip(roster.entries, records))]
    result = class_tables(roster, records, reports)
    first, second, strokes = result["table1"], result["table2"], result["strokes"]
    last = strokes.merge(first[["student", "session"]], on=["student", "session"])
    pngs = {"scores.png": plots.score_distribution_png(first),
            "before_after.png": plots.before_after_png(second),
            "faults.png": plots.faults_png(tables.fault_counts(last))}
    ok = int((result["clips"].status == "ok").sum())
    meta = {"roster": roster.source, "clips": len(roster.entries), "ok": ok,
            "failed": len(roster.entries) - ok}
    names = list(TABLE_FILES.values()) + list(pngs) + [REPORT_FILE] + [r for r in reports if r]
    with OutputSet(outdir, replaces=_previous_files(outdir)) as outputs:
        for key, name in TABLE_FILES.items():
            outputs.path(name).write_text(result[key].to_csv(index=False), encoding="utf-8")
        for name, png in pngs.items():
            outputs.path(name).write_bytes(png)
        for name, record in zip(reports, records):
            if name:
                outputs.path(name).write_bytes(store.report_path(record["key"]).read_bytes())
        outputs.path(REPORT_FILE).write_text(class_report_html(result, pngs, meta),
                                             encoding="utf-8")
        outputs.path(RUN_FILE).write_text(json.dumps({**run, "files": names}, indent=2),
                                          encoding="utf-8")
    return result


def class_tables(roster: Roster, records: list[dict[str, Any] | None],
                 reports: list[str | None]) -> dict[str, pd.DataFrame]:
    """Table 1, Table 2, the clips, the summary and the scored strokes of a class (`records`
    and the clips' report names in roster order)."""
    from tennis_coach.evaluation import tables

    strokes = tables.stroke_table(roster, records)
    first, second = tables.table1(roster, strokes), tables.table2(roster, strokes)
    return {"table1": first, "table2": second,
            "clips": tables.clips_table(roster, records, reports),
            "summary": tables.summary_table(first, second), "strokes": strokes}


def _report_name(index: int, entry: Any) -> str:
    """`reports/<roster position>-<student>-<session>-<clip>.report.html`, file-name safe."""
    parts = [entry.student, entry.session, output_stem(entry.clip)]
    safe = "-".join(re.sub(r"[^A-Za-z0-9_.]+", "_", p).strip("._") or "_" for p in parts)
    return f"reports/{index + 1:03d}-{safe}.report.html"


def _previous_files(outdir: Path) -> list[str]:
    """The files the last run wrote (so that none of them stays beside the new ones)."""
    try:
        return list(json.loads((outdir / RUN_FILE).read_text(encoding="utf-8"))["files"])
    except (OSError, ValueError, KeyError, TypeError):
        return []
