"""Small inline SVG charts for the pages (no JavaScript, no plotting library): lines over x,
with an optional band; every label escaped."""

from __future__ import annotations

from html import escape

from markupsafe import Markup

COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2",
           "#17becf")
BAND = "#bbbbbb"


def line_chart(series: dict[str, list[tuple[float, float | None]]], *, title: str = "",
               x_labels: list[str] | None = None, y_range: tuple[float, float] | None = None,
               band: tuple[list[float], list[float | None], list[float | None]] | None = None,
               width: int = 420, height: int = 180, colours: tuple[str, ...] = COLOURS
               ) -> Markup:
    """Lines (name -> [(x, y or None)]) over a shared x, with a legend; `band` is (x, low,
    high) drawn grey behind; `x_labels` names the integer x positions 0, 1, ..."""
    points = [(x, y) for line in series.values() for x, y in line if y is not None]
    if band is not None:
        points += [(x, y) for x, lo, hi in zip(*band) for y in (lo, hi) if y is not None]
    if not points:
        return Markup(f'<p class="muted">{escape(title)}: no value yet</p>')
    xs = [x for x, _ in points]
    low, high = y_range or (min(y for _, y in points), max(y for _, y in points))
    box = _Box(min(xs), max(xs), low, high, width, height)
    parts = [f'<svg class="chart" viewBox="0 0 {width} {height}" width="{width}" '
             f'height="{height}" role="img" aria-label="{escape(title)}">',
             f'<text x="4" y="12" class="title">{escape(title)}</text>', box.axes(x_labels)]
    if band is not None:
        parts.append(box.band(*band))
    for k, (name, line) in enumerate(series.items()):
        colour = colours[k % len(colours)]
        parts.append(box.polyline(line, colour))
        parts.append(f'<text x="{width - 120}" y="{14 + 12 * k}" fill="{colour}" '
                     f'class="legend">{escape(name)}</text>')
    parts.append("</svg>")
    return Markup("".join(parts))


class _Box:
    """Data to pixel coordinates inside the chart's margins."""

    LEFT, RIGHT, TOP, BOTTOM = 34, 126, 18, 22

    def __init__(self, x0: float, x1: float, y0: float, y1: float, width: int, height: int):
        self.x0, self.x1 = x0, x1 if x1 > x0 else x0 + 1
        self.y0, self.y1 = y0, y1 if y1 > y0 else y0 + 1
        self.width, self.height = width, height

    def px(self, x: float, y: float) -> tuple[float, float]:
        inner_w = self.width - self.LEFT - self.RIGHT
        inner_h = self.height - self.TOP - self.BOTTOM
        return (self.LEFT + (x - self.x0) / (self.x1 - self.x0) * inner_w,
                self.height - self.BOTTOM - (y - self.y0) / (self.y1 - self.y0) * inner_h)

    def axes(self, x_labels: list[str] | None) -> str:
        (ax, ay), (bx, by) = self.px(self.x0, self.y0), self.px(self.x1, self.y1)
        out = [f'<path d="M{ax:.1f},{by:.1f} V{ay:.1f} H{bx:.1f}" class="axis"/>',
               f'<text x="2" y="{ay:.1f}" class="tick">{self.y0:.0f}</text>',
               f'<text x="2" y="{by + 8:.1f}" class="tick">{self.y1:.0f}</text>']
        for k, label in enumerate(x_labels or []):
            x, _ = self.px(k, self.y0)
            out.append(f'<text x="{x:.1f}" y="{self.height - 6}" class="tick" '
                       f'text-anchor="middle">{escape(label[:14])}</text>')
        return "".join(out)

    def polyline(self, line: list[tuple[float, float | None]], colour: str) -> str:
        runs, run = [], []
        for x, y in line:  # a gap (None) breaks the line
            if y is None:
                runs, run = runs + [run], []
            else:
                run.append(self.px(x, y))
        out = []
        for run in runs + [run]:
            if len(run) == 1:
                out.append(f'<circle cx="{run[0][0]:.1f}" cy="{run[0][1]:.1f}" r="3" '
                           f'fill="{colour}"/>')
            elif run:
                pts = " ".join(f"{x:.1f},{y:.1f}" for x, y in run)
                out.append(f'<polyline points="{pts}" fill="none" stroke="{colour}" '
                           f'stroke-width="1.8"/>')
        return "".join(out)

    def band(self, xs: list[float], low: list[float | None], high: list[float | None]) -> str:
        keep = [(x, lo, hi) for x, lo, hi in zip(xs, low, high) if lo is not None
                and hi is not None]
        if len(keep) < 2:
            return ""
        top = [self.px(x, hi) for x, _, hi in keep]
        bottom = [self.px(x, lo) for x, lo, _ in reversed(keep)]
        pts = " ".join(f"{x:.1f},{y:.1f}" for x, y in top + bottom)
        return f'<polygon points="{pts}" fill="{BAND}" opacity="0.5"/>'
