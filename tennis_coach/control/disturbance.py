"""Disturbance torques d acting on the chain (eq. 24).

A disturbance is any callable `(time_s, angle_rad, velocity_rad_s) -> torque_nm` on joint-last
arrays of shape (batch, 2); the result broadcasts to (batch, 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

Disturbance = Callable[[float, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class CoulombViscousFriction:
    """d = z sgn(th') + k th' per joint (eq. 49; paper: z = 13, 10 N m and k = 3, 2 N m s/rad)."""

    coulomb_nm: tuple[float, float] = (13.0, 10.0)
    viscous_nms_per_rad: tuple[float, float] = (3.0, 2.0)
    _arrays: tuple[np.ndarray, np.ndarray] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        arrays = (np.asarray(self.coulomb_nm, dtype=float),
                  np.asarray(self.viscous_nms_per_rad, dtype=float))
        if np.any(arrays[0] < 0) or np.any(arrays[1] < 0):
            raise ValueError("friction coefficients must be non-negative")
        object.__setattr__(self, "_arrays", arrays)

    def __call__(self, time_s: float, angle_rad: np.ndarray, velocity_rad_s: np.ndarray
                 ) -> np.ndarray:
        coulomb, viscous = self._arrays
        return coulomb * np.sign(velocity_rad_s) + viscous * velocity_rad_s


@dataclass(frozen=True, eq=False)
class ConstantTorque:
    """A constant disturbance (the case of eq. 11, d' = 0)."""

    torque_nm: tuple[float, float]

    def __call__(self, time_s: float, angle_rad: np.ndarray, velocity_rad_s: np.ndarray
                 ) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.torque_nm, dtype=float), angle_rad.shape)

