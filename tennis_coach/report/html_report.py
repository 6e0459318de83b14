"""One self-contained HTML page of an analysis: strokes, scores, advice and each chain's curves.

The page opens offline: its style is inline and its plots are PNGs (matplotlib, Agg) inlined as
base64 `data:` URIs. Every text taken from the analysis is escaped. Plots are on the normalised
time of the correction (`TIME_NORM`: -1 = the grid's start, 0 = contact, 1 = its end), one
small panel per channel: the student's curve, the target theta_e, the expert band (reference +-
spread) and the phases (in the student's time) shaded and labelled.
"""

from __future__ import annotations

import base64
import io
from html import escape
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from tennis_coach.version import __version__
from tennis_coach.classify.confidence import uncertain_text
from tennis_coach.correction.chains import CHANNELS, body_side
from tennis_coach.correction.warping import GRID_S, TIME_NORM
from tennis_coach.correction.scoring import PHASE_WORDS
from tennis_coach.files import write_atomic
from tennis_coach.report.key_positions import key_positions_html

if TYPE_CHECKING:
    from tennis_coach.analysis import AnalysisResult, StrokeResult
    from tennis_coach.correction.compare import Deviation
    from tennis_coach.correction.scoring import Advice, Assessment

PLOT_CHAINS: dict[str, tuple[str, ...]] = {
    "legs": ("right_hip", "right_knee", "left_hip", "left_knee"),
    "hitting arm": ("shoulder", "elbow"),
    "trunk lean": ("trunk_lean",),
    "shoulder tilt": ("shoulder_tilt",),
}
# what the degrees of each channel mean (the control convention of `correction.chains`)
AXIS_LABELS = {"hip": "thigh from trunk", "knee": "minus knee flexion",
               "shoulder": "upper arm from trunk", "elbow": "elbow flexion",
               "trunk_lean": "lean to hitting side", "shoulder_tilt": "hitting shoulder up"}
PHASE_SHORT = {"ready": "R", "backswing": "B", "forward_swing": "F", "contact": "C",
               "follow_through": "FT"}
PHASE_COLOURS = {"ready": "#dde8f8", "backswing": "#fbe6cc", "forward_swing": "#dcf0d8",
                 "contact": "#f5d5d5", "follow_through": "#e9e0f4"}
STUDENT, TARGET, BAND = "#1f5fbf", "#d0342c", "#9aa5b1"
PANEL_IN = (2.5, 1.9)  # one panel's width and height in inches
PLOT_DPI = 90
STYLE = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;margin:2em auto;
max-width:1100px;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.5em}h2{font-size:1.2em;border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:2em}h3{font-size:1em;margin:1.2em 0 .4em}
table{border-collapse:collapse;margin:.4em 0}th,td{padding:.2em .7em;text-align:left;
border-bottom:1px solid #e4e4e4}th{background:#f4f4f4}td.num{text-align:right}
.score{font-size:1.6em;font-weight:bold}.muted{color:#666}.tables{display:flex;gap:2em;
flex-wrap:wrap}figure{margin:.5em 0}figcaption{font-weight:bold;margin-bottom:.2em}
img{max-width:100%;height:auto}.key span{display:inline-block;margin-right:1.2em}
.swatch{display:inline-block;width:1.6em;height:.7em;margin-right:.3em;vertical-align:middle}
.keypositions{display:flex;gap:1em;flex-wrap:wrap}.keypos{flex:1 1 240px}
.keypos h4{margin:.3em 0}.keypos td,.keypos th{font-size:.85em;padding:.1em .4em}
"""


def write_report(result: "AnalysisResult", path: str | Path) -> Path:
    """Write the report page of `result` to `path` atomically; returns the path."""
    write_atomic(path, report_html(result))
    return Path(path)


def report_html(result: "AnalysisResult") -> str:
    """The whole page as a string."""
    name = Path(result.source).name
    body = [f"<h1>Stroke report: {escape(name)}</h1>", _overview(result),
            _stroke_table(result)]
    body += [_stroke_section(result, stroke) for stroke in result.strokes]
    body.append(f'<p class="muted">tennis_coach {escape(__version__)}</p>')
    return ("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<title>{escape(name)}: stroke report</title>\n<style>{STYLE}</style>\n</head>\n"
            "<body>\n" + "\n".join(body) + "\n</body>\n</html>\n")


def _overview(result: "AnalysisResult") -> str:
    rows = [("clip", result.source), ("handedness", result.handedness),
            ("mode", result.mode or "no correction"), ("reference", result.reference or "-"),
            ("stroke model", result.model),
            ("frames", f"{result.n_frames} at {result.fps:g} fps (real time)"
             + (f", slow motion x{result.slow_motion:g}" if result.slow_motion != 1 else ""))]
    return _table((), rows)


def _stroke_table(result: "AnalysisResult") -> str:
    if not result.strokes:
        return "<p>No stroke found in this clip.</p>"
    rows = [(f"#{s.index + 1}", _span(s), _class_text(s), _score_text(s)) for s in result.strokes]
    return "<h2>Strokes</h2>\n" + _table(("stroke", "time", "class", "score"), rows)


def _class_text(stroke: "StrokeResult") -> str:
    """'forehand 92%', or with the two likeliest classes when the model is unsure."""
    return f"{stroke.label} {stroke.probability:.0%}" + (
        f" ({uncertain_text(stroke.probabilities)})" if stroke.uncertain else "")


def _stroke_section(result: "AnalysisResult", stroke: "StrokeResult") -> str:
    title = f"#{stroke.index + 1} {_class_text(stroke)}, {_span(stroke)}"
    parts = [f'<section id="stroke-{stroke.index + 1}">', f"<h2>{escape(title)}</h2>"]
    correction = stroke.correction
    if correction is None or not correction.scored:
        reason = "correction not run" if correction is None else correction.reason
        parts.append(f"<p><b>Not scored:</b> {escape(reason)}</p>")
    else:
        parts += _assessment_parts(stroke, result.handedness)
        parts.append(key_positions_html(result, stroke))
    parts.append("</section>")
    return "\n".join(parts)


def _assessment_parts(stroke: "StrokeResult", handedness: str) -> list[str]:
    correction = stroke.correction
    a = correction.assessment
    parts = [f'<p><span class="score">{escape(_score_text(stroke))}</span> '
             f'<span class="muted">({escape(correction.mode)} mode, reference '
             f"{escape(correction.reference or '-')}: {escape(correction.reference_view)})"
             "</span></p>"]
    if correction.class_choice:
        parts.append(f"<p><b>Class:</b> {escape(correction.class_choice['why'])}</p>")
    parts += [_score_tables(a), "<h3>Advice</h3>", _advice_list(a.advice)]
    if a.not_scored:
        parts += ["<h3>Not scored</h3>", "<ul>" + "".join(
            f"<li><b>{escape(joint)}</b>: {escape(why)}</li>"
            for joint, why in a.not_scored.items()) + "</ul>"]
    parts += ["<h3>Joint angles over the stroke</h3>", _plot_key(correction.deviation)]
    parts += [_chain_figure(chain, channels, correction.deviation, handedness, stroke.index)
              for chain, channels in PLOT_CHAINS.items()]
    return parts


def _score_tables(a: "Assessment") -> str:
    joints = [(joint, f"{score:.0f}") for joint, score in a.joint_scores.items()]
    phases = [(_phase_words(phase), f"{score:.0f}") for phase, score in a.phase_scores.items()]
    return ('<div class="tables"><div><h3>Joint scores</h3>' + _table(("joint", "score"), joints)
            + "</div><div><h3>Phase scores</h3>" + _table(("phase", "score"), phases)
            + "</div></div>")


def _advice_list(advice: list["Advice"]) -> str:
    if not advice:
        return "<p>No correction needed: every joint is within the expert range.</p>"
    return '<ol class="advice">' + "".join(f"<li>{escape(item.message)}</li>"
                                           for item in advice) + "</ol>"


def _plot_key(dev: "Deviation") -> str:
    """The legend of every plot, in HTML (the panels are too small for one)."""
    items = [(STUDENT, "student"), (TARGET, "target &theta;<sub>e</sub> (dashed)"),
             (BAND, "expert reference &plusmn; spread")]
    key = "".join(f'<span><i class="swatch" style="background:{colour}"></i>{text}</span>'
                  for colour, text in items)
    phases = "".join(f'<span><i class="swatch" style="background:{_phase_colour(p)}"></i>'
                     f"{escape(PHASE_SHORT.get(p, p))} = {escape(_phase_words(p))}</span>"
                     for p in dev.phases)
    return (f'<p class="key">{key}</p><p class="key">{phases}</p><p class="muted">Time: -1 = '
            f"{-GRID_S[0]:g} s before contact, 0 = contact, 1 = {GRID_S[-1]:g} s after (the "
            "phases in the student's time).</p>")


def _chain_figure(chain: str, channels: tuple[str, ...], dev: "Deviation", handedness: str,
                  index: int) -> str:
    names = ", ".join(body_side(ch, handedness) for ch in channels)
    alt = f"{chain} of stroke {index + 1}: {names}"
    png = _chain_png(channels, dev, handedness)
    return (f'<figure class="chain" data-chain="{escape(chain)}"><figcaption>'
            f"{escape(chain.capitalize())}</figcaption><img alt=\"{escape(alt)}\" "
            f'src="data:image/png;base64,{base64.b64encode(png).decode("ascii")}"></figure>')


def _chain_png(channels: tuple[str, ...], dev: "Deviation", handedness: str) -> bytes:
    """One row of panels, one per channel, as PNG bytes."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(PANEL_IN[0] * len(channels), PANEL_IN[1]), dpi=PLOT_DPI)
    axes = fig.subplots(1, len(channels), squeeze=False)[0]
    for ax, channel in zip(axes, channels):
        _panel(ax, channel, dev, handedness)
    width_in = PANEL_IN[0] * len(channels)
    fig.subplots_adjust(left=0.6 / width_in, right=1 - 0.15 / width_in, top=0.82, bottom=0.2,
                        wspace=0.35)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=PLOT_DPI)
    return buffer.getvalue()


def _panel(ax, channel: str, dev: "Deviation", handedness: str) -> None:
    """One channel's curves over normalised time, the phases shaded and labelled."""
    c = CHANNELS.index(channel)
    t = TIME_NORM
    reference, spread = dev.reference_deg[:, c], dev.spread_deg[:, c]
    for name, (start, stop) in dev.phases.items():
        a, b = t[start], t[min(stop, len(t) - 1)]
        ax.axvspan(a, b, color=_phase_colour(name), lw=0)
        ax.text((a + b) / 2, 1.0, PHASE_SHORT.get(name, name), transform=ax.get_xaxis_transform(),
                ha="center", va="bottom", fontsize=7, color="#555")
    ax.fill_between(t, reference - spread, reference + spread, color=BAND, alpha=0.35, lw=0)
    ax.plot(t, dev.target_deg[:, c], color=TARGET, lw=1.3, ls="--")
    ax.plot(t, dev.student_deg[:, c], color=STUDENT, lw=1.6)
    ax.axvline(0.0, color="#444", lw=0.6, ls=":")
    title = body_side(channel, handedness)
    if channel in dev.unreliable:
        title += " (not scored)"
    ax.set_title(title, fontsize=9, pad=11)
    kind = channel if channel in AXIS_LABELS else channel.split("_")[-1]
    ax.set_ylabel(f"{AXIS_LABELS[kind]} (deg)", fontsize=7)
    ax.set_xlim(t[0], t[-1])
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.25, lw=0.5)


def _phase_words(phase: str) -> str:
    return PHASE_WORDS.get(phase, phase.replace("_", " "))


def _phase_colour(phase: str) -> str:
    return PHASE_COLOURS.get(phase, "#eeeeee")


def _table(columns: tuple[str, ...], rows: list[tuple]) -> str:
    """An escaped table (no header row without `columns`); numbers are right-aligned."""
    head = "<tr>" + "".join(f"<th>{escape(c)}</th>" for c in columns) + "</tr>" if columns else ""
    body = "".join("<tr>" + "".join(_cell(value) for value in row) + "</tr>" for row in rows)
    return f"<table>{head}{body}</table>"


def _cell(value: object) -> str:
    text = str(value)
    numeric = text.replace(".", "", 1).isdigit()
    return f'<td class="num">{escape(text)}</td>' if numeric else f"<td>{escape(text)}</td>"


def _span(stroke: "StrokeResult") -> str:
    return f"{stroke.start_s:.2f}-{stroke.end_s:.2f} s (contact {stroke.contact_s:.2f} s)"


def _score_text(stroke: "StrokeResult") -> str:
    correction = stroke.correction
    if correction is None or not correction.scored:
        return "not scored"
    score = correction.assessment.score
    return f"{score:.0f}/100" if np.isfinite(score) else "no score (no joint measured)"
