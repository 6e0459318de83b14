"""Model cards of the stroke classifier written out (the card itself is `training.model_card`:
what was trained on what, how, its cross-validated scores and environment), as `<model>.card.json`, `<model>.card.md` and `<model>.confusion.png`."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tennis_coach.files import write_atomic


def write_model_card(model_path: Path, card: dict[str, Any], confusion: pd.DataFrame) -> None:
    """`<model>.card.json`, `<model>.card.md` and `<model>.confusion.png` next to the model."""
    stem = model_path.with_suffix("")
    png = stem.with_name(f"{stem.name}.confusion.png")
    write_atomic(png, confusion_png(confusion, f"{card['data']['folder']}: grouped CV"))
    write_atomic(stem.with_name(f"{stem.name}.card.json"), json.dumps(card, indent=2))
    write_atomic(stem.with_name(f"{stem.name}.card.md"), card_markdown(card, confusion, png.name))


def confusion_png(confusion: pd.DataFrame, title: str) -> bytes:
    """The confusion matrix as a PNG image."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 5))
    ax.imshow(confusion.to_numpy(), cmap="Blues")
    ax.set_xticks(range(len(confusion.columns)), confusion.columns, rotation=45, ha="right")
    ax.set_yticks(range(len(confusion.index)), confusion.index)
    for (i, j), count in np.ndenumerate(confusion.to_numpy()):
        ax.text(j, i, str(count), ha="center", va="center")
    ax.set(xlabel="predicted", ylabel="true", title=title)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    plt.close(fig)
    return buffer.getvalue()


def card_markdown(card: dict[str, Any], confusion: pd.DataFrame, png_name: str) -> str:
    cv, fit = card["cv"], card["final_fit"]
    family = ("" if cv["family_accuracy"] is None else
              f"- accuracy with classes merged into 5 families (forehand, backhand incl. slice, "
              f"volley, serve, smash): **{cv['family_accuracy']:.3f}**\n")
    recall = "\n".join(f"| {name} | {value:.2f} |" for name, value in cv["recall"].items())
    libraries = ", ".join(f"{k} {v}" for k, v in card["environment"]["libraries"].items())
    skipped = "".join(f"\n- left out, {problem}: `{path}`"
                      for path, problem in card["data"].get("skipped", {}).items())
    shots = card["data"].get("extra_shots")
    if shots:
        skipped += (f"\n- added to every training set (never to a test fold): {shots['n_shots']} "
                    f"match shots of `{shots['folder']}` ({shots['counts']}; matches "
                    f"{', '.join(shots['matches'])})")
    return f"""# Stroke classifier model card

{card['model']}

## Training
- command: `{card['command']}`
- pose: {card['pose']}
- features: {card['features']}
- data: `{card['data']['folder']}`, {card['data']['n_clips']} clips, classes and counts: \
{card['data']['counts']}{skipped}
- split: {card['split']}
- final model: C = {fit['best_params']['C']:.4g}, gamma = {fit['best_params']['gamma']:.4g} \
(CV accuracy there {fit['cv_accuracy_at_best']:.3f}, {fit['n_cost_evaluations']} cost \
evaluations, {fit['fit_seconds']:.1f} s)

## Cross-validated scores (out-of-fold predictions)
- accuracy: **{cv['accuracy']:.3f}** (per fold: \
{', '.join(f'{v:.3f}' for v in cv['fold_accuracy'].values())})
{family}
| class | recall |
|---|---|
{recall}

Confusion matrix (rows true, columns predicted):

{markdown_table(confusion)}

![confusion matrix]({png_name})

## Environment
Python {card['environment']['python']}; {libraries}. Created {card['created']}.
"""


def markdown_table(table: pd.DataFrame) -> str:
    """A DataFrame as a markdown table, its index as the first column."""
    corner = f"{table.index.name or ''} \\ {table.columns.name or ''}"
    header = [corner] + list(map(str, table.columns))
    rows = [[str(i)] + [str(v) for v in row] for i, row in zip(table.index, table.to_numpy())]
    lines = [header, ["---"] * len(header)] + rows
    return "\n".join("| " + " | ".join(line) + " |" for line in lines)
