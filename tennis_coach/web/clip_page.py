"""What the clip page shows of one analysis record: each stroke's class, score, advice, joint
and phase scores, angle curves (student, target, expert band) and video times, and the data
of the side-by-side view (student's and expert's angles on the same normalised time)."""

from __future__ import annotations

from typing import Any

from markupsafe import Markup

from tennis_coach.classify.confidence import uncertain_text
from tennis_coach.correction.chains import CHANNELS, body_side
from tennis_coach.web.db import Clip
from tennis_coach.web.svg import line_chart

CURVE_COLOURS = ("#1f77b4", "#d62728")  # student, target


def clip_data(clip: Clip, record: dict[str, Any] | None, has_video: bool) -> dict[str, Any]:
    """The page's values; `strokes` empty until the analysis is done."""
    analysis = (record or {}).get("analysis")
    out: dict[str, Any] = {"status": clip.analysis.status, "error": clip.analysis.error,
                           "kind": clip.analysis.kind, "has_video": has_video,
                           "warnings": (record or {}).get("warnings", []), "analysis": None,
                           "strokes": [], "side_by_side": {"strokes": []}}
    if not analysis:
        return out
    rate = analysis["fps"] / analysis["slow_motion"]  # frames per second of the clip itself
    out["analysis"] = analysis
    for stroke in analysis["strokes"]:
        out["strokes"].append(_stroke(stroke, rate, analysis["handedness"]))
        out["side_by_side"]["strokes"].append(_side(stroke))
    return out


def _stroke(stroke: dict[str, Any], rate: float, handedness: str) -> dict[str, Any]:
    correction = stroke.get("correction") or {}
    scored = correction.get("status") == "scored"
    return {"index": stroke["index"], "label": stroke["label"],
            "probability": stroke["probability"], "uncertain": stroke["uncertain"],
            "uncertain_text": uncertain_text(stroke["probabilities"]),
            "start_video_s": round(stroke["start_frame"] / rate, 3),
            "contact_video_s": round(stroke["contact_frame"] / rate, 3),
            "end_video_s": round(stroke["end_frame"] / rate, 3),
            "scored": scored, "reason": correction.get("reason", "no correction"),
            "against": correction.get("label", stroke["label"]),
            "score": correction.get("score") if scored else None,
            "grade": correction.get("grade", ""), "advice": correction.get("advice", []),
            "joint_scores": correction.get("joint_scores", {}),
            "phase_scores": correction.get("phase_scores", {}),
            "charts": _charts(correction, handedness) if scored else []}


def _charts(correction: dict[str, Any], handedness: str) -> list[Markup]:
    """One chart per channel: student and target, the expert's mean +- spread as a band."""
    curves = correction.get("curves") or {}
    time = curves.get("time_norm", [])
    charts = []
    for channel in CHANNELS:
        values = curves.get(channel)
        if not values:
            continue
        low = [None if r is None or s is None else r - s
               for r, s in zip(values["reference_deg"], values["spread_deg"])]
        high = [None if r is None or s is None else r + s
                for r, s in zip(values["reference_deg"], values["spread_deg"])]
        charts.append(line_chart(
            {"student": list(zip(time, values["student_deg"])),
             "target": list(zip(time, values["target_deg"]))},
            title=f"{body_side(channel, handedness)} (deg) over normalised time",
            band=(time, low, high), colours=CURVE_COLOURS, width=360, height=150))
    return charts


def _side(stroke: dict[str, Any]) -> dict[str, Any]:
    """Student's and expert reference's angles per channel on normalised time."""
    correction = stroke.get("correction") or {}
    curves = correction.get("curves") or {}
    return {"index": stroke["index"], "time_norm": curves.get("time_norm", []),
            "student": {c: curves[c]["student_deg"] for c in CHANNELS if c in curves},
            "expert": {c: curves[c]["reference_deg"] for c in CHANNELS if c in curves}}
