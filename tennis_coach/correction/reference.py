"""Expert reference library: per stroke class, the median joint-angle trajectories of experts.

Each expert stroke becomes a `StrokeWindow`: the `StrokeAngles` channels resampled on a fixed
grid of real time around its contact (`GRID_S`: `BEFORE_S` before to `AFTER_S` after, at
`RATE_HZ`), so strokes are first aligned on contact. The class template is then refined by
dynamic time warping (dtaidistance, `align`): every stroke is warped onto the template, the
before-contact and after-contact halves separately so that contact stays on contact, and the
template becomes the per-sample median of the warped strokes (twice). The library keeps, per
class, channel and normalised time (-1 = `BEFORE_S` before contact, 0 = contact, 1 = `AFTER_S`
after): the median, the number of experts behind each sample, the median phase boundaries, and
two robust spreads (1.4826 x the median absolute deviation, at least `SPREAD_FLOOR_DEG`): that of
each expert's whole-stroke offset from the median (per channel: in 2D much of it is where the
camera stood), and that of what is left once the offset is taken out (per sample, lightly
smoothed over time). It is saved as JSON (a data format: loading runs no code).

A library holds, per class, a reference of the 2D image angles (`references`: every expert has
them) and, where the experts' skeletons had the pose model's 3D world landmarks, one of the 3D
angles (`world`; `chains.StrokeAngles.source`). A stroke with world landmarks is scored against
the 3D reference of its class, a keypoint file without them against the 2D one.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d

from tennis_coach.correction.cells import cell_scales, duration_ratios, raw_cells
from tennis_coach.correction.chains import CHANNELS, SOURCES, StrokeAngles
from tennis_coach.correction.key_positions import expert_ranges
from tennis_coach.correction.view import UNKNOWN, VIEWS
from tennis_coach.correction.warping import (AFTER_S, BEFORE_S, CONTACT_INDEX, GRID_S, RATE_HZ,
                                             align, interp_valid, phase_spans, warp)
from tennis_coach.deprecation import moved_names
from tennis_coach.errors import InputError
from tennis_coach.files import write_atomic
from tennis_coach.segment import PHASES, Stroke

# The time grid and the warping moved to `correction.warping` (tennis-coach 0.2).
__getattr__ = moved_names(__name__, {name: "tennis_coach.correction.warping" for name in (
    "TIME_NORM", "DTW_BAND", "CONTACT_HALF_WIDTH", "inverse", "fill_unknown")})
LIBRARY_FORMAT = "tennis_coach.references/1"
SPREAD_FLOOR_DEG = 5.0
MIN_EXPERTS = 3  # a sample with fewer experts behind it has no reference
MIN_VIEW_EXPERTS = 8  # a class gets a reference of one camera view from this many experts
REFINE_PASSES = 2


@dataclass(frozen=True)
class StrokeWindow:
    """One stroke's channels on `GRID_S` (NaN where unknown) and its phase starts (s from contact)."""

    angle_deg: np.ndarray  # (N, C)
    phase_starts_s: dict[str, float]
    source: str = ""
    view: str = UNKNOWN  # the camera's view of the player (`correction.view`)
    angle_source: str = "image"  # `chains.SOURCES`

    @classmethod
    def around(cls, angles: StrokeAngles, stroke: Stroke, fps: float, source: str = "",
               view: str = UNKNOWN) -> "StrokeWindow":
        """Resample a stroke's angles on the grid around its contact (frame positions in angles)."""
        contact_s = stroke.contact / fps
        positions = (contact_s + GRID_S) * fps
        frames = np.arange(len(angles.time_s))
        columns = []
        for c in range(len(angles.channels)):
            values = np.where(angles.valid[:, c], angles.angle_deg[:, c], np.nan)
            columns.append(interp_valid(positions, frames, values))
        starts = {phase.name: round((phase.start - stroke.contact) / fps, 4)
                  for phase in stroke.phases}
        return cls(np.column_stack(columns), starts, source, view, angles.source)


@dataclass(frozen=True)
class ClassReference:
    """The expert template of one stroke class on the grid (see the module docstring)."""

    label: str
    median_deg: np.ndarray  # (N, C)
    spread_deg: np.ndarray  # (N, C)
    n_experts: np.ndarray  # (N, C) experts behind each sample
    phase_starts_s: dict[str, float]  # s from contact on the template's time axis
    offset_spread_deg: np.ndarray  # (C,) spread of the experts' whole-stroke offsets
    sources: tuple[str, ...] = ()
    channels: tuple[str, ...] = CHANNELS
    view: str = ""  # "" for the pooled reference of every view
    # key position -> metric -> the experts' [10th, 90th percentile] (`key_positions`)
    key_ranges: dict[str, dict[str, list[float]]] = field(default_factory=dict)
    cell_scale: dict[str, float] = field(default_factory=dict)  # `cells.cell_scales`
    angle_source: str = "image"  # `chains.SOURCES`: 3D world-landmark or 2D image angles

    def alignment_scale_deg(self) -> np.ndarray:
        """(C,) each channel's typical spread (10 deg where unknown), weighting it in DTW."""
        return np.array([np.nanmedian(col) if np.isfinite(col).any() else 10.0
                         for col in self.spread_deg.T])

    def phase_index(self) -> dict[str, tuple[int, int]]:
        """[start, stop) grid samples of each phase of the template."""
        return phase_spans(self.phase_starts_s)

    def to_json_dict(self) -> dict[str, Any]:
        return {"label": self.label, "channels": list(self.channels),
                "median_deg": _rounded(self.median_deg), "spread_deg": _rounded(self.spread_deg),
                "n_experts": self.n_experts.astype(int).tolist(),
                "offset_spread_deg": _rounded(self.offset_spread_deg[None])[0],
                "phase_starts_s": self.phase_starts_s, "sources": list(self.sources),
                "view": self.view, "key_ranges": self.key_ranges, "cell_scale": self.cell_scale,
                "angle_source": self.angle_source}

    @classmethod
    def from_json_dict(cls, data: dict[str, Any]) -> "ClassReference":
        shape = (len(GRID_S), len(CHANNELS))
        arrays = {}
        for name in ("median_deg", "spread_deg", "n_experts"):
            values = np.array([[np.nan if v is None else v for v in row] for row in data[name]],
                              dtype=float)
            if values.shape != shape:
                raise ValueError(f"{name} of {data['label']!r} has shape {values.shape}, "
                                 f"expected {shape}")
            arrays[name] = values
        if tuple(data["channels"]) != CHANNELS:
            raise ValueError("channels differ from this version's")
        if not (np.nan_to_num(arrays["spread_deg"], nan=1.0) > 0).all():
            raise ValueError(f"spread of {data['label']!r} must be positive")
        offset = np.array(data["offset_spread_deg"], dtype=float)
        if offset.shape != (len(CHANNELS),) or not (offset > 0).all():
            raise ValueError(f"offset_spread_deg of {data['label']!r} must be {len(CHANNELS)} "
                             f"positive numbers")
        starts = {str(k): float(v) for k, v in data["phase_starts_s"].items()}
        return cls(str(data["label"]), arrays["median_deg"], arrays["spread_deg"],
                   arrays["n_experts"].astype(int), starts, offset, tuple(data.get("sources", ())),
                   view=str(data.get("view", "")),
                   key_ranges={str(k): {str(m): [float(v) for v in r] for m, r in metrics.items()}
                               for k, metrics in (data.get("key_ranges") or {}).items()},
                   cell_scale={str(k): float(v)
                               for k, v in (data.get("cell_scale") or {}).items()},
                   angle_source=_angle_source(data.get("angle_source", "image")))


@dataclass(frozen=True)
class ReferenceLibrary:
    """Class references of the 2D angles (pooled over camera views), per-view ones where a
    class has enough experts of that view, references of the 3D angles where the experts had
    world landmarks, and the card saying how they were made."""

    references: dict[str, ClassReference]
    card: dict[str, Any] = field(default_factory=dict)
    views: dict[str, dict[str, ClassReference]] = field(default_factory=dict)  # class -> view
    world: dict[str, ClassReference] = field(default_factory=dict)  # 3D angles, per class

    @property
    def classes(self) -> list[str]:
        return sorted(self.references)

    def get(self, label: str) -> ClassReference | None:
        return self.references.get(label)

    def angle_source(self, label: str, has_world: bool) -> str:
        """`world` for a stroke with 3D landmarks whose class has a 3D reference, else `image`."""
        return "world" if has_world and label in self.world else "image"

    def for_view(self, label: str, view: str, angle_source: str = "image"
                 ) -> tuple[ClassReference | None, str]:
        """The reference of `label` for angles of `angle_source`: the 3D one (every view
        pooled), or the 2D one filmed from `view` if the library has one, else the pooled 2D
        one; and why, in words."""
        if angle_source == "world" and label in self.world:
            return self.world[label], ("3D angles, pooled over every view (the body's own "
                                       "planes do not depend on where the camera stood)")
        same_view = self.views.get(label, {}).get(view)
        if same_view is not None:
            return same_view, f"{view} view ({len(same_view.sources)} experts of that view)"
        why = ("pooled over every view" + (" (the view is unknown)" if view not in VIEWS else
                                            "" if not self.views else
                                            f" (too few experts filmed from the {view} view)"))
        return self.references.get(label), why

    def save(self, path: str | Path) -> Path:
        data = {"format": LIBRARY_FORMAT, "grid": {"rate_hz": RATE_HZ, "before_s": BEFORE_S,
                                                    "after_s": AFTER_S},
                "card": self.card,
                "references": {k: r.to_json_dict() for k, r in sorted(self.references.items())},
                "views": {k: {v: r.to_json_dict() for v, r in sorted(views.items())}
                          for k, views in sorted(self.views.items())},
                "world": {k: r.to_json_dict() for k, r in sorted(self.world.items())}}
        write_atomic(path, json.dumps(data, separators=(",", ":")))
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> "ReferenceLibrary":
        """Read a library file; InputError naming the file for any problem."""
        path = Path(path)
        if not path.is_file():
            raise InputError(path, "reference library not found")
        try:
            data = json.loads(path.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise InputError(path, f"not a reference library (not valid JSON: {error})") from None
        if not isinstance(data, dict) or data.get("format") != LIBRARY_FORMAT:
            found = data.get("format") if isinstance(data, dict) else None
            raise InputError(path, f"not a reference library of this version (format {found!r}, "
                                   f"expected {LIBRARY_FORMAT!r}): rebuild it with "
                                   f"`tennis-coach reference build`")
        grid = data.get("grid", {})
        if (grid.get("rate_hz"), grid.get("before_s"), grid.get("after_s")) != (
                RATE_HZ, BEFORE_S, AFTER_S):
            raise InputError(path, f"reference grid {grid} differs from this version's: rebuild it")
        try:
            references = {str(k): ClassReference.from_json_dict(v)
                          for k, v in data["references"].items()}
            views = {str(k): {str(v): ClassReference.from_json_dict(r) for v, r in by_view.items()}
                     for k, by_view in (data.get("views") or {}).items()}
            world = {str(k): replace(ClassReference.from_json_dict(v), angle_source="world")
                     for k, v in (data.get("world") or {}).items()}
        except (KeyError, TypeError, ValueError, AttributeError) as error:
            raise InputError(path, f"malformed reference library ({error})") from None
        if not references:
            raise InputError(path, "the reference library holds no stroke class")
        return cls(references, dict(data.get("card") or {}), views, world)


def _angle_source(name: Any) -> str:
    if name not in SOURCES:
        raise ValueError(f"angle_source {name!r} is not one of {', '.join(SOURCES)}")
    return str(name)


def default_library_path() -> Path:
    """The shipped library (package data `tennis_coach.references`)."""
    from tennis_coach.references import shipped_path

    return shipped_path()


def load_library(path: str | Path | None = None) -> ReferenceLibrary:
    return ReferenceLibrary.load(default_library_path() if path is None else path)


# ----- building --------------------------------------------------------------------------------
def build_class_reference(label: str, windows: list[StrokeWindow]) -> ClassReference:
    """The template of one class from its experts' windows (see the module docstring), with
    its key-position ranges and its cell scales (each expert against the others' template)."""
    reference = _template(label, windows)
    return replace(reference, key_ranges=expert_ranges(windows, GRID_S),
                   cell_scale=leave_one_out_scales(label, windows))


def _template(label: str, windows: list[StrokeWindow]) -> ClassReference:
    """Median template, spreads and phase starts of experts' windows (DTW-refined)."""
    stack = np.stack([w.angle_deg for w in windows])  # (K, N, C)
    template = _nanmedian(stack)
    scale = _channel_scale(stack)
    mappings = [np.arange(len(GRID_S), dtype=float)] * len(windows)
    for _ in range(REFINE_PASSES):
        mappings = [align(template, w.angle_deg, scale) for w in windows]
        stack = np.stack([warp(w.angle_deg, m) for w, m in zip(windows, mappings)])
        template = _nanmedian(stack)
    count = np.isfinite(stack).sum(axis=0)
    spread, offset_spread = spreads(stack - template)
    known = count >= min(MIN_EXPERTS, len(windows))
    template = np.where(known, template, np.nan)
    spread = np.where(known, spread, np.nan)
    starts = {}
    for phase in PHASES:
        times = [w.phase_starts_s[phase] for w in windows if phase in w.phase_starts_s]
        mapped = [_template_time(m, s) for m, s in zip(mappings, times)]
        if mapped:
            starts[phase] = round(float(np.median(mapped)), 4)
    return ClassReference(label, template, spread, count, starts, offset_spread,
                          tuple(w.source for w in windows))


def leave_one_out_scales(label: str, windows: list[StrokeWindow]) -> dict[str, float]:
    """The scale of every cell (`cells.cell_scales`): each expert's raw cells against the
    template of the others, as an unseen professional's would be (an expert scored against a
    template he helped make looks closer to it than a new one does)."""
    if len(windows) <= MIN_EXPERTS:
        return {}
    experts = []
    for k, window in enumerate(windows):
        others = _template(label, windows[:k] + windows[k + 1:])
        mapping = align(others.median_deg, window.angle_deg, others.alignment_scale_deg())
        spans = others.phase_index()
        dev = warp(window.angle_deg, mapping) - others.median_deg
        offset = _nanmedian(dev)
        experts.append(raw_cells(dev - offset, others.spread_deg, offset,
                                 others.offset_spread_deg, spans,
                                 duration_ratios(mapping, spans)))
    return cell_scales(experts, windows[0].angle_source)


def spreads(deviations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Local (N, C) and whole-stroke offset (C,) spreads of experts' (K, N, C) deviations.

    Each expert's offset is the median of his deviation over the stroke; the local deviation
    is what is left. Both spreads are 1.4826 x the median absolute deviation across experts, at
    least `SPREAD_FLOOR_DEG`; the local one is lightly smoothed over time.
    """
    offsets = _nanmedian(np.swapaxes(deviations, 0, 1))  # (K, C)
    offset_spread = 1.4826 * _nanmedian(np.abs(offsets - _nanmedian(offsets)))
    offset_spread = np.maximum(np.nan_to_num(offset_spread, nan=SPREAD_FLOOR_DEG),
                               SPREAD_FLOOR_DEG)
    local = deviations - np.nan_to_num(offsets)[:, None, :]
    spread = 1.4826 * _nanmedian(np.abs(local - _nanmedian(local)))
    spread = gaussian_filter1d(np.nan_to_num(spread, nan=SPREAD_FLOOR_DEG), 1.0, axis=0,
                               mode="nearest")
    return np.maximum(spread, SPREAD_FLOOR_DEG), offset_spread


def build_library(windows: dict[str, list[StrokeWindow]], card: dict[str, Any] | None = None,
                  min_view_experts: int = 0,
                  world_windows: dict[str, list[StrokeWindow]] | None = None
                  ) -> ReferenceLibrary:
    """A library from expert windows of the 2D angles grouped by class (a class needs
    `MIN_EXPERTS` strokes); with `world_windows`, the 3D references of the classes with that
    many; with `min_view_experts` (at least `MIN_VIEW_EXPERTS`), also a 2D reference per
    (class, view) that has that many strokes."""
    if min_view_experts and min_view_experts < MIN_VIEW_EXPERTS:
        raise ValueError(f"min_view_experts must be 0 or at least {MIN_VIEW_EXPERTS}")
    references = _references(windows)
    world = {label: replace(reference, angle_source="world")
             for label, reference in _references(world_windows or {}).items()}
    views: dict[str, dict[str, ClassReference]] = {}
    for label in references if min_view_experts else ():
        for view in VIEWS:
            seen = [w for w in windows[label] if w.view == view]
            if len(seen) >= min_view_experts:
                views.setdefault(label, {})[view] = replace(
                    build_class_reference(label, seen), view=view)
    return ReferenceLibrary(references, card or {}, views, world)


def _references(windows: dict[str, list[StrokeWindow]]) -> dict[str, ClassReference]:
    return {label: build_class_reference(label, items)
            for label, items in sorted(windows.items()) if len(items) >= MIN_EXPERTS}


# ----- internals ---------------------------------------------------------------------------------
def _template_time(mapping: np.ndarray, series_time_s: float) -> float:
    """Time from contact on the template's axis of a series time (s from contact)."""
    sample = CONTACT_INDEX + series_time_s * RATE_HZ
    return (float(np.interp(sample, mapping, np.arange(len(mapping)))) - CONTACT_INDEX) / RATE_HZ


def _channel_scale(stack: np.ndarray) -> np.ndarray:
    """(C,) typical spread of each channel across strokes, for weighting channels in DTW."""
    spread = 1.4826 * _nanmedian(np.abs(stack - _nanmedian(stack)))
    typical = np.array([np.nanmedian(col) if np.isfinite(col).any() else SPREAD_FLOOR_DEG
                        for col in spread.T])
    return np.maximum(np.nan_to_num(typical, nan=SPREAD_FLOOR_DEG), SPREAD_FLOOR_DEG)


def _nanmedian(stack: np.ndarray) -> np.ndarray:
    """Median over the first axis ignoring NaN; NaN, without a warning, where all are NaN."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "All-NaN slice", RuntimeWarning)
        return np.nanmedian(stack, axis=0)


def _rounded(values: np.ndarray) -> list[list[float | None]]:
    return [[None if not np.isfinite(v) else round(float(v), 3) for v in row] for row in values]
