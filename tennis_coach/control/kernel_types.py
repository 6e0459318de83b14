"""The compiled kernel's data (`kernel.py`): the JIT settings, the state's size and the recorded
signals, the NamedTuples of one trajectory's constants and inputs, and the numba readers of one
trajectory's row from the batch's arrays."""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

# fastmath=False and float64 everywhere: no reassociation, no FMA contraction. error_model
# "numpy": a division by zero gives inf/nan (the divergence check reports it) instead of raising.
JIT = {"cache": True, "fastmath": False, "error_model": "numpy", "nogil": True}

STATE_SIZE = 10
# The recorded signals, in this order along the first axis of `outputs` (SimulationResult's).
SIGNALS = ("reference_rad", "desired_rad", "angle_rad", "velocity_rad_s", "error_rad",
           "sliding_rad_s", "torque_nm", "disturbance_nm", "estimate_nm",
           "lumped_disturbance_nm", "interaction_nm")

Pair = tuple[float, float]  # one value per joint (proximal, distal)


class Chain(NamedTuple):
    """The coefficients of H, C and G of one model (the plant or the nominal model)."""

    phi1: float
    phi2: float
    phi3: float
    gravity_proximal: float  # g Phi4, N m
    gravity_distal: float  # g Phi3 / a_th = g m2 l_c2, N m


class Gains(NamedTuple):
    """The controller's constants (eqs. 25, 31) and the observer gain c (eq. 33)."""

    surface: Pair  # K of s = e' + K e, 1/s
    fixed_switching: Pair  # Gamma, N m, when it is given rather than from eq. 31
    inertia_bound: tuple[float, float, float]  # max |dH11|, |dH12|, |dH22|, kg m^2
    coriolis_bound: float  # |dPhi3|: |dC_ij| <= |dPhi3| x (the speed in C_ij)
    switching_offset: Pair  # max |dG| + |dd|max of eq. 31, N m
    observer: float  # c


class Load(NamedTuple):
    """The disturbance d = coulomb sgn(th') + viscous th' + constant (eq. 49, ConstantTorque)."""

    coulomb: Pair
    viscous: Pair
    constant: Pair


class Compliance(NamedTuple):
    """Admittance M, B, K, alpha (eq. 54) and the human coupling K_he, B_he (eq. 55)."""

    inertia: Pair
    damping: Pair
    stiffness: Pair
    torque_gain: Pair
    coupling_stiffness: Pair
    coupling_damping: Pair


class Options(NamedTuple):
    """What the whole batch shares."""

    step_s: float
    record_every: int
    saturation: bool  # sw = sat(s / phi); False: sgn(s)
    boundary_layer: float  # phi, rad/s
    fixed_switching: bool  # Gamma given (Gains.fixed_switching); False: eq. 31
    observer_enabled: bool  # False: d-hat = 0


class Inputs(NamedTuple):
    """Samples on the half-step grid of the steps being integrated, (2 steps + 1, batch or 1, 2).

    `human_*` are given for eq. 55, or `interaction` (a measured T_int); shape (0, 1, 2) when not.
    """

    reference_angle: np.ndarray
    reference_velocity: np.ndarray
    reference_acceleration: np.ndarray
    human_angle: np.ndarray
    human_velocity: np.ndarray
    interaction: np.ndarray


class Tables(NamedTuple):
    """The per-trajectory constants: each field a NamedTuple above whose fields are arrays."""

    plant: Chain
    nominal: Chain
    gains: Gains
    load: Load
    compliance: Compliance


# --- one trajectory's constants -------------------------------------------------------------

@numba.njit(**JIT)
def pair_of(values: np.ndarray, b: int) -> Pair:
    return values[b, 0], values[b, 1]


@numba.njit(**JIT)
def chain_of(table: Chain, b: int) -> Chain:
    return Chain(table.phi1[b], table.phi2[b], table.phi3[b], table.gravity_proximal[b],
                 table.gravity_distal[b])


@numba.njit(**JIT)
def gains_of(table: Gains, b: int) -> Gains:
    bound = table.inertia_bound
    return Gains(pair_of(table.surface, b), pair_of(table.fixed_switching, b),
                 (bound[b, 0], bound[b, 1], bound[b, 2]), table.coriolis_bound[b],
                 pair_of(table.switching_offset, b), table.observer[b])


@numba.njit(**JIT)
def load_of(table: Load, b: int) -> Load:
    return Load(pair_of(table.coulomb, b), pair_of(table.viscous, b), pair_of(table.constant, b))


@numba.njit(**JIT)
def compliance_of(table: Compliance, b: int) -> Compliance:
    return Compliance(pair_of(table.inertia, b), pair_of(table.damping, b),
                      pair_of(table.stiffness, b), pair_of(table.torque_gain, b),
                      pair_of(table.coupling_stiffness, b), pair_of(table.coupling_damping, b))


@numba.njit(**JIT)
def sample_of(samples: np.ndarray, k: int, b: int) -> Pair:
    """Half-step `k` of an input for trajectory `b` (row 0 when the batch shares it)."""
    row = b if samples.shape[1] > 1 else 0
    return samples[k, row, 0], samples[k, row, 1]
