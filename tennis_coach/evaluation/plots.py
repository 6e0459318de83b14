"""The class's plots as PNG bytes (matplotlib, Agg): score distribution, before vs after per
student, and the most common faults by joint and phase."""

from __future__ import annotations

import io

import numpy as np
import pandas as pd

DPI = 100


def _figure(width_in: float = 6.4, height_in: float = 3.6):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt.subplots(figsize=(width_in, height_in), dpi=DPI)


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buffer, format="png", metadata={"Software": None})
    plt.close(fig)
    return buffer.getvalue()


def score_distribution_png(first: pd.DataFrame) -> bytes:
    """Histogram of Table 1's action-correction scores (0-100)."""
    fig, ax = _figure()
    scores = pd.to_numeric(first["action_correction_score"], errors="coerce").dropna()
    ax.hist(scores, bins=np.arange(0, 105, 5), color="#3b6ea5", edgecolor="white")
    ax.set(xlim=(0, 100), xlabel="action-correction score (last session)",
           ylabel="students", title=f"Score distribution ({len(scores)} students)")
    return _png(fig)


def before_after_png(second: pd.DataFrame) -> bytes:
    """Each student's score before and after, joined by a line (green: improved)."""
    rows = second.dropna(subset=["score_before", "score_after"])
    fig, ax = _figure(6.4, max(2.4, 0.35 * len(rows) + 1.2))
    for y, row in enumerate(rows.itertuples()):
        colour = "#2e8b57" if row.score_after >= row.score_before else "#c0392b"
        ax.plot([row.score_before, row.score_after], [y, y], color=colour, lw=2)
        ax.plot(row.score_before, y, "o", color="#888888")
        ax.plot(row.score_after, y, "o", color=colour)
    ax.set_yticks(range(len(rows)), [str(s) for s in rows.student])
    ax.set(xlim=(0, 100), xlabel="action-correction score (grey: before, colour: after)",
           title="Before vs after per student")
    ax.invert_yaxis()
    return _png(fig)


def faults_png(counts: pd.DataFrame) -> bytes:
    """Heat map of how many strokes got advice per joint (rows) and phase (columns)."""
    fig, ax = _figure(6.4, max(2.4, 0.4 * len(counts) + 1.4))
    if counts.empty:
        ax.text(0.5, 0.5, "no advice in the last sessions", ha="center", va="center")
        ax.set_axis_off()
        return _png(fig)
    image = ax.imshow(counts.to_numpy(), cmap="Oranges", aspect="auto")
    ax.set_xticks(range(counts.shape[1]), [c.replace("_", " ") for c in counts.columns],
                  rotation=30, ha="right")
    ax.set_yticks(range(counts.shape[0]), list(counts.index))
    for (i, j), value in np.ndenumerate(counts.to_numpy()):
        ax.text(j, i, str(value), ha="center", va="center", fontsize=8)
    fig.colorbar(image, ax=ax, label="strokes")
    ax.set_title("Most common faults (advice, last sessions)")
    return _png(fig)
