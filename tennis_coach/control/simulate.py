"""Batched fixed-step RK4 simulation of the admitted, observer-based sliding-mode tracking loop.

State per trajectory: joint angles and velocities, observer state z (eq. 20), admittance
correction dth and its rate (eq. 54). The time loop is Python; every step is vectorised over the
batch. The reference and human trajectories are evaluated at the RK4 stage times in chunks of
steps, so memory does not grow with the duration beyond the recorded outputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from tennis_coach.control.admittance import Admittance, HumanCoupling
from tennis_coach.control.disturbance import CoulombViscousFriction, Disturbance
from tennis_coach.control.dynamics import (NOMINAL_SCALE, ModelTerms, Posture, TwoLinkParams,
                                           smallest_inertia_kgm2)
from tennis_coach.control.observer import DisturbanceObserver
from tennis_coach.control.smc import MismatchBounds, SlidingModeController
from tennis_coach.control.trajectory import Trajectory, TrajectoryLike, as_trajectory

CHUNK_STEPS = 250
# Rows of the joint-first state (10, batch).
ANGLE, VELOCITY, OBSERVER, CORRECTION, CORRECTION_RATE = (slice(i, i + 2) for i in range(0, 10, 2))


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
    """Duration, fixed RK4 step and how often outputs are kept (every `record_every` steps)."""

    duration_s: float = 10.0
    step_s: float = 0.001
    record_every: int = 1

    def __post_init__(self) -> None:
        if not (self.step_s > 0 and self.duration_s >= self.step_s):
            raise ValueError("need step_s > 0 and duration_s >= step_s")
        if not (isinstance(self.record_every, int) and self.record_every >= 1):
            raise ValueError("record_every must be a positive integer")

    @property
    def n_steps(self) -> int:
        """The number of whole RK4 steps in the duration."""
        return int(np.floor(self.duration_s / self.step_s + 1e-9))


class _Stage(NamedTuple):
    """Inputs at one RK4 stage time, joint-first (2, batch or 1); human, interaction may be None."""

    time_s: float
    reference: tuple[np.ndarray, np.ndarray, np.ndarray]
    human: tuple[np.ndarray, np.ndarray] | None
    interaction_nm: np.ndarray | None


class _Signals(NamedTuple):
    """What one derivative evaluation computed besides the derivative, kept for the outputs."""

    reference_rad: np.ndarray
    desired_rad: np.ndarray
    angle_rad: np.ndarray
    velocity_rad_s: np.ndarray
    acceleration_rad_s2: np.ndarray
    sliding_rad_s: np.ndarray
    torque_nm: np.ndarray
    disturbance_nm: np.ndarray
    estimate_nm: np.ndarray
    interaction_nm: np.ndarray
    nominal: ModelTerms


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


class _ClosedLoop:
    """The derivative of the whole loop; holds the model and the precomputed mismatch bounds."""

    def __init__(self, model: TrackingModel):
        self.model = model
        self.mismatch = MismatchBounds.between(model.plant, model.nominal)

    def derivative(self, state: np.ndarray, stage: _Stage) -> tuple[np.ndarray, _Signals]:
        """d(state)/dt for the joint-first state (10, batch), and the signals met on the way."""
        model = self.model
        angle, velocity = state[ANGLE], state[VELOCITY]
        correction, correction_rate = state[CORRECTION], state[CORRECTION_RATE]
        interaction = self._interaction(stage, angle, velocity)
        correction_acc = model.admittance.acceleration(correction, correction_rate, interaction)
        reference_angle, reference_velocity, reference_acc = stage.reference
        desired = (reference_angle + correction, reference_velocity + correction_rate,
                   reference_acc + correction_acc)
        posture = Posture.of(angle)
        nominal = ModelTerms.at(model.nominal, posture)
        estimate = model.observer.estimate(state[OBSERVER], velocity)
        torque, sliding = model.controller.torque(nominal, angle, velocity, desired, estimate,
                                                  self.mismatch)
        disturbance = self._disturbance(stage.time_s, angle, velocity)
        acceleration = ModelTerms.at(model.plant, posture).forward_dynamics(
            velocity, torque + disturbance)
        observer_rate = model.observer.state_derivative(nominal, velocity, torque, estimate)
        derivative = np.concatenate((velocity, acceleration, observer_rate, correction_rate,
                                     correction_acc))
        signals = _Signals(reference_angle, desired[0], angle, velocity, acceleration, sliding,
                           torque, disturbance, estimate, interaction, nominal)
        return derivative, signals

    def _disturbance(self, time_s: float, angle: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """d from the model's callable, which takes and returns joint-last arrays."""
        if self.model.disturbance is None:
            return np.zeros_like(angle)
        torque = np.asarray(self.model.disturbance(time_s, angle.T, velocity.T))
        return (torque if torque.shape == angle.T.shape
                else np.broadcast_to(torque, angle.T.shape)).T

    def _interaction(self, stage: _Stage, angle: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        """T_int: given, from the human's motion (eq. 55), or zero when the admittance is off."""
        if stage.interaction_nm is not None:
            return np.broadcast_to(stage.interaction_nm, angle.shape)
        if stage.human is not None:
            return self.model.coupling.torque(*stage.human, angle, velocity)
        return np.zeros_like(angle)


class _Recorder:
    """Preallocated output arrays, filled every `record_every` steps."""

    NAMES = [f.name for f in fields(SimulationResult) if f.name not in ("time_s", "joint_names")]

    def __init__(self, n_records: int, n_batch: int):
        self.arrays = {name: np.empty((n_records, 2, n_batch)) for name in self.NAMES}

    def record(self, index: int, signals: _Signals) -> None:
        out = self.arrays
        lumped = signals.nominal.inverse_dynamics(signals.velocity_rad_s,
                                                  signals.acceleration_rad_s2) - signals.torque_nm
        for name, value in (("reference_rad", signals.reference_rad),
                            ("desired_rad", signals.desired_rad),
                            ("angle_rad", signals.angle_rad),
                            ("velocity_rad_s", signals.velocity_rad_s),
                            ("error_rad", signals.desired_rad - signals.angle_rad),
                            ("sliding_rad_s", signals.sliding_rad_s),
                            ("torque_nm", signals.torque_nm),
                            ("disturbance_nm", signals.disturbance_nm),
                            ("estimate_nm", signals.estimate_nm),
                            ("lumped_disturbance_nm", lumped),
                            ("interaction_nm", signals.interaction_nm)):
            out[name][index] = value

    def batch_first(self) -> dict[str, np.ndarray]:
        return {name: np.ascontiguousarray(np.transpose(a, (2, 0, 1)))
                for name, a in self.arrays.items()}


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
    loop = _ClosedLoop(model)
    n_steps, every = settings.n_steps, settings.record_every
    start = inputs.chunk(0, 0)
    angle = start.reference[0][0].T if initial_angle_rad is None else initial_angle_rad
    velocity = start.reference[1][0].T if initial_velocity_rad_s is None else initial_velocity_rad_s
    state = _initial_state(model, angle, velocity, _batch_size(model, start, angle, velocity))
    recorder = _Recorder(n_steps // every + 1, state.shape[1])
    with np.errstate(over="ignore", invalid="ignore"):  # divergence is reported below instead
        _integrate(loop, inputs, state, settings, recorder)
    outputs = recorder.batch_first()
    model.observer.check_condition(model.nominal,
                                   float(np.abs(outputs["velocity_rad_s"][..., 1]).max()))
    return SimulationResult(time_s=np.arange(n_steps // every + 1) * every * settings.step_s,
                            joint_names=model.plant.joint_names, **outputs)


def _integrate(loop: _ClosedLoop, inputs: _Inputs, state: np.ndarray,
               settings: SimulationSettings, recorder: _Recorder) -> None:
    """Classical RK4 with a fixed step, recording the outputs of every `record_every`-th step."""
    n_steps, every, step = settings.n_steps, settings.record_every, settings.step_s
    for n in range(n_steps + 1):
        if n % CHUNK_STEPS == 0:
            _check_finite(state, n * step)
            chunk_start = n
            stages = inputs.chunk(n, min(n + CHUNK_STEPS, n_steps))
        k = 2 * (n - chunk_start)
        slope1, signals = loop.derivative(state, stages.at(k))
        if n % every == 0:
            recorder.record(n // every, signals)
        if n == n_steps:
            break
        slope2 = loop.derivative(state + 0.5 * step * slope1, stages.at(k + 1))[0]
        slope3 = loop.derivative(state + 0.5 * step * slope2, stages.at(k + 1))[0]
        slope4 = loop.derivative(state + step * slope3, stages.at(k + 2))[0]
        state = state + (step / 6.0) * (slope1 + 2.0 * (slope2 + slope3) + slope4)
    _check_finite(state, n_steps * step)


class _StageInputs(NamedTuple):
    """Inputs on the half-step grid of one chunk; `at(k)` gives half-step k of the chunk."""

    times_s: np.ndarray
    reference: list[np.ndarray]
    human: list[np.ndarray] | None
    interaction_nm: list[np.ndarray] | None

    def at(self, k: int) -> _Stage:
        return _Stage(float(self.times_s[k]), (self.reference[0][k], self.reference[1][k],
                                               self.reference[2][k]),
                      None if self.human is None else (self.human[0][k], self.human[1][k]),
                      None if self.interaction_nm is None else self.interaction_nm[0][k])


@dataclass(frozen=True, eq=False)
class _Inputs:
    """The run's trajectories: reference, and human or interaction torque (or neither)."""

    reference: Trajectory
    human: Trajectory | None
    interaction: Trajectory | None
    step_s: float

    def chunk(self, start_step: int, stop_step: int) -> _StageInputs:
        """Inputs at the RK4 stage times t_n, t_n + h/2, t_n + h of steps start..stop."""
        times = np.arange(2 * start_step, 2 * stop_step + 1) * (0.5 * self.step_s)
        return _StageInputs(times, _joint_first(self.reference.evaluate(times, 2)),
                            None if self.human is None
                            else _joint_first(self.human.evaluate(times, 1)),
                            None if self.interaction is None
                            else _joint_first(self.interaction.evaluate(times, 0)))


def _joint_first(values: list[np.ndarray]) -> list[np.ndarray]:
    """(time, batch, 2) -> (time, 2, batch), so that [k] is a joint-first stage input."""
    return [np.ascontiguousarray(np.swapaxes(v, 1, 2)) for v in values]


class SimulationDivergedError(ArithmeticError):
    """The state left the floating-point range: the step is too long for the loop's rates."""


def _check_finite(state: np.ndarray, time_s: float) -> None:
    if not np.all(np.isfinite(state)):
        raise SimulationDivergedError(
            f"the simulation diverged before t = {time_s:g} s: use a shorter step_s, or gains "
            "that suit this chain (TrackingModel.for_chain scales the paper's)")


def _batch_size(model: TrackingModel, first: _StageInputs, angle_rad: np.ndarray,
                velocity_rad_s: np.ndarray) -> int:
    """The batch implied by the inputs', initial state's and parameters' leading dimensions."""
    shapes = [first.reference[0].shape[2:], np.shape(angle_rad)[:-1],
              np.shape(velocity_rad_s)[:-1]]
    shapes += [] if first.human is None else [first.human[0].shape[2:]]
    shapes += [] if first.interaction_nm is None else [first.interaction_nm[0].shape[2:]]
    shapes += [np.shape(getattr(model.plant, f.name)) for f in fields(TwoLinkParams)
               if f.name.startswith("phi")]
    shapes += [np.shape(getattr(model.admittance, f.name))[:-1] for f in fields(Admittance)
               if f.init]
    shapes.append(np.shape(model.observer.gain))
    return int(np.prod(np.broadcast_shapes(*shapes), dtype=int))


def _initial_state(model: TrackingModel, angle_rad: np.ndarray, velocity_rad_s: np.ndarray,
                   n_batch: int) -> np.ndarray:
    """Angles and velocities, z = -p(th') so that d-hat(0) = 0, and no correction."""
    state = np.zeros((10, n_batch))
    state[ANGLE] = np.broadcast_to(angle_rad, (n_batch, 2)).T
    state[VELOCITY] = np.broadcast_to(velocity_rad_s, (n_batch, 2)).T
    state[OBSERVER] = -model.observer.auxiliary(state[VELOCITY])
    return state
