"""Sliding-mode tracking control on the nominal model plus the observer estimate (eqs. 25-31).

    e = th_d - th,   s = e' + K e                                           (eq. 25)
    T = H-bar (th_d'' + K e') + C-bar (th_d' + K e) + G-bar - d-hat + Gamma sw(s)   (eq. 29)
    gamma_i = sum_j |dH|max_ij |th_d'' + K e'|_j + sum_j |dC|max_ij |th_d' + K e|_j
              + |dd|max_i + |dG|max_i                                       (eq. 31)

sw(s) is sgn(s) (the paper) or the boundary-layer saturation sat(s / phi), which trades a tracking
error of order phi / K for no chattering. Eq. 31 is read with e' where the paper prints e in the
inertia term (eq. 29 and eq. 30's derivation use K e'); dH, dC, dG are actual minus nominal, their
bounds hold for every posture (|cos|, |sin| <= 1), and the Coriolis bound uses the measured speed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tennis_coach.control.dynamics import ModelTerms, TwoLinkParams, joint_column

SWITCHING_LAWS = ("sign", "saturation")


@dataclass(frozen=True, eq=False)
class MismatchBounds:
    """Bounds over all postures on |H - H-bar|, |C - C-bar| per unit speed, |G - G-bar| (eq. 31)."""

    inertia_kgm2: tuple[np.ndarray, np.ndarray, np.ndarray]  # max |dH11|, |dH12|, |dH22|
    coriolis_kgm2: np.ndarray  # |dPhi3|: |dC_ij| <= |dPhi3| x (the speed in C_ij)
    gravity_nm: np.ndarray  # max |dG|, joint-first (2, 1) or (2, batch)

    @classmethod
    def between(cls, actual: TwoLinkParams, nominal: TwoLinkParams) -> MismatchBounds:
        d1, d2, d3, d4 = (np.abs(np.asarray(getattr(actual, name)) - getattr(nominal, name))
                          for name in ("phi1_kgm2", "phi2_kgm2", "phi3_kgm2", "phi4_kgm"))
        distal = actual.gravity_mps2 * np.abs(actual.distal_moment_kgm - nominal.distal_moment_kgm)
        gravity = np.array((actual.gravity_mps2 * d4 + distal, distal)).reshape(2, -1)
        return cls(inertia_kgm2=(d1 + 2.0 * d3, d2 + d3, d2), coriolis_kgm2=d3, gravity_nm=gravity)


@dataclass(frozen=True, eq=False)
class SlidingModeController:
    """Sliding surface gain K (eq. 25, 1/s), switching law and gain Gamma (eqs. 29, 31).

    Vectors are joint-first, shape (2, batch), as in `ModelTerms`.
    """

    surface_gain_per_s: tuple[float, float] = (200.0, 30.0)
    switching: str = "saturation"
    boundary_layer_rad_s: float = 0.02  # phi of sat(s / phi)
    switching_gain_nm: tuple[float, float] | None = None  # None: Gamma from eq. 31
    disturbance_bound_nm: tuple[float, float] = (2.0, 2.0)  # |dd|max = |d_l - d-hat|max in eq. 31
    _gain: np.ndarray = field(init=False, repr=False)
    _disturbance_bound: np.ndarray = field(init=False, repr=False)
    _fixed_gamma: np.ndarray | None = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.switching not in SWITCHING_LAWS:
            raise ValueError(f"switching must be one of {SWITCHING_LAWS}, not {self.switching!r}")
        if not np.all(np.asarray(self.surface_gain_per_s) > 0):
            raise ValueError("surface_gain_per_s must be positive")
        if not self.boundary_layer_rad_s > 0:
            raise ValueError("boundary_layer_rad_s must be positive")
        fixed = self.switching_gain_nm
        if not np.all(np.asarray(self.disturbance_bound_nm) >= 0) or (
                fixed is not None and not np.all(np.asarray(fixed) >= 0)):
            raise ValueError("switching gain and disturbance bound must be non-negative")
        object.__setattr__(self, "_gain", joint_column(self.surface_gain_per_s))
        object.__setattr__(self, "_disturbance_bound", joint_column(self.disturbance_bound_nm))
        object.__setattr__(self, "_fixed_gamma", None if fixed is None else joint_column(fixed))

    def switch(self, sliding_rad_s: np.ndarray) -> np.ndarray:
        """sgn(s), or sat(s / phi) with the boundary layer."""
        if self.switching == "sign":
            return np.sign(sliding_rad_s)
        return np.clip(sliding_rad_s / self.boundary_layer_rad_s, -1.0, 1.0)

    def switching_gain(self, mismatch: MismatchBounds, velocity_rad_s: np.ndarray,
                       virtual_velocity_rad_s: np.ndarray, virtual_acceleration_rad_s2: np.ndarray
                       ) -> np.ndarray:
        """Gamma (eq. 31) for th_d' + K e (virtual velocity) and th_d'' + K e' (acceleration)."""
        if self._fixed_gamma is not None:
            return self._fixed_gamma
        a1, a2 = np.abs(virtual_acceleration_rad_s2)
        v1, v2 = np.abs(virtual_velocity_rad_s)
        w1, w2 = velocity_rad_s
        dh11, dh12, dh22 = mismatch.inertia_kgm2
        dc_v1 = mismatch.coriolis_kgm2 * v1
        proximal = (dh11 * a1 + dh12 * a2 + dc_v1 * np.abs(w2)
                    + mismatch.coriolis_kgm2 * np.abs(w1 + w2) * v2)
        distal = dh12 * a1 + dh22 * a2 + dc_v1 * np.abs(w1)
        return np.array((proximal, distal)) + (mismatch.gravity_nm + self._disturbance_bound)

    def torque(self, nominal: ModelTerms, angle_rad: np.ndarray, velocity_rad_s: np.ndarray,
               desired: tuple[np.ndarray, np.ndarray, np.ndarray], estimate_nm: np.ndarray,
               mismatch: MismatchBounds) -> tuple[np.ndarray, np.ndarray]:
        """Control torque of eq. 29 and the sliding variable s, for desired (angle, vel., acc.)."""
        desired_angle, desired_velocity, desired_acceleration = desired
        error_rate = desired_velocity - velocity_rad_s
        gain_error = self._gain * (desired_angle - angle_rad)
        sliding = error_rate + gain_error
        virtual_velocity = desired_velocity + gain_error
        virtual_acceleration = desired_acceleration + self._gain * error_rate
        gamma = self.switching_gain(mismatch, velocity_rad_s, virtual_velocity,
                                    virtual_acceleration)
        torque = (nominal.inertia_times(virtual_acceleration)
                  + nominal.coriolis_times(velocity_rad_s, virtual_velocity)
                  + nominal.gravity_nm - estimate_nm + gamma * self.switch(sliding))
        return torque, sliding
