"""The compiled time loop (tennis_coach/control/kernel.py) against a plain numpy RK4 of the same
model built from the numpy equations (dynamics, smc, observer, admittance), chunking, the path
for a disturbance that is a Python callable, and one compiled signature for all kinds of input."""

import importlib
from dataclasses import fields, replace

import numpy as np
import pytest

from tennis_coach.control import (ACTIVE, PAPER_REFERENCE, ConstantTorque,
                                  CoulombViscousFriction, FunctionTrajectory,
                                  SimulationDivergedError, SimulationResult, SimulationSettings,
                                  SlidingModeController, TrackingModel, TwoLinkParams, kernel,
                                  simulate)
from tennis_coach.control.dynamics import ModelTerms, Posture
from tennis_coach.control.smc import MismatchBounds

# the module, which the package's `simulate` (the function) hides
simulate_module = importlib.import_module("tennis_coach.control.simulate")

LEG = TwoLinkParams.from_segments((0.43, 0.45), 75.0, chain="leg")
CHAINS = TwoLinkParams.stack([TwoLinkParams(), LEG])
START = np.array([[0.6, -0.3], [0.5, -0.2]])  # off the reference: e, s and the switching matter
FIVE_STEPS = SimulationSettings(duration_s=0.005, step_s=0.001)


def _human(times_s: np.ndarray) -> np.ndarray:
    return PAPER_REFERENCE.evaluate(times_s, 0)[0][:, 0] + np.array([0.05, -0.1])


def _interaction(times_s: np.ndarray) -> np.ndarray:
    return np.column_stack((2.0 * np.sin(times_s), np.full_like(times_s, -1.5)))


def _friction_as_a_callable(time_s, angle_rad, velocity_rad_s):
    return CoulombViscousFriction()(time_s, angle_rad, velocity_rad_s) + 0.5 * angle_rad


CASES = {
    "saturation, eq. 31, human, friction": (
        dict(controller=SlidingModeController()), CoulombViscousFriction(), "human"),
    "sign, fixed gamma, interaction torque, constant d": (
        dict(controller=SlidingModeController(switching="sign", switching_gain_nm=(4.0, 2.0))),
        ConstantTorque((3.0, -2.0)), "interaction"),
    "sign, observer off, callable d": (
        dict(controller=SlidingModeController(switching="sign"),
             observer=replace(TrackingModel().observer, enabled=False)),
        _friction_as_a_callable, None),
}


def _model(case: str) -> TrackingModel:
    overrides, disturbance, _ = CASES[case]
    base = TrackingModel.for_chain(CHAINS, admittance=ACTIVE)
    return replace(base, disturbance=disturbance, **overrides)


def _run(case: str, settings: SimulationSettings = FIVE_STEPS) -> SimulationResult:
    inputs = {"human": {"human": _human}, "interaction": {"interaction_torque": _interaction},
              None: {}}[CASES[case][2]]
    return simulate(_model(case), PAPER_REFERENCE, settings=settings, initial_angle_rad=START,
                    **inputs)


def _numpy_rk4(case: str, settings: SimulationSettings) -> dict[str, np.ndarray]:
    """The documented loop in plain numpy, joint-first (2, batch), recording every step."""
    model, kind = _model(case), CASES[case][2]
    mismatch = MismatchBounds.between(model.plant, model.nominal)

    def derivative(time_s: float, x: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        angle, velocity, z, correction, correction_rate = np.split(x, 5)
        at = np.array([time_s])
        reference, reference_velocity, reference_acc = (
            v[0].T for v in PAPER_REFERENCE.evaluate(at, 2))
        if kind == "human":
            human = (v[0].T for v in FunctionTrajectory(_human).evaluate(at, 1))
            interaction = model.coupling.torque(*human, angle, velocity)
        elif kind == "interaction":
            interaction = np.broadcast_to(_interaction(at).T, angle.shape)
        else:
            interaction = np.zeros_like(angle)
        correction_acc = model.admittance.acceleration(correction, correction_rate, interaction)
        desired = (reference + correction, reference_velocity + correction_rate,
                   reference_acc + correction_acc)
        posture = Posture.of(angle)
        nominal = ModelTerms.at(model.nominal, posture)
        estimate = model.observer.estimate(z, velocity)
        torque, sliding = model.controller.torque(nominal, angle, velocity, desired, estimate,
                                                  mismatch)
        d = np.broadcast_to(model.disturbance(time_s, angle.T, velocity.T), angle.T.shape).T
        acc = ModelTerms.at(model.plant, posture).forward_dynamics(velocity, torque + d)
        z_rate = model.observer.state_derivative(nominal, velocity, torque, estimate)
        signals = {"reference_rad": reference, "desired_rad": desired[0], "angle_rad": angle,
                   "velocity_rad_s": velocity, "error_rad": desired[0] - angle,
                   "sliding_rad_s": sliding, "torque_nm": torque, "disturbance_nm": d,
                   "estimate_nm": estimate,
                   "lumped_disturbance_nm": nominal.inverse_dynamics(velocity, acc) - torque,
                   "interaction_nm": interaction}
        return np.concatenate((velocity, acc, z_rate, correction_rate, correction_acc)), signals

    h, n_steps = settings.step_s, settings.n_steps
    velocity = PAPER_REFERENCE.evaluate(np.zeros(1), 1)[1][0].T * np.ones((1, 2))
    x = np.concatenate((START.T, velocity, -model.observer.auxiliary(velocity),
                        np.zeros((4, 2))))
    records = []
    for n in range(n_steps + 1):
        k1, signals = derivative(n * h, x)
        records.append(signals)
        if n == n_steps:
            break
        k2 = derivative((n + 0.5) * h, x + 0.5 * h * k1)[0]
        k3 = derivative((n + 0.5) * h, x + 0.5 * h * k2)[0]
        k4 = derivative((n + 1) * h, x + h * k3)[0]
        x = x + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    return {name: np.stack([np.broadcast_to(r[name], x[:2].shape).T for r in records], axis=1)
            for name in records[0]}


@pytest.mark.parametrize("case", list(CASES))
def test_kernel_equals_a_plain_numpy_rk4_for_five_steps(case):
    result = _run(case)
    expected = _numpy_rk4(case, FIVE_STEPS)
    assert result.time_s.size == 6
    for name, values in expected.items():
        actual = getattr(result, name)
        assert actual.shape == values.shape == (2, 6, 2)
        scale = max(np.abs(values).max(), 1e-300)
        assert np.abs(actual - values).max() <= 1e-12 * scale, name
    assert np.abs(result.sliding_rad_s).min() > 0  # the switching law was exercised


@pytest.mark.parametrize("case", list(CASES))
def test_chunk_boundaries_do_not_change_the_result(case, monkeypatch):
    settings = SimulationSettings(duration_s=0.05, record_every=3)
    whole = _run(case, settings)
    monkeypatch.setattr(simulate_module, "CHUNK_SAMPLES", 14)  # 7 steps per chunk
    chunked = _run(case, settings)
    for item in fields(SimulationResult):
        if item.name != "joint_names":
            assert np.array_equal(getattr(chunked, item.name), getattr(whole, item.name))


def test_a_callable_disturbance_gives_what_the_kernel_computes_itself():
    settings = SimulationSettings(duration_s=0.2)
    in_kernel = simulate(TrackingModel(), PAPER_REFERENCE, settings=settings)
    friction = CoulombViscousFriction()
    called = simulate(TrackingModel(disturbance=lambda t, a, v: friction(t, a, v)),
                      PAPER_REFERENCE, settings=settings)
    assert np.array_equal(called.angle_rad, in_kernel.angle_rad)
    assert np.array_equal(called.estimate_nm, in_kernel.estimate_nm)


def test_divergence_with_a_callable_disturbance_is_reported_too():
    with pytest.raises(SimulationDivergedError, match="for_chain"):
        simulate(TrackingModel(plant=LEG, disturbance=_friction_as_a_callable), PAPER_REFERENCE,
                 settings=SimulationSettings(duration_s=0.5))


def test_every_kind_of_input_uses_one_compiled_kernel():
    """Argument types are normalised (C-contiguous, writeable float64), so the kernel compiles
    once: a second signature would cost the compile time again."""
    for case in CASES:
        _run(case)
    times = np.linspace(0.0, 0.1, 11)
    samples = np.stack([PAPER_REFERENCE.evaluate(times, 0)[0][:, 0]] * 3)
    simulate(TrackingModel(), (times, samples), settings=SimulationSettings(duration_s=0.1))
    assert len(kernel.integrate.signatures) == 1
    assert len(kernel.derivatives.signatures) == 1
