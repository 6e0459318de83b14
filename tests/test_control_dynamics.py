"""Two-link dynamics: H symmetric positive definite, H' - 2C skew-symmetric, G from the potential
energy, anthropometric scaling and stacked parameters."""

import numpy as np
import pytest

from tennis_coach.control import (TwoLinkParams, coriolis_matrix, gravity_torque, inertia_matrix,
                                  inverse_dynamics)
from tennis_coach.control.trajectory import PAPER_REFERENCE

PAPER = TwoLinkParams()
LEG = TwoLinkParams.from_segments((0.43, 0.45), 72.0, chain="leg")
ARM = TwoLinkParams.from_segments((0.30, 0.42), 72.0, chain="arm")


def _postures(n: int = 181) -> np.ndarray:
    distal = np.linspace(-np.pi, np.pi, n)
    return np.column_stack((np.linspace(-1.0, 2.0, n), distal))


@pytest.mark.parametrize("params", [PAPER, PAPER.scaled(0.8), LEG, ARM], ids=["paper", "nominal",
                                                                             "leg", "arm"])
def test_inertia_is_symmetric_positive_definite_over_the_joint_range(params):
    inertia = inertia_matrix(params, _postures())
    assert np.allclose(inertia, np.swapaxes(inertia, -1, -2))
    assert np.linalg.eigvalsh(inertia).min() > 0


def test_inertia_matches_eq_32():
    angle = np.array([0.3, -0.7])
    c = np.cos(angle[1])
    expected = [[25.68 + 2 * 1.32 * c, 6.91 + 1.32 * c], [6.91 + 1.32 * c, 6.91]]
    assert np.allclose(inertia_matrix(PAPER, angle), expected)


@pytest.mark.parametrize("params", [PAPER, LEG], ids=["paper", "leg"])
def test_inertia_derivative_minus_twice_coriolis_is_skew_symmetric_along_a_trajectory(params):
    step_s = 1e-5
    times = np.linspace(0.0, 4.0, 41)
    angle, velocity = (v[:, 0] for v in PAPER_REFERENCE.evaluate(times, 1))
    ahead = PAPER_REFERENCE.evaluate(times + step_s, 0)[0][:, 0]
    behind = PAPER_REFERENCE.evaluate(times - step_s, 0)[0][:, 0]
    inertia_rate = (inertia_matrix(params, ahead) - inertia_matrix(params, behind)) / (2 * step_s)
    n = inertia_rate - 2.0 * coriolis_matrix(params, angle, velocity)
    scale = np.abs(n).max()
    assert scale > 0.1  # the test is not trivially zero
    assert np.abs(n + np.swapaxes(n, -1, -2)).max() < 1e-6 * scale
    x = np.random.default_rng(0).normal(size=(times.size, 2))
    assert np.abs(np.einsum("ti,tij,tj->t", x, n, x)).max() < 1e-6 * scale


def test_coriolis_is_the_christoffel_form_of_h():
    angle, velocity = np.array([0.2, -1.1]), np.array([0.7, -0.4])
    h = 1.32 * np.sin(angle[1])
    expected = [[-h * velocity[1], -h * velocity.sum()], [h * velocity[0], 0.0]]
    assert np.allclose(coriolis_matrix(PAPER, angle, velocity), expected)


@pytest.mark.parametrize("params", [PAPER, LEG, ARM], ids=["paper", "leg", "arm"])
def test_gravity_is_the_gradient_of_the_potential_energy(params):
    def potential(angle: np.ndarray) -> np.ndarray:
        return params.gravity_mps2 * (params.phi4_kgm * np.cos(angle[..., 0])
                                      - params.distal_moment_kgm * np.cos(angle.sum(-1)))

    angle, step = _postures(37), 1e-6
    gradient = np.column_stack([(potential(angle + step * e) - potential(angle - step * e))
                                / (2 * step) for e in np.eye(2)])
    assert np.allclose(gravity_torque(params, angle), gradient, atol=1e-6)


def test_gravity_vanishes_when_both_segments_hang():
    assert np.allclose(gravity_torque(PAPER, np.zeros(2)), 0.0)


def test_from_segments_uses_winter_tables():
    thigh_mass, shank_mass = 0.100 * 72.0, 0.061 * 72.0
    assert LEG.joint_names == ("hip", "knee")
    assert LEG.phi3_kgm2 == pytest.approx(shank_mass * 0.43 * 0.606 * 0.45)
    assert LEG.phi4_kgm == pytest.approx(-(thigh_mass * 0.433 * 0.43 + shank_mass * 0.43))
    assert LEG.phi2_kgm2 == pytest.approx(shank_mass * 0.45**2 * (0.416**2 + 0.606**2))
    assert ARM.joint_names == ("shoulder", "elbow")
    assert ARM.phi1_kgm2 < LEG.phi1_kgm2


def test_from_segments_rejects_unknown_chain():
    with pytest.raises(ValueError, match="chain"):
        TwoLinkParams.from_segments((0.4, 0.4), 70.0, chain="tail")


def test_parameters_that_make_h_indefinite_are_rejected():
    with pytest.raises(ValueError, match="positive definite"):
        TwoLinkParams(phi1_kgm2=2.0, phi2_kgm2=1.0, phi3_kgm2=1.5)


def test_nominal_model_is_a_scaled_copy():
    angle, velocity, acc = np.array([0.4, -0.8]), np.array([0.3, 0.9]), np.array([-1.0, 2.0])
    nominal = PAPER.scaled(0.8)
    assert np.allclose(inverse_dynamics(nominal, angle, velocity, acc),
                       0.8 * inverse_dynamics(PAPER, angle, velocity, acc))


def test_stacked_parameters_evaluate_each_chain():
    stacked = TwoLinkParams.stack([LEG, PAPER])
    angle = np.array([[0.1, -0.5], [0.9, -1.2]])
    stacked_h = inertia_matrix(stacked, angle)
    assert np.allclose(stacked_h[0], inertia_matrix(LEG, angle[0]))
    assert np.allclose(stacked_h[1], inertia_matrix(PAPER, angle[1]))


def test_stacking_legs_and_arms_names_the_joints_generically():
    assert TwoLinkParams.stack([LEG, LEG]).joint_names == ("hip", "knee")
    assert TwoLinkParams.stack([LEG, ARM]).joint_names == ("proximal", "distal")
