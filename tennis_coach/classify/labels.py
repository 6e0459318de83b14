"""Label files of the learned helpers (hand model, contact model): a CSV naming clips or keypoint
files, one labelled value each, and an optional group kept on one side of every CV fold."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tennis_coach.errors import InputError


@dataclass(frozen=True)
class LabelledFiles:
    """Files with their labelled value and group."""

    paths: list[Path]
    values: np.ndarray
    groups: np.ndarray
    source: Path


def read_labelled_files(csv_path: str | Path, column: str, parse: Callable[[str], Any],
                        must_be: str, root: str | Path | None = None) -> LabelledFiles:
    """A CSV with columns `file` and `column` (optional `group`; default: each file its own).

    Files are relative to `root` (default: the CSV's folder); `parse` turns a cell into its
    value, or None when it is not `must_be`. InputError naming the line of the first problem.
    """
    csv_path = Path(csv_path)
    if not csv_path.is_file():
        raise InputError(csv_path, "label file not found")
    try:
        table = pd.read_csv(csv_path, dtype=str, keep_default_na=False)
    except (ValueError, UnicodeDecodeError) as error:
        raise InputError(csv_path, f"not a readable CSV ({error})") from None
    missing = [c for c in ("file", column) if c not in table.columns]
    if missing:
        raise InputError(csv_path, f"missing column(s) {', '.join(missing)} (need file, "
                                   f"{column}; optional group)")
    if table.empty:
        raise InputError(csv_path, "no rows")
    base = Path(root) if root is not None else csv_path.parent
    paths, values = [], []
    for line, row in enumerate(table.to_dict("records"), start=2):
        value = parse(row[column])
        if value is None:
            raise InputError(csv_path, f"line {line}: {column} must be {must_be}, got "
                                       f"{row[column]!r}")
        path = base / row["file"]
        if not path.is_file():
            raise InputError(csv_path, f"line {line}: {path} not found")
        paths.append(path)
        values.append(value)
    groups = table["group"] if "group" in table.columns else table["file"]
    return LabelledFiles(paths, np.array(values), groups.to_numpy(), csv_path)
