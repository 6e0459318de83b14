"""The `[correction]` section of the config: the tracking model's mode, body, admittance, coupling.

Kept apart from `target.py` (which imports the compiled tracking model) so that reading the
options is cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tennis_coach.errors import InputError

MODES = ("passive", "active")


@dataclass(frozen=True)
class CorrectionConfig:
    """The `[correction]` section of the TOML config: mode, body, admittance and coupling."""

    mode: str = "passive"
    body_mass_kg: float = 70.0
    body_height_m: float = 1.75
    passive_inertia_kgm2: float = 1.0
    passive_damping_nms_per_rad: float = 140.0
    passive_stiffness_nm_per_rad: float = 5000.0
    active_inertia_kgm2: float = 1.0
    active_damping_nms_per_rad: float = 16.0
    active_stiffness_nm_per_rad: float = 20.0
    torque_gain: float = 1.0
    coupling_stiffness_nm_per_rad: float = 50.0
    coupling_damping_nms_per_rad: float = 1.0

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise InputError(None, f"mode must be passive or active, got {self.mode!r}")
        for name in ("body_mass_kg", "body_height_m", "passive_inertia_kgm2",
                     "passive_stiffness_nm_per_rad", "active_inertia_kgm2",
                     "active_stiffness_nm_per_rad"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise InputError(None, f"{name} must be a positive number, got {value}")
        if not 20 <= self.body_mass_kg <= 250 or not 1.0 <= self.body_height_m <= 2.5:
            raise InputError(None, "body_mass_kg must be within 20-250 and body_height_m "
                                   "within 1.0-2.5")
        for name in ("passive_damping_nms_per_rad", "active_damping_nms_per_rad", "torque_gain",
                     "coupling_stiffness_nm_per_rad", "coupling_damping_nms_per_rad"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise InputError(None, f"{name} must be a non-negative number, got {value}")

    def admittance(self, mode: str) -> tuple[float, float, float]:
        """(M, B, K) of a mode."""
        return tuple(getattr(self, f"{mode}_{name}") for name in (
            "inertia_kgm2", "damping_nms_per_rad", "stiffness_nm_per_rad"))


def load_correction_config(path: Path | None = None, **changes: Any) -> CorrectionConfig:
    """Packaged `[correction]` defaults, then the TOML file, then the given non-None options."""
    from tennis_coach.config import build, load_toml, override

    try:
        config = build(CorrectionConfig, load_toml(path)["correction"])
    except InputError as error:
        raise InputError(path, f"[correction] {error.problem}") from None
    return override(config, **changes)
