"""Sliding-mode controller (eqs. 25, 29, 31) against hand-computed values."""

import math

import numpy as np
import pytest

from tennis_coach.control import MismatchBounds, SlidingModeController, TwoLinkParams
from tennis_coach.control.dynamics import ModelTerms, Posture

SIMPLE = TwoLinkParams(phi1_kgm2=3.0, phi2_kgm2=1.0, phi3_kgm2=0.5, phi4_kgm=-1.0,
                       proximal_length_m=0.5, gravity_mps2=10.0)


def _column(*values: float) -> np.ndarray:
    """A joint-first vector for a batch of one, shape (2, 1)."""
    return np.array(values)[:, None]


ANGLE, VELOCITY = _column(0.3, math.pi / 2), _column(1.0, -1.0)
DESIRED = (_column(0.4, math.pi / 2 + 0.1), _column(1.5, -0.5), _column(0.2, -0.3))
ESTIMATE = _column(0.7, -0.4)
# By hand: e = (0.1, 0.1), e' = (0.5, 0.5); with K = (2, 3): s = (0.7, 0.8),
# th_d' + K e = (1.7, -0.2), th_d'' + K e' = (1.2, 1.2);
# H = [[3, 1], [1, 1]], C = 0.5 [[1, 0], [1, 0]].
SUM = 0.3 + math.pi / 2
GRAVITY = np.array([10.0 * math.sin(0.3) + 10.0 * math.sin(SUM), 10.0 * math.sin(SUM)])
MODEL_PART = np.array([4.8, 2.4]) + np.array([0.85, 0.85]) + GRAVITY - ESTIMATE.ravel()


def _torque(controller: SlidingModeController, mismatch: MismatchBounds | None = None):
    nominal = ModelTerms.at(SIMPLE, Posture.of(ANGLE))
    bounds = mismatch or MismatchBounds.between(SIMPLE, SIMPLE)
    torque, sliding = controller.torque(nominal, ANGLE, VELOCITY, DESIRED, ESTIMATE, bounds)
    return torque.ravel(), sliding.ravel()


def test_control_law_eq_29_with_sign_switching():
    controller = SlidingModeController(surface_gain_per_s=(2.0, 3.0), switching="sign",
                                       switching_gain_nm=(5.0, 4.0))
    torque, sliding = _torque(controller)
    assert np.allclose(sliding, [0.7, 0.8])
    assert np.allclose(torque, MODEL_PART + [5.0, 4.0])


def test_boundary_layer_saturates_s_over_phi():
    controller = SlidingModeController(surface_gain_per_s=(2.0, 3.0), switching="saturation",
                                       boundary_layer_rad_s=1.0, switching_gain_nm=(5.0, 4.0))
    assert np.allclose(_torque(controller)[0], MODEL_PART + [5.0 * 0.7, 4.0 * 0.8])
    assert np.allclose(controller.switch(np.array([-3.0, 0.25, 2.0])), [-1.0, 0.25, 1.0])


def test_switching_gain_eq_31_from_the_mismatch_bounds():
    nominal = SIMPLE.scaled(0.8)  # dPhi = (0.6, 0.2, 0.1, 0.2), d(Phi3 / a_th) = 0.2
    bounds = MismatchBounds.between(SIMPLE, nominal)
    assert np.allclose(bounds.inertia_kgm2, (0.8, 0.3, 0.2))
    assert np.allclose(bounds.gravity_nm.ravel(), [4.0, 2.0])
    controller = SlidingModeController(surface_gain_per_s=(2.0, 3.0),
                                       disturbance_bound_nm=(1.0, 1.0))
    gamma = controller.switching_gain(bounds, VELOCITY, _column(1.7, -0.2), _column(1.2, 1.2))
    hip = 0.8 * 1.2 + 0.3 * 1.2 + 0.1 * (1.0 * 1.7 + 0.0 * 0.2) + 4.0 + 1.0
    knee = 0.3 * 1.2 + 0.2 * 1.2 + 0.1 * 1.0 * 1.7 + 2.0 + 1.0
    assert np.allclose(gamma.ravel(), [hip, knee])


def test_exact_model_gives_zero_mismatch():
    bounds = MismatchBounds.between(SIMPLE, SIMPLE)
    assert np.allclose(bounds.inertia_kgm2, 0.0) and np.allclose(bounds.gravity_nm, 0.0)


@pytest.mark.parametrize("kwargs", [{"switching": "tanh"}, {"surface_gain_per_s": (0.0, 1.0)},
                                    {"boundary_layer_rad_s": 0.0},
                                    {"switching_gain_nm": (-1.0, 1.0)}])
def test_bad_controller_settings_are_rejected(kwargs):
    with pytest.raises(ValueError):
        SlidingModeController(**kwargs)
