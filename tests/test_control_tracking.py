"""The paper's simulation (Figures 2 and 4): tracking bounds, observer accuracy, step convergence.

Paper parameters over 10 s; every bound is taken after the first 2 s. The step-halving run covers
2-6 s after the settling time, one full period of the reference (every friction reversal of
both joints), to keep the test set fast.
"""

from dataclasses import replace

import numpy as np
import pytest

from tennis_coach.control import (PAPER_REFERENCE, SimulationResult, SimulationSettings,
                                  TrackingModel, simulate)

SETTLE_S = 2.0
PAPER_RUN = SimulationSettings(duration_s=10.0, step_s=0.001)


def _variant(switching: str = "saturation", observer: bool = True) -> TrackingModel:
    model = TrackingModel()
    return replace(model, controller=replace(model.controller, switching=switching),
                   observer=replace(model.observer, enabled=observer))


@pytest.fixture(scope="module")
def runs() -> dict[str, SimulationResult]:
    return {
        "saturation": simulate(_variant(), PAPER_REFERENCE, settings=PAPER_RUN),
        "sign": simulate(_variant("sign"), PAPER_REFERENCE, settings=PAPER_RUN),
        "observer_off": simulate(_variant(observer=False), PAPER_REFERENCE, settings=PAPER_RUN),
        "half_step": simulate(_variant(), PAPER_REFERENCE,
                              settings=SimulationSettings(duration_s=6.0, step_s=0.0005)),
    }


def _max_errors(result: SimulationResult, until_s: float = np.inf) -> np.ndarray:
    window = (result.time_s >= SETTLE_S) & (result.time_s <= until_s)
    return np.degrees(np.abs(result.error_rad[0, window]).max(axis=0))


@pytest.mark.parametrize("variant", ["saturation", "sign"])
def test_hip_and_knee_track_within_the_bounds(runs, variant):
    hip_deg, knee_deg = _max_errors(runs[variant])
    assert hip_deg < 0.2
    assert knee_deg < 0.05


def test_switching_the_observer_off_is_clearly_worse(runs):
    with_observer, without = _max_errors(runs["saturation"]), _max_errors(runs["observer_off"])
    assert np.all(without > 3.0 * with_observer)


def _rms(values: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(values**2, axis=0))


def test_observer_estimates_the_lumped_disturbance_within_10_percent(runs):
    result = runs["saturation"]
    settled = result.time_s >= SETTLE_S
    lumped, estimate = result.lumped_disturbance_nm[0, settled], result.estimate_nm[0, settled]
    assert np.all(_rms(lumped - estimate) <= 0.10 * _rms(lumped))
    friction = result.disturbance_nm[0, settled]
    assert np.all(_rms(friction - estimate) > _rms(lumped - estimate))  # it is not the friction


def test_lumped_disturbance_is_friction_plus_model_mismatch(runs):
    result = runs["saturation"]
    model = TrackingModel()
    mismatch = result.lumped_disturbance_nm[0] - result.disturbance_nm[0]
    assert np.abs(mismatch).max() > 1.0  # the 0.8 x nominal model matters
    assert model.nominal.phi1_kgm2 == pytest.approx(0.8 * model.plant.phi1_kgm2)


def test_halving_the_step_changes_the_max_errors_by_less_than_5_percent(runs):
    full, half = _max_errors(runs["saturation"], until_s=6.0), _max_errors(runs["half_step"])
    assert np.all(np.abs(half - full) < 0.05 * full)
