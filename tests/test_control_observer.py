"""Disturbance observer (eqs. 20, 33, 40, 47): hand-computed values and the exponential decay of
eq. 23 under a constant disturbance with an exact model."""

import math
import warnings

import numpy as np
import pytest

from tennis_coach.control import (PAPER_REFERENCE, ConstantTorque, DisturbanceObserver,
                                  ObserverConditionWarning, SimulationSettings, Sinusoid,
                                  TrackingModel, TwoLinkParams, simulate)
from tennis_coach.control.dynamics import ModelTerms, Posture

# A chain with round numbers: at th2 = pi/2, H = [[3, 1], [1, 1]] and Phi3 sin th2 = 0.5.
SIMPLE = TwoLinkParams(phi1_kgm2=3.0, phi2_kgm2=1.0, phi3_kgm2=0.5, phi4_kgm=-1.0,
                       proximal_length_m=0.5, gravity_mps2=10.0)
ANGLE = np.array([0.3, math.pi / 2])


def test_auxiliary_vector_is_eq_33():
    observer = DisturbanceObserver(gain=2.0)
    assert np.allclose(observer.auxiliary(np.array([1.0, -1.0])), [2.0, 0.0])


def test_gain_matrix_matches_eqs_36_and_40():
    observer = DisturbanceObserver(gain=2.0)
    gain = observer.gain_matrix(SIMPLE, ANGLE)
    # eq. 36: c [[1, 0], [1, 1]] H^-1 with H^-1 = 0.5 [[1, -1], [-1, 3]]
    assert np.allclose(gain, [[1.0, -1.0], [0.0, 2.0]])
    # eq. 40: c A^-1 [[1, -1], [0, 1]] with A = [[Phi1 - Phi2, Phi3 cos th2], [., Phi2]]
    a = np.array([[2.0, 0.5 * math.cos(ANGLE[1])], [0.5 * math.cos(ANGLE[1]), 1.0]])
    assert np.allclose(gain, 2.0 * np.linalg.inv(a) @ [[1.0, -1.0], [0.0, 1.0]])


def test_state_derivative_by_hand():
    observer = DisturbanceObserver(gain=2.0)
    velocity, state, torque = np.array([1.0, -1.0]), np.array([0.5, 0.25]), np.array([2.0, 1.0])
    estimate = observer.estimate(state, velocity)
    assert np.allclose(estimate, [2.5, 0.25])  # z + c [w1, w1 + w2]
    coriolis = np.array([0.5, 0.5])  # 0.5 [[-w2, -(w1 + w2)], [w1, 0]] @ w
    distal = 10.0 * (0.5 / 0.5) * math.sin(ANGLE.sum())
    gravity = np.array([10.0 * math.sin(ANGLE[0]) + distal, distal])
    residual = coriolis + gravity - torque - estimate
    expected = np.array([residual[0] - residual[1], 2.0 * residual[1]])  # L @ residual
    nominal = ModelTerms.at(SIMPLE, Posture.of(ANGLE))
    assert np.allclose(observer.state_derivative(nominal, velocity, torque, estimate), expected)


def test_disabled_observer_estimates_nothing():
    observer = DisturbanceObserver(enabled=False)
    nominal = ModelTerms.at(SIMPLE, Posture.of(ANGLE))
    assert np.all(observer.estimate(np.ones(2), np.ones(2)) == 0)
    assert np.all(observer.state_derivative(nominal, np.ones(2), np.ones(2), np.ones(2)) == 0)


def test_estimate_error_decays_at_the_rates_of_l_for_a_constant_disturbance():
    """Eq. 23: e' = -L e. Exact model, held posture, constant d: fit each mode's rate."""
    posture = np.array([0.5, -0.9])
    hold = Sinusoid(offset=tuple(posture), amplitude=(0.0, 0.0), frequency_rad_s=(1.0, 1.0))
    torque = np.array([6.0, -4.0])
    model = TrackingModel(nominal=TwoLinkParams(), disturbance=ConstantTorque(tuple(torque)))
    result = simulate(model, hold, settings=SimulationSettings(duration_s=0.05, step_s=2e-4))
    gain = model.observer.gain_matrix(model.nominal, posture)
    rates, vectors = np.linalg.eig(gain)
    error = torque - result.estimate_nm[0]  # d_l = d for the exact model
    modes = np.abs(np.linalg.solve(vectors, error.T))  # (2, time)
    for mode, rate in zip(modes, rates):
        window = (mode < 0.5 * mode[0]) & (mode > 1e-6 * mode[0])
        fitted = -np.polyfit(result.time_s[window], np.log(mode[window]), 1)[0]
        assert fitted == pytest.approx(rate, rel=0.02)
    assert np.abs(result.angle_rad[0] - posture).max() < 1e-3  # the posture stayed held


def test_condition_47_warns_when_broken_and_is_quiet_otherwise():
    short = SimulationSettings(duration_s=0.3)
    with pytest.warns(ObserverConditionWarning, match="eq. 47"):
        simulate(TrackingModel(observer=DisturbanceObserver(gain=0.5)), PAPER_REFERENCE,
                 settings=short)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ObserverConditionWarning)
        simulate(TrackingModel(), PAPER_REFERENCE, settings=short)


def test_condition_47_uses_phi3_times_knee_speed():
    observer = DisturbanceObserver(gain=1.0)
    assert observer.check_condition(SIMPLE, distal_speed_rad_s=1.9)
    with pytest.warns(ObserverConditionWarning):
        assert not observer.check_condition(SIMPLE, distal_speed_rad_s=2.1)
