"""Admittance: the interaction torque corrects the reference trajectory (eqs. 50-55).

    M dth'' + B dth' + K dth = alpha T_int,   th_d = th_r + dth             (eq. 54)
    T_int = K_he (th_h - th_e) + B_he (th_h' - th_e')                       (eq. 55)

M, B, K, alpha, K_he and B_he are diagonal (one value per joint; the paper allows full 2 x 2
K_he, B_he but uses the knee alone). Under a constant T_int the correction settles at
alpha T_int / K; when th_e follows th_d it settles at alpha K_he / (K + alpha K_he) of the human's
offset th_h - th_r. Presets: `PASSIVE` is stiff (the chain is led along th_r, it yields about 1 %
of the offset to a 50 N m/rad coupling), `ACTIVE` is compliant (it yields about 70 %); both are
close to critically damped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tennis_coach.control.dynamics import joint_column


@dataclass(frozen=True, eq=False)
class Admittance:
    """Per-joint inertia M, damping B, stiffness K and torque gain alpha of eq. 54.

    Each field is (2,) or, for one set per trajectory, (batch, 2); methods take joint-first
    arrays (2, batch).
    """

    inertia_kgm2: tuple[float, float] = (1.0, 1.0)
    damping_nms_per_rad: tuple[float, float] = (20.0, 20.0)
    stiffness_nm_per_rad: tuple[float, float] = (100.0, 100.0)
    torque_gain: tuple[float, float] = (1.0, 1.0)
    _columns: tuple[np.ndarray, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("inertia_kgm2", "stiffness_nm_per_rad"):
            if not np.all(np.asarray(getattr(self, name)) > 0):
                raise ValueError(f"admittance {name} must be positive")
        if not np.all(np.asarray(self.damping_nms_per_rad) >= 0):
            raise ValueError("admittance damping_nms_per_rad must be non-negative")
        object.__setattr__(self, "_columns", tuple(joint_column(v) for v in (
            self.inertia_kgm2, self.damping_nms_per_rad, self.stiffness_nm_per_rad,
            self.torque_gain)))

    def acceleration(self, correction_rad: np.ndarray, correction_rate_rad_s: np.ndarray,
                     interaction_torque_nm: np.ndarray) -> np.ndarray:
        """dth'' = (alpha T_int - B dth' - K dth) / M."""
        inertia, damping, stiffness, gain = self._columns
        return (gain * interaction_torque_nm - damping * correction_rate_rad_s
                - stiffness * correction_rad) / inertia

    def steady_state_correction(self, interaction_torque_nm: np.ndarray) -> np.ndarray:
        """alpha T_int / K for joint-last torques (..., 2): where a constant T_int settles."""
        return (np.asarray(self.torque_gain) * np.asarray(interaction_torque_nm)
                / np.asarray(self.stiffness_nm_per_rad))


@dataclass(frozen=True, eq=False)
class HumanCoupling:
    """The strap between human and chain as a spring-damper, K_he and B_he of eq. 55."""

    stiffness_nm_per_rad: tuple[float, float] = (50.0, 50.0)
    damping_nms_per_rad: tuple[float, float] = (1.0, 1.0)
    _columns: tuple[np.ndarray, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if np.any(np.asarray(self.stiffness_nm_per_rad) < 0) or np.any(
                np.asarray(self.damping_nms_per_rad) < 0):
            raise ValueError("coupling stiffness and damping must be non-negative")
        object.__setattr__(self, "_columns", (joint_column(self.stiffness_nm_per_rad),
                                              joint_column(self.damping_nms_per_rad)))

    def torque(self, human_angle_rad: np.ndarray, human_velocity_rad_s: np.ndarray,
               angle_rad: np.ndarray, velocity_rad_s: np.ndarray) -> np.ndarray:
        """T_int = K_he (th_h - th_e) + B_he (th_h' - th_e'), joint-first arrays."""
        stiffness, damping = self._columns
        return stiffness * (human_angle_rad - angle_rad) + damping * (
            human_velocity_rad_s - velocity_rad_s)


PASSIVE = Admittance(inertia_kgm2=(1.0, 1.0), damping_nms_per_rad=(140.0, 140.0),
                     stiffness_nm_per_rad=(5000.0, 5000.0))
ACTIVE = Admittance(inertia_kgm2=(1.0, 1.0), damping_nms_per_rad=(16.0, 16.0),
                    stiffness_nm_per_rad=(20.0, 20.0))


def response_times(time_s: np.ndarray, correction_rad: np.ndarray, onset_s: float,
                   fractions: tuple[float, ...] = (0.1, 0.9)) -> tuple[float, ...]:
    """Seconds after `onset_s` until |correction| first reaches each fraction of its final value."""
    magnitude = np.abs(correction_rad)
    final = magnitude[-1]
    return tuple(float(time_s[np.argmax(magnitude >= f * final)] - onset_s) for f in fractions)
