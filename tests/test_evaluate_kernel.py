"""The tracking model's batch across cores (`kernel.integrate_parallel`, `parallel=True`): the
same numbers as the serial kernel, for every kind of input, per-trajectory constants, chunks and
a diverging member."""

import importlib
from dataclasses import fields, replace

import numba
import numpy as np
import pytest

from tennis_coach.control import (ACTIVE, PAPER_REFERENCE, ConstantTorque,
                                  CoulombViscousFriction, SimulationDivergedError,
                                  SimulationResult, SimulationSettings, SlidingModeController,
                                  TrackingModel, TwoLinkParams, kernel, simulate)

simulate_module = importlib.import_module("tennis_coach.control.simulate")

# eight different chains (legs and arms, light and heavy) so that every row of the table counts
CHAINS = TwoLinkParams.stack(
    [TwoLinkParams.from_segments((0.30 + 0.02 * k, 0.32 + 0.015 * k), 50.0 + 6 * k,
                                 chain="leg" if k % 2 else "arm") for k in range(8)])
START = np.linspace([0.6, -0.3], [0.2, -0.9], 8)
SETTINGS = SimulationSettings(duration_s=0.2, record_every=3)


def _human(times_s: np.ndarray) -> np.ndarray:
    return PAPER_REFERENCE.evaluate(times_s, 0)[0][:, 0] + np.array([0.05, -0.1])


def _interaction(times_s: np.ndarray) -> np.ndarray:
    return np.column_stack((2.0 * np.sin(times_s), np.full_like(times_s, -1.5)))


CASES = {
    "saturation, eq. 31, human, friction": (
        dict(controller=SlidingModeController()), CoulombViscousFriction(), {"human": _human}),
    "sign, fixed gamma, interaction torque, constant d": (
        dict(controller=SlidingModeController(switching="sign", switching_gain_nm=(4.0, 2.0))),
        ConstantTorque((3.0, -2.0)), {"interaction_torque": _interaction}),
    "reference only, no disturbance": ({}, None, {}),
}


def _run(case: str, settings: SimulationSettings) -> SimulationResult:
    overrides, disturbance, inputs = CASES[case]
    model = replace(TrackingModel.for_chain(CHAINS, admittance=ACTIVE), disturbance=disturbance,
                    **overrides)
    return simulate(model, PAPER_REFERENCE, settings=settings, initial_angle_rad=START, **inputs)


def _assert_identical(a: SimulationResult, b: SimulationResult) -> None:
    for item in fields(SimulationResult):
        if item.name != "joint_names":
            assert np.array_equal(getattr(a, item.name), getattr(b, item.name)), item.name


@pytest.mark.parametrize("case", list(CASES))
def test_parallel_batch_is_bit_identical_to_the_serial_kernel(case):
    serial = _run(case, SETTINGS)
    assert np.unique(serial.angle_rad[:, -1, 0]).size == 8  # the members differ
    for threads in (1, 2):
        numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
        _assert_identical(serial, _run(case, replace(SETTINGS, parallel=True)))


def test_parallel_batch_across_chunks(monkeypatch):
    serial = _run("saturation, eq. 31, human, friction", SETTINGS)
    monkeypatch.setattr(simulate_module, "CHUNK_SAMPLES", 64)
    _assert_identical(serial, _run("saturation, eq. 31, human, friction",
                                   replace(SETTINGS, parallel=True)))


def test_table_matrix_holds_every_constant_once():
    tables = simulate_module._tables(TrackingModel.for_chain(CHAINS, admittance=ACTIVE), 8)
    matrix = kernel.table_matrix(tables)
    assert matrix.shape == (8, kernel.TABLE_COLUMNS)
    plant, nominal, gains, load, compliance = kernel._row_tables(matrix, 5)
    assert plant == kernel.chain_of(tables.plant, 5)
    assert nominal == kernel.chain_of(tables.nominal, 5)
    assert gains == kernel.gains_of(tables.gains, 5)
    assert load == kernel.load_of(tables.load, 5)
    assert compliance == kernel.compliance_of(tables.compliance, 5)


def test_a_diverging_member_is_reported_in_parallel_too():
    model = TrackingModel(plant=TwoLinkParams.from_segments((0.43, 0.45), 75.0, chain="leg"))
    with pytest.raises(SimulationDivergedError, match="for_chain"):
        simulate(model, PAPER_REFERENCE, settings=SimulationSettings(duration_s=0.5,
                                                                     parallel=True))
