"""Nonlinear disturbance observer (eqs. 14-20) with p = c [th1', th1' + th2'] (eq. 33).

    z' = -L z + L (C-bar th' + G-bar - T - p),   d-hat = z + p             (eq. 20)
    L  = c [[1, 0], [1, 1]] H-bar^-1                                        (eqs. 35-36)
       = c A^-1 [[1, -1], [0, 1]],  A = [[Phi1 - Phi2, Phi3 cos th2],
                                         [Phi3 cos th2, Phi2]]              (eqs. 37-40)

The observer is built on the nominal model (H-bar, C-bar, G-bar), the only one a real controller
knows. Relative to it the chain obeys H-bar th'' + C-bar th' + G-bar = T + d_l with the lumped
disturbance d_l = d + (H-bar - H) th'' + (C-bar - C) th' + (G-bar - G), so d-hat tracks d_l, not the
friction d alone: d-hat' = L (d_l - d-hat), and for a constant d_l the error obeys e' = -L e
(eq. 23). The paper also calls A "H-bar" (eqs. 38-45); here H-bar is always the nominal model,
and A is built from it. Stability (eqs. 41-47) needs c > Phi3 max|th2'|, checked after each run.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from tennis_coach.control.dynamics import ModelTerms, Posture, TwoLinkParams


class ObserverConditionWarning(UserWarning):
    """A run broke the observer's stability condition c > Phi3 max|th2'| (eq. 47)."""


@dataclass(frozen=True)
class DisturbanceObserver:
    """Observer gain c of eq. 33 (the paper's 3000); `enabled=False` gives d-hat = 0."""

    gain: float | np.ndarray = 3000.0  # an array (batch,) gives one gain per trajectory
    enabled: bool = True

    def __post_init__(self) -> None:
        if not np.all(np.asarray(self.gain) > 0):
            raise ValueError("observer gain must be positive")

    def auxiliary(self, velocity_rad_s: np.ndarray) -> np.ndarray:
        """p(th') = c [th1', th1' + th2'] (eq. 33), N m; joint-first (2, ...) like all below."""
        return self.gain * np.cumsum(velocity_rad_s, axis=0)

    def estimate(self, state_nm: np.ndarray, velocity_rad_s: np.ndarray) -> np.ndarray:
        """d-hat = z + p (eq. 20)."""
        if not self.enabled:
            return np.zeros_like(state_nm)
        return state_nm + self.auxiliary(velocity_rad_s)

    def state_derivative(self, nominal: ModelTerms, velocity_rad_s: np.ndarray,
                         torque_nm: np.ndarray, estimate_nm: np.ndarray) -> np.ndarray:
        """z' = L (C-bar th' + G-bar - T - d-hat): eq. 20 with z + p = d-hat."""
        if not self.enabled:
            return np.zeros_like(estimate_nm)
        bias_nm = nominal.coriolis_times(velocity_rad_s, velocity_rad_s) + nominal.gravity_nm
        return self._apply_gain(nominal, bias_nm - torque_nm - estimate_nm)

    def gain_matrix(self, nominal: TwoLinkParams, angle_rad: np.ndarray) -> np.ndarray:
        """L(th) = c [[1, 0], [1, 1]] H-bar^-1 (eq. 36) for joint-last angles, shape (..., 2, 2)."""
        angle = np.moveaxis(np.asarray(angle_rad, dtype=float), -1, 0)
        terms = ModelTerms.at(nominal, Posture.of(angle))
        units = np.eye(2).reshape((2, 2) + (1,) * (angle.ndim - 1))
        columns = [np.moveaxis(self._apply_gain(terms, units[j]), 0, -1) for j in range(2)]
        return np.stack(columns, axis=-1)

    def _apply_gain(self, nominal: ModelTerms, vector: np.ndarray) -> np.ndarray:
        """L @ vector = c [[1, 0], [1, 1]] H-bar^-1 vector."""
        return self.gain * np.cumsum(nominal.inertia_solve(vector), axis=0)

    def check_condition(self, nominal: TwoLinkParams, distal_speed_rad_s: float) -> bool:
        """Eq. 47, c > Phi3 max|th2'| with the observer's (nominal) Phi3; warns when it fails."""
        bound = np.abs(nominal.phi3_kgm2) * distal_speed_rad_s
        holds = not self.enabled or bool(np.all(np.asarray(self.gain) > bound))
        if not holds:
            warnings.warn(f"observer gain c = {np.min(self.gain):g} does not exceed Phi3 "
                          f"max|th2'| = {np.max(bound):.3g} (eq. 47): the estimate may not "
                          "converge", ObserverConditionWarning, stacklevel=3)
        return holds

