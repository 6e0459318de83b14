"""Batched fixed-step RK4 simulation of the admitted, observer-based sliding-mode tracking loop.

State per trajectory: joint angles and velocities, observer state z (eq. 20), admittance
correction dth and its rate (eq. 54). The time loop is the compiled kernel of `kernel.py`
(numba); this module turns the model's dataclasses into the kernel's per-trajectory tables and
samples the reference, human and interaction-torque trajectories (any Python callable) on the
RK4 half-step grid in numpy, in chunks of steps, so that memory does not grow with the duration
beyond the recorded outputs. A disturbance that is an arbitrary Python callable of the state
cannot run in the kernel: then the time loop runs here and the kernel evaluates each stage.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
import pandas as pd

from tennis_coach.control import kernel
from tennis_coach.control.admittance import Admittance, HumanCoupling
from tennis_coach.control.disturbance import (ConstantTorque, CoulombViscousFriction,
                                              Disturbance)
from tennis_coach.control.dynamics import (NOMINAL_SCALE, TwoLinkParams, joint_column,
                                           smallest_inertia_kgm2)
from tennis_coach.control.observer import DisturbanceObserver
from tennis_coach.control.smc import MismatchBounds, SlidingModeController
from tennis_coach.control.trajectory import Trajectory, TrajectoryLike, as_trajectory

# Input samples held at once: (half steps of a chunk) x (trajectories with their own inputs).
CHUNK_SAMPLES = 2**18


@dataclass(frozen=True, eq=False)
class TrackingModel:
    """The closed loop: actual chain, nominal model (default 0.8 x actual, eq. 48), controller,
    observer, disturbance d, and the admittance with its human coupling (used when a human
    trajectory or an interaction torque is given)."""

    plant: TwoLinkParams = field(default_factory=TwoLinkParams)
    nominal: TwoLinkParams | None = None
    controller: SlidingModeController = field(default_factory=SlidingModeController)
    observer: DisturbanceObserver = field(default_factory=DisturbanceObserver)
    disturbance: Disturbance | None = field(default_factory=CoulombViscousFriction)
    admittance: Admittance = field(default_factory=Admittance)
    coupling: HumanCoupling = field(default_factory=HumanCoupling)

    def __post_init__(self) -> None:
        if self.nominal is None:
            object.__setattr__(self, "nominal", self.plant.scaled(NOMINAL_SCALE))

    @classmethod
    def for_chain(cls, plant: TwoLinkParams, disturbance: Disturbance | None = None,
                  **fields_: Any) -> TrackingModel:
        """The paper's model moved to another chain (e.g. a player's leg or arm).

        The observer gain c and the disturbance bound of eq. 31 are scaled by the ratio of the
        chain's smallest inertia eigenvalue to the paper's, so the observer and boundary-layer
        rates, hence the stable step, stay the paper's (c = 3000 on a human leg, ~40x lighter,
        would need a step below 0.1 ms). `fields_` override any other field.
        """
        scale = smallest_inertia_kgm2(plant) / smallest_inertia_kgm2(TwoLinkParams())
        paper = cls()
        bound = np.multiply.outer(scale, paper.controller.disturbance_bound_nm)
        return cls(**{"plant": plant, "disturbance": disturbance,
                      "observer": replace(paper.observer, gain=paper.observer.gain * scale),
                      "controller": replace(paper.controller, disturbance_bound_nm=bound),
                      **fields_})


@dataclass(frozen=True)
class SimulationSettings:
    """Duration, fixed RK4 step and how often outputs are kept (every `record_every` steps);
    `parallel` spreads the batch over numba's threads (`kernel.integrate_parallel`, same
    results), for a disturbance the kernel computes itself."""

    duration_s: float = 10.0
    step_s: float = 0.001
    record_every: int = 1
    parallel: bool = False

    def __post_init__(self) -> None:
        if not (self.step_s > 0 and self.duration_s >= self.step_s):
            raise ValueError("need step_s > 0 and duration_s >= step_s")
        if not (isinstance(self.record_every, int) and self.record_every >= 1):
            raise ValueError("record_every must be a positive integer")

    @property
    def n_steps(self) -> int:
        """The number of whole RK4 steps in the duration."""
        return int(np.floor(self.duration_s / self.step_s + 1e-9))


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Recorded outputs: `time_s` (time,), every other array (batch, time, 2)."""

    time_s: np.ndarray
    joint_names: tuple[str, str]
    reference_rad: np.ndarray  # th_r
    desired_rad: np.ndarray  # th_d = th_r + dth
    angle_rad: np.ndarray  # th_e
    velocity_rad_s: np.ndarray
    error_rad: np.ndarray  # e = th_d - th_e
    sliding_rad_s: np.ndarray  # s
    torque_nm: np.ndarray  # T
    disturbance_nm: np.ndarray  # d
    estimate_nm: np.ndarray  # d-hat
    lumped_disturbance_nm: np.ndarray  # d_l = H-bar th'' + C-bar th' + G-bar - T
    interaction_nm: np.ndarray  # T_int

    @property
    def correction_rad(self) -> np.ndarray:
        """dth = th_d - th_r, the admittance's change to the reference."""
        return self.desired_rad - self.reference_rad

    def max_abs_error_deg(self, after_s: float = 0.0) -> np.ndarray:
        """max |th_d - th_e| over t >= after_s, degrees, shape (batch, 2)."""
        return np.degrees(np.abs(self.error_rad[:, self.time_s >= after_s]).max(axis=1))

    def to_dataframe(self) -> pd.DataFrame:
        """Long table: one row per trajectory and time, columns like `knee_error_rad`."""
        n_batch, n_time = self.angle_rad.shape[:2]
        columns: dict[str, np.ndarray] = {"trajectory": np.repeat(np.arange(n_batch), n_time),
                                          "time_s": np.tile(self.time_s, n_batch)}
        for item in fields(self):
            if item.name in ("time_s", "joint_names"):
                continue
            values = getattr(self, item.name)
            for joint, name in enumerate(self.joint_names):
                columns[f"{name}_{item.name}"] = values[..., joint].ravel()
        return pd.DataFrame(columns)


def simulate(model: TrackingModel, reference: TrajectoryLike, *,
             human: TrajectoryLike | None = None,
             interaction_torque: TrajectoryLike | None = None,
             settings: SimulationSettings = SimulationSettings(),
             initial_angle_rad: np.ndarray | None = None,
             initial_velocity_rad_s: np.ndarray | None = None) -> SimulationResult:
    """Simulate the loop tracking `reference` (th_r), corrected by the admittance when `human`
    (th_h, eq. 55) or a measured `interaction_torque` (T_int) is given.

    Trajectories: a Trajectory, a vectorised function of time, or (times_s, values) samples;
    values (time, 2) are shared by the batch, (batch, time, 2) give one per member. The chain
    starts on the reference (angle and velocity) unless initial values are given, with
    d-hat(0) = 0. Warns (ObserverConditionWarning) when the run breaks eq. 47.
    """
    if human is not None and interaction_torque is not None:
        raise ValueError("give either a human trajectory or an interaction torque, not both")
    inputs = _Inputs(as_trajectory(reference),
                     None if human is None else as_trajectory(human),
                     None if interaction_torque is None else as_trajectory(interaction_torque),
                     settings.step_s)
    start = inputs.sample(0, 0)
    angle = start.reference_angle[0] if initial_angle_rad is None else initial_angle_rad
    velocity = (start.reference_velocity[0] if initial_velocity_rad_s is None
                else initial_velocity_rad_s)
    n_batch = _batch_size(model, start, angle, velocity)
    state = _initial_state(model, angle, velocity, n_batch)
    _check_finite(state, 0.0)
    n_steps, every = settings.n_steps, settings.record_every
    outputs = np.empty((len(kernel.SIGNALS), n_batch, n_steps // every + 1, 2))
    tables, options = _tables(model, n_batch), _options(model, settings)
    chunk = _chunk_steps(start)
    if _in_kernel(model.disturbance):
        _integrate(state, inputs, chunk, tables, options, n_steps, outputs, settings.parallel)
    else:
        _integrate_callable(model.disturbance, state, inputs, chunk, tables, options, n_steps,
                            outputs)
    arrays = dict(zip(kernel.SIGNALS, outputs))
    model.observer.check_condition(model.nominal,
                                   float(np.abs(arrays["velocity_rad_s"][..., 1]).max()))
    return SimulationResult(time_s=np.arange(n_steps // every + 1) * every * settings.step_s,
                            joint_names=model.plant.joint_names, **arrays)


def _integrate(state: np.ndarray, inputs: _Inputs, chunk: int, tables: kernel.Tables,
               options: kernel.Options, n_steps: int, outputs: np.ndarray,
               parallel: bool = False) -> None:
    """All steps in the kernel, one call per chunk of steps (whose inputs are sampled first);
    with `parallel`, the batch is spread over numba's threads."""
    diverged = np.full(state.shape[0], -1, dtype=np.int64)
    table = kernel.table_matrix(tables) if parallel else None
    first = 0
    while True:
        stop = min(first + chunk, n_steps)
        samples = inputs.sample(first, stop)
        if parallel:
            kernel.integrate_parallel(state, first, stop, stop == n_steps, *samples, table,
                                      options, outputs, diverged)
        else:
            kernel.integrate(state, first, stop, stop == n_steps, samples, tables, options,
                             outputs, diverged)
        if np.any(diverged >= 0):
            raise _diverged(diverged[diverged >= 0].min() * options.step_s)
        if stop == n_steps:
            return
        first = stop


def _integrate_callable(disturbance: Disturbance, state: np.ndarray, inputs: _Inputs,
                        chunk: int, tables: kernel.Tables, options: kernel.Options, n_steps: int,
                        outputs: np.ndarray) -> None:
    """The same RK4 for a disturbance that is a Python callable of the state, which the kernel
    cannot call: the time loop runs here, the kernel evaluates each stage of the whole batch."""
    step, every = options.step_s, options.record_every
    slopes = np.empty((4,) + state.shape)
    signals = np.empty((state.shape[0], len(kernel.SIGNALS), 2))
    at_stage = state.copy()
    for n in range(n_steps + 1):
        if n % chunk == 0:
            first, samples = n, inputs.sample(n, min(n + chunk, n_steps))
        k = 2 * (n - first)
        for i, (weight, half_step) in enumerate(((0.0, k), (0.5 * step, k + 1),
                                                 (0.5 * step, k + 1), (step, k + 2))):
            if i > 0:
                kernel.stage_state(state.ravel(), slopes[i - 1].ravel(), weight, at_stage.ravel())
            torque = _call_disturbance(disturbance, (2 * first + half_step) * (0.5 * step),
                                       state if i == 0 else at_stage)
            kernel.derivatives(state if i == 0 else at_stage, half_step, torque, samples,
                               tables, options, slopes[i], signals)
            if i == 0 and n % every == 0:
                outputs[:, :, n // every] = signals.transpose(1, 0, 2)
            if n == n_steps:
                return
        if not kernel.rk4_update(state.ravel(), slopes.reshape(4, -1), step):
            raise _diverged((n + 1) * step)


def _call_disturbance(disturbance: Disturbance, time_s: float, state: np.ndarray) -> np.ndarray:
    """d from the model's callable, which takes and returns joint-last arrays (batch, 2)."""
    torque = np.asarray(disturbance(time_s, state[:, 0:2], state[:, 2:4]), dtype=float)
    return np.array(np.broadcast_to(torque, (state.shape[0], 2)), order="C")


def _in_kernel(disturbance: Disturbance | None) -> bool:
    """True for the disturbances the kernel computes itself (eq. 49, a constant, none)."""
    return disturbance is None or type(disturbance) in (CoulombViscousFriction, ConstantTorque)


def _per_trajectory(values: Any, n_batch: int, per_joint: int = 0) -> np.ndarray:
    """A value shared by the batch or one per trajectory, as a C-contiguous float array
    (batch,), or (batch, per_joint) for per-joint values."""
    shape = (n_batch, per_joint) if per_joint else (n_batch,)
    return np.array(np.broadcast_to(np.asarray(values, dtype=float), shape), order="C")


def _chain_table(params: TwoLinkParams, n_batch: int) -> kernel.Chain:
    gravity = params.gravity_mps2
    return kernel.Chain(*(_per_trajectory(v, n_batch) for v in (
        params.phi1_kgm2, params.phi2_kgm2, params.phi3_kgm2, gravity * params.phi4_kgm,
        gravity * params.distal_moment_kgm)))


def _tables(model: TrackingModel, n_batch: int) -> kernel.Tables:
    """The model's per-trajectory constants, in the kernel's layout."""
    controller, mismatch = model.controller, MismatchBounds.between(model.plant, model.nominal)
    fixed = controller.switching_gain_nm
    # max |dG| + |dd|max of eq. 31, joint-first (2, 1 or batch) as MismatchBounds gives it
    offset = mismatch.gravity_nm + joint_column(controller.disturbance_bound_nm)
    gains = kernel.Gains(
        surface=_per_trajectory(controller.surface_gain_per_s, n_batch, 2),
        fixed_switching=_per_trajectory(0.0 if fixed is None else fixed, n_batch, 2),
        inertia_bound=np.column_stack([_per_trajectory(v, n_batch)
                                       for v in mismatch.inertia_kgm2]),
        coriolis_bound=_per_trajectory(mismatch.coriolis_kgm2, n_batch),
        switching_offset=_per_trajectory(offset.T, n_batch, 2),
        observer=_per_trajectory(model.observer.gain, n_batch))
    disturbance = model.disturbance
    friction = disturbance if isinstance(disturbance, CoulombViscousFriction) else None
    load = kernel.Load(
        coulomb=_per_trajectory(0.0 if friction is None else friction.coulomb_nm, n_batch, 2),
        viscous=_per_trajectory(0.0 if friction is None else friction.viscous_nms_per_rad,
                                n_batch, 2),
        constant=_per_trajectory(disturbance.torque_nm if isinstance(disturbance, ConstantTorque)
                                 else 0.0, n_batch, 2))
    admittance, coupling = model.admittance, model.coupling
    compliance = kernel.Compliance(*(_per_trajectory(v, n_batch, 2) for v in (
        admittance.inertia_kgm2, admittance.damping_nms_per_rad, admittance.stiffness_nm_per_rad,
        admittance.torque_gain, coupling.stiffness_nm_per_rad, coupling.damping_nms_per_rad)))
    return kernel.Tables(_chain_table(model.plant, n_batch), _chain_table(model.nominal, n_batch),
                         gains, load, compliance)


def _options(model: TrackingModel, settings: SimulationSettings) -> kernel.Options:
    controller = model.controller
    return kernel.Options(step_s=float(settings.step_s), record_every=int(settings.record_every),
                          saturation=controller.switching == "saturation",
                          boundary_layer=float(controller.boundary_layer_rad_s),
                          fixed_switching=controller.switching_gain_nm is not None,
                          observer_enabled=bool(model.observer.enabled))


@dataclass(frozen=True, eq=False)
class _Inputs:
    """The run's trajectories: reference, and human or interaction torque (or neither)."""

    reference: Trajectory
    human: Trajectory | None
    interaction: Trajectory | None
    step_s: float

    def sample(self, start_step: int, stop_step: int) -> kernel.Inputs:
        """Inputs at the RK4 stage times t_n, t_n + h/2, t_n + h of steps start..stop, each of
        shape (2 (stop - start) + 1, batch or 1, 2)."""
        times = np.arange(2 * start_step, 2 * stop_step + 1) * (0.5 * self.step_s)
        reference = self.reference.evaluate(times, 2)
        human = [_ABSENT] * 2 if self.human is None else self.human.evaluate(times, 1)
        interaction = (_ABSENT if self.interaction is None
                       else self.interaction.evaluate(times, 0)[0])
        return kernel.Inputs(*(_kernel_array(a) for a in (*reference[:3], *human[:2],
                                                          interaction)))


def _chunk_steps(samples: kernel.Inputs) -> int:
    """Steps per chunk: CHUNK_SAMPLES / 2 for inputs shared by the batch, fewer for inputs given
    per trajectory (`samples`: any chunk's, only their batch dimension counts)."""
    return max(1, CHUNK_SAMPLES // (2 * max(a.shape[1] for a in samples)))


_ABSENT = np.zeros((0, 1, 2))


def _kernel_array(values: np.ndarray) -> np.ndarray:
    """A C-contiguous, writeable float64 array: the one layout the kernel is compiled for."""
    array = np.ascontiguousarray(values, dtype=np.float64)
    return array if array.flags.writeable else array.copy()


class SimulationDivergedError(ArithmeticError):
    """The state left the floating-point range: the step is too long for the loop's rates."""


def _diverged(time_s: float) -> SimulationDivergedError:
    return SimulationDivergedError(
        f"the simulation diverged before t = {time_s:g} s: use a shorter step_s, or gains "
        "that suit this chain (TrackingModel.for_chain scales the paper's)")


def _check_finite(state: np.ndarray, time_s: float) -> None:
    if not np.all(np.isfinite(state)):
        raise _diverged(time_s)


def _batch_size(model: TrackingModel, first: kernel.Inputs, angle_rad: np.ndarray,
                velocity_rad_s: np.ndarray) -> int:
    """The batch implied by the inputs', initial state's and parameters' leading dimensions."""
    shapes = [a.shape[1:2] for a in first if a.shape[0] > 0]
    shapes += [np.shape(angle_rad)[:-1], np.shape(velocity_rad_s)[:-1]]
    shapes += [np.shape(getattr(model.plant, f.name)) for f in fields(TwoLinkParams)
               if f.name.startswith("phi")]
    shapes += [np.shape(getattr(model.admittance, f.name))[:-1] for f in fields(Admittance)
               if f.init]
    shapes.append(np.shape(model.observer.gain))
    return int(np.prod(np.broadcast_shapes(*shapes), dtype=int))


def _initial_state(model: TrackingModel, angle_rad: np.ndarray, velocity_rad_s: np.ndarray,
                   n_batch: int) -> np.ndarray:
    """(batch, 10): angles and velocities, z = -p(th') so that d-hat(0) = 0, no correction."""
    state = np.zeros((n_batch, kernel.STATE_SIZE))
    state[:, 0:2] = np.broadcast_to(angle_rad, (n_batch, 2))
    state[:, 2:4] = np.broadcast_to(velocity_rad_s, (n_batch, 2))
    state[:, 4:6] = -model.observer.auxiliary(state[:, 2:4].T).T
    return state
