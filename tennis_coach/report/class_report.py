"""The class report: one self-contained HTML page of a batch evaluation.

Summary statistics, Table 1 (action correction), Table 2 (teaching effect), the plots (PNGs
inlined as base64 `data:` URIs), and every clip with its status and a link to its own report
page (`reports/...`, written beside the class report). Style inline, no script, no external
asset; every text from the roster or the results is escaped.
"""

from __future__ import annotations

import base64
from html import escape
from typing import Any

import pandas as pd

from tennis_coach.version import __version__
from tennis_coach.report.html_report import STYLE

EXTRA_STYLE = """
td.bad{color:#b03a2e}td.ok{color:#2e7d32}.wide{overflow-x:auto}
table.data td,table.data th{font-size:.9em}
"""
PLOT_CAPTIONS = {"scores.png": "Distribution of the action-correction scores",
                 "before_after.png": "Before vs after, per student",
                 "faults.png": "The class's most common faults by joint and phase"}


def class_report_html(tables: dict[str, pd.DataFrame], plots: dict[str, bytes],
                      meta: dict[str, Any]) -> str:
    """The page from the tables (`summary`, `table1`, `table2`, `clips`), the PNGs by file
    name and a few facts of the run (`roster`, `clips`, `ok`, `failed`)."""
    title = f"Class report: {meta['roster']}"
    body = [f"<h1>{escape(title)}</h1>",
            f'<p class="muted">{meta["clips"]} clips, {meta["ok"]} analyzed, '
            f'{meta["failed"]} failed; tennis_coach {escape(__version__)}</p>',
            "<h2>Summary statistics</h2>", _table(tables["summary"], "summary"),
            "<h2>Table 1: action-correction score (last session)</h2>",
            _table(tables["table1"], "table1"),
            "<h2>Table 2: teaching effect</h2>",
            '<p class="muted">teaching effect = 50 + 50 tanh(change / 20): 50 = no change, '
            "higher = more improvement, over the stroke classes scored in both sessions</p>",
            _table(tables["table2"], "table2"), "<h2>Plots</h2>"]
    body += [_figure(name, png) for name, png in plots.items()]
    body += ["<h2>Clips</h2>", _clips_table(tables["clips"])]
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{escape(title)}</title>\n<style>{STYLE}{EXTRA_STYLE}</style>\n</head>\n"
            "<body>\n" + "\n".join(body) + "\n</body>\n</html>\n")


def _table(table: pd.DataFrame, name: str) -> str:
    head = "".join(f"<th>{escape(str(c).replace('_', ' '))}</th>" for c in table.columns)
    rows = "".join("<tr>" + "".join(_cell(v) for v in row) + "</tr>"
                   for row in table.itertuples(index=False))
    return (f'<div class="wide"><table class="data" id="{name}"><tr>{head}</tr>{rows}'
            "</table></div>")


def _cell(value: Any) -> str:
    if value is None or (isinstance(value, float) and value != value):
        return "<td></td>"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return f'<td class="num">{value:g}</td>'
    return f"<td>{escape(str(value))}</td>"


def _figure(name: str, png: bytes) -> str:
    data = base64.b64encode(png).decode("ascii")
    caption = escape(PLOT_CAPTIONS.get(name, name))
    return (f'<figure><figcaption>{caption}</figcaption><img alt="{caption}" '
            f'src="data:image/png;base64,{data}"></figure>')


def _clips_table(clips: pd.DataFrame) -> str:
    head = "".join(f"<th>{c}</th>" for c in ("line", "student", "session", "clip", "status",
                                             "strokes", "scores", "not scored", "report"))
    rows = []
    for row in clips.itertuples(index=False):
        status = "ok" if row.status == "ok" else "bad"
        link = (f'<a href="{escape(row.report, quote=True)}">clip report</a>' if row.report
                else "")
        rows.append("<tr>" + "".join(_cell(v) for v in (row.line, row.student, row.session,
                                                         row.clip))
                    + f'<td class="{status}">{escape(row.status)}</td>'
                    + "".join(_cell(v) for v in (row.strokes, row.scores, row.not_scored))
                    + f"<td>{link}</td></tr>")
    return (f'<div class="wide"><table class="data" id="clips"><tr>{head}</tr>'
            + "".join(rows) + "</table></div>")
