"""PNG plot of joint angles over time: hitting arm, legs, trunk."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from tennis_coach.files import atomic_path

PANELS = {
    "hitting arm": ("shoulder", "elbow", "wrist"),
    "legs": ("hip", "knee"),
}
TRUNK_COLUMNS = ("trunk_inclination_deg", "shoulder_line_deg", "hip_line_deg")


def plot_angles(angles: pd.DataFrame, handedness: str, path: Path, title: str = "") -> Path:
    """Three panels (hitting arm, both legs, trunk) of angle in deg against time in s."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    other = "left" if handedness == "right" else "right"
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    t = angles["time_s"]
    for joint in PANELS["hitting arm"]:
        axes[0].plot(t, angles[f"{handedness}_{joint}_deg"], label=f"{handedness} {joint}")
    for side, style in ((handedness, "-"), (other, "--")):
        for joint in PANELS["legs"]:
            axes[1].plot(t, angles[f"{side}_{joint}_deg"], style, label=f"{side} {joint}")
    for column in TRUNK_COLUMNS:
        axes[2].plot(t, angles[column], label=column.removesuffix("_deg").replace("_", " "))
    for ax, name in zip(axes, ("hitting arm", "legs", "trunk and turn")):
        ax.set_ylabel(f"{name} (deg)")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=3)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.subplots_adjust(left=0.09, right=0.98, top=0.94, bottom=0.07, hspace=0.12)
    try:
        with atomic_path(path) as tmp:
            # zlib level 1: a third faster than the default, the file about a fifth larger
            fig.savefig(tmp, format="png", dpi=100, pil_kwargs={"compress_level": 1})
    finally:
        plt.close(fig)
    return path
