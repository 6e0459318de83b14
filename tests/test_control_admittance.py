"""Admittance (eqs. 50-55, Figures 8-10) on the knee: steady state alpha T / K and the effect
of K, B and M on the corrected trajectory."""

from dataclasses import replace

import numpy as np
import pytest

from tennis_coach.control import (ACTIVE, PAPER_REFERENCE, PASSIVE, Admittance,
                                  SimulationSettings, TrackingModel, load_config, simulate)
from tennis_coach.control.admittance import response_times

KNEE = 1
STUDY = replace(load_config().study, duration_s=2.5)
SHORT = SimulationSettings(duration_s=STUDY.duration_s)


def _human(times_s: np.ndarray) -> np.ndarray:
    return PAPER_REFERENCE.evaluate(times_s, 0)[0][:, 0] + STUDY.human_offset(times_s)


def _knee_corrections(field_name: str, values: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Time and the knee correction th_d - th_r (rad) for each swept value, in one batch."""
    model = TrackingModel(admittance=STUDY.sweep(field_name, values))
    result = simulate(model, PAPER_REFERENCE, human=_human, settings=SHORT)
    return result.time_s, result.correction_rad[:, :, KNEE]


def test_constant_interaction_torque_settles_at_alpha_t_over_k():
    admittance = Admittance(inertia_kgm2=(1.0, 1.0), damping_nms_per_rad=(20.0, 20.0),
                            stiffness_nm_per_rad=(100.0, 80.0), torque_gain=(1.0, 0.5))
    torque = np.array([0.0, 6.0])
    model = TrackingModel(admittance=admittance)
    result = simulate(model, PAPER_REFERENCE, settings=SimulationSettings(duration_s=2.5),
                      interaction_torque=lambda t: np.broadcast_to(torque, (len(t), 2)))
    expected = admittance.steady_state_correction(torque)
    assert expected[KNEE] == pytest.approx(0.5 * 6.0 / 80.0)
    assert result.correction_rad[0, -1] == pytest.approx(expected, abs=2e-6)
    assert np.abs(result.error_rad[0, -500:]).max() < 1e-4  # the chain follows th_d


def test_larger_knee_stiffness_gives_a_smaller_adjustment():
    _, correction = _knee_corrections("stiffness_nm_per_rad", STUDY.stiffness_values)
    final = np.abs(correction[:, -1])
    assert np.all(np.diff(final) < 0)


def test_larger_knee_damping_gives_a_slower_adjustment():
    time_s, correction = _knee_corrections("damping_nms_per_rad", STUDY.damping_values)
    rise = [response_times(time_s, c, STUDY.onset_s)[1] for c in correction]
    assert np.all(np.diff(rise) > 0)


def test_larger_knee_inertia_gives_a_slower_start():
    time_s, correction = _knee_corrections("inertia_kgm2", STUDY.inertia_values)
    start = [response_times(time_s, c, STUDY.onset_s)[0] for c in correction]
    assert np.all(np.diff(start) > 0)


def test_passive_mode_leads_and_active_mode_yields():
    presets = (PASSIVE, ACTIVE)
    both = Admittance(**{name: np.array([getattr(p, name) for p in presets])
                         for name in ("inertia_kgm2", "damping_nms_per_rad",
                                      "stiffness_nm_per_rad", "torque_gain")})
    result = simulate(TrackingModel(admittance=both), PAPER_REFERENCE, human=_human,
                      settings=SHORT)
    share = result.correction_rad[:, -1, KNEE] / STUDY.human_offset_rad[KNEE]
    coupling = TrackingModel().coupling.stiffness_nm_per_rad[KNEE]
    static = [coupling / (p.stiffness_nm_per_rad[KNEE] + coupling) for p in presets]
    assert share == pytest.approx(static, rel=1e-3)
    assert share[0] < 0.02 and 0.6 < share[1] < 0.8  # passive: led along th_r; active: yields


def test_admittance_is_off_without_human_or_interaction_torque():
    result = simulate(TrackingModel(admittance=ACTIVE), PAPER_REFERENCE,
                      settings=SimulationSettings(duration_s=0.2))
    assert np.all(result.correction_rad == 0) and np.all(result.interaction_nm == 0)
