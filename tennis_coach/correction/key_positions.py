"""Key positions a coach reads: ready, end of backswing, contact, finish, with a range per metric.

A stroke window (`StrokeWindow`, on `GRID_S` around contact) gives four instants (`KEY_POSITIONS`):
`ready` (the ready phase's start, else the window's start), `end_of_backswing` (the forward
swing's start), `contact` (0 s) and `finish` (`AFTER_S` after contact, the window's end). At each,
the metrics a coach measures (`METRICS`), in Sports2D's unsigned degrees: knee flexion of both
legs, elbow flexion and shoulder elevation of the hitting arm, trunk lean towards the hitting
side, shoulder tilt (hitting shoulder higher). A reference keeps its experts' 10th-90th
percentiles of each (`expert_ranges`, each expert at his own key instants). A student's value
inside the range is `green`; outside by at most half the range's width (at least
`AMBER_MIN_DEG`), `amber`; further, `red`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from tennis_coach.correction.chains import CHANNELS, body_side

KEY_POSITIONS = ("ready", "end_of_backswing", "contact", "finish")
KEY_PHASE = {"ready": "ready", "end_of_backswing": "forward_swing"}  # position -> phase start
# metric -> (channel, sign from the control convention to the unsigned metric, words)
METRICS: dict[str, tuple[str, float, str]] = {
    "right_knee_flexion_deg": ("right_knee", -1.0, "knee flexion"),
    "left_knee_flexion_deg": ("left_knee", -1.0, "knee flexion"),
    "elbow_flexion_deg": ("elbow", 1.0, "elbow flexion"),
    "shoulder_elevation_deg": ("shoulder", 1.0, "shoulder elevation"),
    "trunk_lean_deg": ("trunk_lean", 1.0, "trunk lean to the hitting side"),
    "shoulder_tilt_deg": ("shoulder_tilt", 1.0, "shoulder tilt (hitting side up)"),
}
MIN_EXPERTS = 3  # experts with a known value needed for a range
AMBER_MIN_DEG = 5.0


@dataclass(frozen=True)
class KeyMetric:
    """One metric at one key position: the student's value, the experts' range, the mark."""

    metric: str
    label: str  # in the player's own words, e.g. "left knee flexion"
    value_deg: float | None
    expert_p10_deg: float | None
    expert_p90_deg: float | None
    mark: str  # green, amber, red, or unknown


@dataclass(frozen=True)
class KeyPosition:
    """One key position of a stroke: its time from contact, the student's source frame (None
    outside the clip) and its metrics."""

    position: str
    time_s: float
    frame: int | None
    metrics: list[KeyMetric]

    def to_dict(self) -> dict:
        return asdict(self)


def key_times_s(phase_starts_s: dict[str, float], grid_s: np.ndarray) -> dict[str, float]:
    """Seconds from contact of each key position, inside the grid."""
    times = {"ready": phase_starts_s.get("ready", grid_s[0]),
             "end_of_backswing": phase_starts_s.get("forward_swing", grid_s[0]),
             "contact": 0.0, "finish": grid_s[-1]}
    return {name: float(np.clip(t, grid_s[0], grid_s[-1])) for name, t in times.items()}


def key_values(angle_deg: np.ndarray, phase_starts_s: dict[str, float], grid_s: np.ndarray
               ) -> dict[str, dict[str, float]]:
    """Position -> metric -> value (deg, NaN unknown) of one window's (N, C) angles."""
    out = {}
    for name, t_s in key_times_s(phase_starts_s, grid_s).items():
        row = int(np.argmin(np.abs(grid_s - t_s)))
        out[name] = {metric: float(sign * angle_deg[row, CHANNELS.index(channel)])
                     for metric, (channel, sign, _) in METRICS.items()}
    return out


def expert_ranges(windows: list, grid_s: np.ndarray) -> dict[str, dict[str, list[float]]]:
    """Position -> metric -> [10th, 90th percentile] over the experts' windows (where at least
    `MIN_EXPERTS` know it)."""
    values = [key_values(w.angle_deg, w.phase_starts_s, grid_s) for w in windows]
    ranges: dict[str, dict[str, list[float]]] = {}
    for name in KEY_POSITIONS:
        for metric in METRICS:
            known = np.array([v[name][metric] for v in values])
            known = known[np.isfinite(known)]
            if len(known) >= MIN_EXPERTS:
                ranges.setdefault(name, {})[metric] = [
                    round(float(np.percentile(known, 10)), 2),
                    round(float(np.percentile(known, 90)), 2)]
    return ranges


def mark(value_deg: float, low_deg: float, high_deg: float) -> str:
    """green inside [low, high], amber up to half its width beyond (at least `AMBER_MIN_DEG`),
    red further."""
    if not np.isfinite(value_deg):
        return "unknown"
    if low_deg <= value_deg <= high_deg:
        return "green"
    margin = max((high_deg - low_deg) / 2.0, AMBER_MIN_DEG)
    return "amber" if low_deg - margin <= value_deg <= high_deg + margin else "red"


def key_positions(angle_deg: np.ndarray, phase_starts_s: dict[str, float], grid_s: np.ndarray,
                  ranges: dict[str, dict[str, list[float]]], handedness: str,
                  frame_of: dict[str, int | None]) -> list[KeyPosition]:
    """The student's key positions against the experts' ranges (see the module docstring)."""
    values = key_values(angle_deg, phase_starts_s, grid_s)
    times = key_times_s(phase_starts_s, grid_s)
    out = []
    for name in KEY_POSITIONS:
        metrics = []
        for metric, (channel, _, words) in METRICS.items():
            value = values[name][metric]
            low, high = ranges.get(name, {}).get(metric, (None, None))
            label = (f"{body_side(channel, handedness).split()[0]} {words}"
                     if channel.endswith("knee") or channel in ("shoulder", "elbow") else words)
            metrics.append(KeyMetric(
                metric, label, round(value, 1) if np.isfinite(value) else None, low, high,
                mark(value, low, high) if low is not None else "unknown"))
        out.append(KeyPosition(name, round(times[name], 3), frame_of.get(name), metrics))
    return out
