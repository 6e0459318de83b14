"""The simulator's compiled time loop (numba): classical fixed-step RK4 of the whole closed loop.

Each helper is the scalar form of the numpy equations it names, with the same operations in the
same order (float64, no fast-math), so the kernel reproduces them to the last bit wherever
numpy's sin and cos agree with the C library's (they do on the development machine):

- `_inertia`, `_gravity`, `_coriolis_times`, `_solve`: H (eq. 32), G, C of `dynamics.py`;
- `_estimate`, `_observer_rate`: d-hat = z + p (eqs. 20, 33), z' = L (C-bar th' + G-bar - T - d-hat)
  with L = c [[1, 0], [1, 1]] H-bar^-1 (eq. 36), `observer.py`;
- `_switching_gain`, `_control`: Gamma (eq. 31), s (eq. 25) and T (eq. 29), `smc.py`;
- `_friction`: d = z sgn(th') + k th' (eq. 49, `CoulombViscousFriction`) plus a constant
  (`ConstantTorque`), `disturbance.py`;
- `_interaction`, `_correction_acceleration`: T_int (eq. 55) and the admittance (eq. 54),
  `admittance.py`.

Layout: the state of one trajectory is a (10,) array [th1, th2, th1', th2', z1, z2, dth1, dth2,
dth1', dth2']; the batch is (batch, 10). Per-trajectory constants come as the NamedTuples below
whose fields are arrays of shape (batch,) or (batch, 2) (`simulate.py` builds them); the kernel
reads one trajectory's row into the same NamedTuple of floats (`integrate_parallel`, which
prange cannot give NamedTuples of arrays, reads them from one plain matrix). Input samples
(reference, human, interaction torque) are given on the half-step grid t_n, t_n + h/2, t_n + h,
... as arrays of shape (2 steps + 1, batch or 1, 2); an absent input has shape (0, 1, 2).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from tennis_coach.control.kernel_types import (JIT, SIGNALS, STATE_SIZE, Chain, Compliance,
                                               Gains, Inputs, Load, Options, Pair, Tables,
                                               chain_of, compliance_of, gains_of, load_of,
                                               pair_of, sample_of)


# --- the model's equations ------------------------------------------------------------------

@numba.njit(**JIT)
def _inertia(chain: Chain, cos_distal: float) -> tuple[float, float, float]:
    """H (eq. 32) as (H11, H12, H22)."""
    coupling = chain.phi3 * cos_distal
    return chain.phi1 + 2.0 * coupling, chain.phi2 + coupling, chain.phi2


@numba.njit(**JIT)
def _gravity(chain: Chain, sin_proximal: float, sin_sum: float) -> Pair:
    """G = [g (Phi3 / a_th) sin(th1 + th2) - g Phi4 sin th1, g (Phi3 / a_th) sin(th1 + th2)]."""
    distal = chain.gravity_distal * sin_sum
    return distal - chain.gravity_proximal * sin_proximal, distal


@numba.njit(**JIT)
def _coriolis_times(chain: Chain, sin_distal: float, w1: float, w2: float, x1: float,
                    x2: float) -> Pair:
    """C(th, th') x with C = Phi3 sin th2 [[-th2', -(th1' + th2')], [th1', 0]]."""
    h = chain.phi3 * sin_distal
    return -h * (w2 * x1 + (w1 + w2) * x2), h * w1 * x1


@numba.njit(**JIT)
def _times(h11: float, h12: float, h22: float, x1: float, x2: float) -> Pair:
    """H x for the symmetric 2 x 2 matrix (H11, H12, H22)."""
    return h11 * x1 + h12 * x2, h12 * x1 + h22 * x2


@numba.njit(**JIT)
def _solve(h11: float, h12: float, h22: float, b1: float, b2: float) -> Pair:
    """H^-1 b in closed form."""
    det = h11 * h22 - h12 * h12
    return (h22 * b1 - h12 * b2) / det, (h11 * b2 - h12 * b1) / det


@numba.njit(**JIT)
def _sign(x: float) -> float:
    """sgn with sgn(0) = 0 (and nan for nan), as numpy's."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x


@numba.njit(**JIT)
def _switch(sliding: float, options: Options) -> float:
    """sgn(s), or sat(s / phi) with the boundary layer."""
    if not options.saturation:
        return _sign(sliding)
    return min(max(sliding / options.boundary_layer, -1.0), 1.0)


@numba.njit(**JIT)
def _switching_gain(gains: Gains, options: Options, w1: float, w2: float, virtual_velocity: Pair,
                    virtual_acceleration: Pair) -> Pair:
    """Gamma of eq. 31 for th_d' + K e (virtual velocity) and th_d'' + K e' (acceleration)."""
    if options.fixed_switching:
        return gains.fixed_switching
    a1, a2 = abs(virtual_acceleration[0]), abs(virtual_acceleration[1])
    v1, v2 = abs(virtual_velocity[0]), abs(virtual_velocity[1])
    dh11, dh12, dh22 = gains.inertia_bound
    dc_v1 = gains.coriolis_bound * v1
    proximal = (dh11 * a1 + dh12 * a2 + dc_v1 * abs(w2)
                + gains.coriolis_bound * abs(w1 + w2) * v2)
    distal = dh12 * a1 + dh22 * a2 + dc_v1 * abs(w1)
    return proximal + gains.switching_offset[0], distal + gains.switching_offset[1]


@numba.njit(**JIT)
def _control(nominal: Chain, inertia: tuple[float, float, float], gravity: Pair,
             sin_distal: float, gains: Gains, options: Options, x: np.ndarray, desired: Pair,
             desired_velocity: Pair, desired_acceleration: Pair, estimate: Pair
             ) -> tuple[float, float, float, float]:
    """T of eq. 29 on the nominal model, and s of eq. 25: (T1, T2, s1, s2)."""
    w1, w2 = x[2], x[3]
    rate1, rate2 = desired_velocity[0] - w1, desired_velocity[1] - w2  # e'
    k1, k2 = gains.surface
    gain_error1, gain_error2 = k1 * (desired[0] - x[0]), k2 * (desired[1] - x[1])  # K e
    sliding1, sliding2 = rate1 + gain_error1, rate2 + gain_error2
    virtual_velocity = (desired_velocity[0] + gain_error1, desired_velocity[1] + gain_error2)
    virtual_acceleration = (desired_acceleration[0] + k1 * rate1,
                            desired_acceleration[1] + k2 * rate2)
    gamma1, gamma2 = _switching_gain(gains, options, w1, w2, virtual_velocity,
                                     virtual_acceleration)
    h1, h2 = _times(inertia[0], inertia[1], inertia[2], virtual_acceleration[0],
                    virtual_acceleration[1])
    c1, c2 = _coriolis_times(nominal, sin_distal, w1, w2, virtual_velocity[0],
                             virtual_velocity[1])
    torque1 = h1 + c1 + gravity[0] - estimate[0] + gamma1 * _switch(sliding1, options)
    torque2 = h2 + c2 + gravity[1] - estimate[1] + gamma2 * _switch(sliding2, options)
    return torque1, torque2, sliding1, sliding2


@numba.njit(**JIT)
def _estimate(gains: Gains, options: Options, x: np.ndarray) -> Pair:
    """d-hat = z + p with p = c [th1', th1' + th2'] (eqs. 20, 33); 0 with the observer off."""
    if not options.observer_enabled:
        return 0.0, 0.0
    c = gains.observer
    return x[4] + c * x[2], x[5] + c * (x[2] + x[3])


@numba.njit(**JIT)
def _observer_rate(nominal: Chain, inertia: tuple[float, float, float], gravity: Pair,
                   sin_distal: float, gains: Gains, options: Options, x: np.ndarray,
                   torque: Pair, estimate: Pair) -> Pair:
    """z' = L (C-bar th' + G-bar - T - d-hat), L = c [[1, 0], [1, 1]] H-bar^-1 (eqs. 20, 36)."""
    if not options.observer_enabled:
        return 0.0, 0.0
    w1, w2 = x[2], x[3]
    c1, c2 = _coriolis_times(nominal, sin_distal, w1, w2, w1, w2)
    y1, y2 = _solve(inertia[0], inertia[1], inertia[2],
                    c1 + gravity[0] - torque[0] - estimate[0],
                    c2 + gravity[1] - torque[1] - estimate[1])
    c = gains.observer
    return c * y1, c * (y1 + y2)


@numba.njit(**JIT)
def _friction(load: Load, w1: float, w2: float) -> Pair:
    """d = z sgn(th') + k th' (eq. 49) plus the constant torque."""
    return (load.coulomb[0] * _sign(w1) + load.viscous[0] * w1 + load.constant[0],
            load.coulomb[1] * _sign(w2) + load.viscous[1] * w2 + load.constant[1])


@numba.njit(**JIT)
def _interaction(compliance: Compliance, inputs: Inputs, k: int, b: int, x: np.ndarray) -> Pair:
    """T_int: measured, from the human's motion (eq. 55), or 0 when the admittance is off."""
    if inputs.interaction.shape[0] > 0:
        return sample_of(inputs.interaction, k, b)
    if inputs.human_angle.shape[0] > 0:
        angle1, angle2 = sample_of(inputs.human_angle, k, b)
        velocity1, velocity2 = sample_of(inputs.human_velocity, k, b)
        stiffness, damping = compliance.coupling_stiffness, compliance.coupling_damping
        return (stiffness[0] * (angle1 - x[0]) + damping[0] * (velocity1 - x[2]),
                stiffness[1] * (angle2 - x[1]) + damping[1] * (velocity2 - x[3]))
    return 0.0, 0.0


@numba.njit(**JIT)
def _correction_acceleration(compliance: Compliance, x: np.ndarray, interaction: Pair) -> Pair:
    """dth'' = (alpha T_int - B dth' - K dth) / M (eq. 54)."""
    c = compliance
    return ((c.torque_gain[0] * interaction[0] - c.damping[0] * x[8] - c.stiffness[0] * x[6])
            / c.inertia[0],
            (c.torque_gain[1] * interaction[1] - c.damping[1] * x[9] - c.stiffness[1] * x[7])
            / c.inertia[1])


# --- the closed loop and RK4 ----------------------------------------------------------------

@numba.njit(**JIT)
def derivative(x: np.ndarray, k: int, b: int, disturbance: Pair, inputs: Inputs, plant: Chain,
               nominal: Chain, gains: Gains, compliance: Compliance, options: Options,
               slope: np.ndarray, signals: np.ndarray) -> None:
    """d(state)/dt of trajectory `b` at half-step `k`, into `slope` (10,); the outputs met on
    the way into `signals` (len(SIGNALS), 2). `disturbance` is d at this state."""
    interaction = _interaction(compliance, inputs, k, b, x)
    correction_acc = _correction_acceleration(compliance, x, interaction)
    reference = sample_of(inputs.reference_angle, k, b)
    reference_velocity = sample_of(inputs.reference_velocity, k, b)
    reference_acceleration = sample_of(inputs.reference_acceleration, k, b)
    desired = (reference[0] + x[6], reference[1] + x[7])  # th_d = th_r + dth
    desired_velocity = (reference_velocity[0] + x[8], reference_velocity[1] + x[9])
    desired_acceleration = (reference_acceleration[0] + correction_acc[0],
                            reference_acceleration[1] + correction_acc[1])
    sin_proximal, sin_distal = math.sin(x[0]), math.sin(x[1])
    cos_distal, sin_sum = math.cos(x[1]), math.sin(x[0] + x[1])
    nominal_inertia = _inertia(nominal, cos_distal)
    nominal_gravity = _gravity(nominal, sin_proximal, sin_sum)
    estimate = _estimate(gains, options, x)
    torque1, torque2, sliding1, sliding2 = _control(
        nominal, nominal_inertia, nominal_gravity, sin_distal, gains, options, x, desired,
        desired_velocity, desired_acceleration, estimate)
    # the plant: th'' = H^-1 (T + d - G - C th')
    w1, w2 = x[2], x[3]
    h11, h12, h22 = _inertia(plant, cos_distal)
    g1, g2 = _gravity(plant, sin_proximal, sin_sum)
    c1, c2 = _coriolis_times(plant, sin_distal, w1, w2, w1, w2)
    acc1, acc2 = _solve(h11, h12, h22, torque1 + disturbance[0] - g1 - c1,
                        torque2 + disturbance[1] - g2 - c2)
    rate1, rate2 = _observer_rate(nominal, nominal_inertia, nominal_gravity, sin_distal, gains,
                                  options, x, (torque1, torque2), estimate)
    slope[0], slope[1], slope[2], slope[3] = w1, w2, acc1, acc2
    slope[4], slope[5], slope[6], slope[7] = rate1, rate2, x[8], x[9]
    slope[8], slope[9] = correction_acc
    # d_l = H-bar th'' + C-bar th' + G-bar - T
    n1, n2 = _times(nominal_inertia[0], nominal_inertia[1], nominal_inertia[2], acc1, acc2)
    nc1, nc2 = _coriolis_times(nominal, sin_distal, w1, w2, w1, w2)
    lumped = (n1 + nominal_gravity[0] + nc1 - torque1, n2 + nominal_gravity[1] + nc2 - torque2)
    values = (reference, desired, (x[0], x[1]), (w1, w2), (desired[0] - x[0], desired[1] - x[1]),
              (sliding1, sliding2), (torque1, torque2), disturbance, estimate, lumped,
              interaction)
    for i in range(len(values)):
        signals[i, 0], signals[i, 1] = values[i]


@numba.njit(**JIT)
def stage_state(x: np.ndarray, slope: np.ndarray, weight: float, out: np.ndarray) -> None:
    """out = x + weight slope: the state at which an RK4 stage is evaluated."""
    for i in range(x.shape[0]):
        out[i] = x[i] + weight * slope[i]


@numba.njit(**JIT)
def rk4_update(x: np.ndarray, slopes: np.ndarray, step_s: float) -> bool:
    """x += h/6 (k1 + 2 (k2 + k3) + k4) in place; False when the new state is not finite."""
    sixth, finite = step_s / 6.0, True
    for i in range(x.shape[0]):
        x[i] = x[i] + sixth * (slopes[0, i] + 2.0 * (slopes[1, i] + slopes[2, i]) + slopes[3, i])
        finite = finite and math.isfinite(x[i])
    return finite


@numba.njit(**JIT)
def _record(outputs: np.ndarray, b: int, n: int, record_every: int, signals: np.ndarray) -> None:
    if n % record_every == 0:
        outputs[:, b, n // record_every, :] = signals


@numba.njit(**JIT)
def integrate(states: np.ndarray, first_step: int, stop_step: int, final: bool,
              inputs: Inputs, tables: Tables, options: Options, outputs: np.ndarray,
              diverged_step: np.ndarray) -> None:
    """Steps first_step .. stop_step - 1 of every trajectory, in place on `states` (batch, 10),
    recording every `record_every`-th step into `outputs` (len(SIGNALS), batch, records, 2);
    with `final`, also records at `stop_step` (the last step of the run). The inputs' half-step
    0 is t = first_step h. A trajectory whose state stops being finite gets the number of the
    step that made it so in `diverged_step` (batch,) and is not integrated further."""
    for b in range(states.shape[0]):
        if diverged_step[b] < 0:
            diverged_step[b] = _integrate_one(
                states[b], b, first_step, stop_step, final, inputs, chain_of(tables.plant, b),
                chain_of(tables.nominal, b), gains_of(tables.gains, b),
                load_of(tables.load, b), compliance_of(tables.compliance, b), options,
                outputs)


# Columns of `table_matrix`: plant and nominal Chain (5 each), Gains (2 + 2 + 3 + 1 + 2 + 1),
# Load (3 x 2), Compliance (6 x 2).
TABLE_COLUMNS = 5 + 5 + 11 + 6 + 12


def table_matrix(tables: Tables) -> np.ndarray:
    """The per-trajectory constants as one (batch, TABLE_COLUMNS) float64 array, in the order
    `_row_tables` reads them back: the plain-array form `integrate_parallel` takes."""
    columns = [np.asarray(a, dtype=np.float64).reshape(a.shape[0], -1)
               for group in tables for a in group]
    return np.ascontiguousarray(np.concatenate(columns, axis=1))


@numba.njit(**JIT)
def _row_tables(table: np.ndarray, b: int) -> tuple[Chain, Chain, Gains, Load, Compliance]:
    """One trajectory's constants from row `b` of `table_matrix`."""
    r = table[b]
    plant = Chain(r[0], r[1], r[2], r[3], r[4])
    nominal = Chain(r[5], r[6], r[7], r[8], r[9])
    gains = Gains((r[10], r[11]), (r[12], r[13]), (r[14], r[15], r[16]), r[17], (r[18], r[19]),
                  r[20])
    load = Load((r[21], r[22]), (r[23], r[24]), (r[25], r[26]))
    compliance = Compliance((r[27], r[28]), (r[29], r[30]), (r[31], r[32]), (r[33], r[34]),
                            (r[35], r[36]), (r[37], r[38]))
    return plant, nominal, gains, load, compliance


@numba.njit(parallel=True, **JIT)
def integrate_parallel(states: np.ndarray, first_step: int, stop_step: int, final: bool,
                       reference_angle: np.ndarray, reference_velocity: np.ndarray,
                       reference_acceleration: np.ndarray, human_angle: np.ndarray,
                       human_velocity: np.ndarray, interaction: np.ndarray, table: np.ndarray,
                       options: Options, outputs: np.ndarray, diverged_step: np.ndarray) -> None:
    """`integrate` with the trajectories spread over numba's threads (`numba.set_num_threads`).

    prange refuses NamedTuples of arrays as arguments, so this takes the `Inputs` fields as
    plain arrays and the `Tables` as `table_matrix(tables)`; each trajectory runs the same
    `_integrate_one` as in `integrate` on the same floats, so the results are bit-identical."""
    inputs = Inputs(reference_angle, reference_velocity, reference_acceleration, human_angle,
                    human_velocity, interaction)
    for i in numba.prange(states.shape[0]):
        b = np.int64(i)  # a signed index (prange's is unsigned; `sample_of` mixes it with 0)
        if diverged_step[b] < 0:
            plant, nominal, gains, load, compliance = _row_tables(table, b)
            diverged_step[b] = _integrate_one(states[b], b, first_step, stop_step, final,
                                              inputs, plant, nominal, gains, load, compliance,
                                              options, outputs)


@numba.njit(**JIT)
def _integrate_one(state: np.ndarray, b: int, first_step: int, stop_step: int, final: bool,
                   inputs: Inputs, plant: Chain, nominal: Chain, gains: Gains, load: Load,
                   compliance: Compliance, options: Options, outputs: np.ndarray) -> int:
    """`integrate` for trajectory `b` with its constants, in place on its `state` (10,);
    returns the number of the step after which the state is no longer finite, or -1."""
    half, step_s = 0.5 * options.step_s, options.step_s
    x, stage = state.copy(), np.empty(STATE_SIZE)
    slopes, signals = np.empty((4, STATE_SIZE)), np.empty((len(SIGNALS), 2))
    diverged = -1
    for n in range(first_step, stop_step):
        k = 2 * (n - first_step)
        derivative(x, k, b, _friction(load, x[2], x[3]), inputs, plant, nominal, gains,
                   compliance, options, slopes[0], signals)
        _record(outputs, b, n, options.record_every, signals)
        for i in range(3):  # k2, k3 at t_n + h/2 (half-step k + 1), k4 at t_n + h
            stage_state(x, slopes[i], half if i < 2 else step_s, stage)
            derivative(stage, k + 1 if i < 2 else k + 2, b, _friction(load, stage[2], stage[3]),
                       inputs, plant, nominal, gains, compliance, options, slopes[i + 1],
                       signals)
        if not rk4_update(x, slopes, step_s):
            diverged = n + 1
            break
    if final and diverged < 0:
        derivative(x, 2 * (stop_step - first_step), b, _friction(load, x[2], x[3]), inputs,
                   plant, nominal, gains, compliance, options, slopes[0], signals)
        _record(outputs, b, stop_step, options.record_every, signals)
    state[:] = x
    return diverged


@numba.njit(**JIT)
def derivatives(states: np.ndarray, k: int, disturbance: np.ndarray, inputs: Inputs,
                tables: Tables, options: Options, slopes: np.ndarray, signals: np.ndarray
                ) -> None:
    """`derivative` of every trajectory at half-step `k` for a disturbance (batch, 2) computed
    outside (a Python callable of the state): slopes (batch, 10), signals (batch, S, 2)."""
    for b in range(states.shape[0]):
        derivative(states[b], k, b, pair_of(disturbance, b), inputs, chain_of(tables.plant, b),
                   chain_of(tables.nominal, b), gains_of(tables.gains, b),
                   compliance_of(tables.compliance, b), options, slopes[b], signals[b])
