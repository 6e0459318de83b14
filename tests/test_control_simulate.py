"""The batched simulator's API: inputs, batches, stacked chains, result arrays and DataFrame."""

import numpy as np
import pytest

from tennis_coach.control import (PAPER_REFERENCE, SampledTrajectory, SimulationDivergedError,
                                  SimulationSettings, TrackingModel, TwoLinkParams, simulate)

SHORT = SimulationSettings(duration_s=0.5)


def test_result_arrays_and_dataframe():
    result = simulate(TrackingModel(), PAPER_REFERENCE,
                      settings=SimulationSettings(duration_s=0.5, record_every=10))
    assert result.time_s.shape == (51,) and result.time_s[-1] == pytest.approx(0.5)
    assert result.angle_rad.shape == result.estimate_nm.shape == (1, 51, 2)
    frame = result.to_dataframe()
    assert len(frame) == 51
    for column in ("trajectory", "time_s", "hip_angle_rad", "knee_error_rad", "hip_torque_nm",
                   "knee_estimate_nm", "hip_lumped_disturbance_nm", "knee_interaction_nm",
                   "hip_sliding_rad_s", "knee_desired_rad", "hip_disturbance_nm"):
        assert column in frame
    assert np.allclose(frame["knee_error_rad"], result.error_rad[0, :, 1])


def test_batch_members_match_separate_runs():
    starts = np.array([[0.6, -0.25], [0.5, -0.2]])
    batch = simulate(TrackingModel(), PAPER_REFERENCE, settings=SHORT, initial_angle_rad=starts)
    for i, start in enumerate(starts):
        alone = simulate(TrackingModel(), PAPER_REFERENCE, settings=SHORT, initial_angle_rad=start)
        assert np.allclose(batch.angle_rad[i], alone.angle_rad[0], atol=1e-12)
        assert np.allclose(batch.torque_nm[i], alone.torque_nm[0], atol=1e-9)


LEG = TwoLinkParams.from_segments((0.43, 0.45), 75.0, chain="leg")
SMALL_LEG = TwoLinkParams.from_segments((0.36, 0.38), 48.0, chain="leg")
ARM = TwoLinkParams.from_segments((0.30, 0.42), 75.0, chain="arm")


def test_stacked_chains_of_different_players_in_one_batch():
    chains = (LEG, SMALL_LEG)
    batch = simulate(TrackingModel.for_chain(TwoLinkParams.stack(list(chains))), PAPER_REFERENCE,
                     settings=SHORT)
    for i, chain in enumerate(chains):
        alone = simulate(TrackingModel.for_chain(chain), PAPER_REFERENCE, settings=SHORT)
        assert np.allclose(batch.torque_nm[i], alone.torque_nm[0], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("chain", [LEG, ARM], ids=["leg", "arm"])
def test_a_human_chain_tracks_with_the_scaled_paper_gains(chain):
    result = simulate(TrackingModel.for_chain(chain), PAPER_REFERENCE,
                      settings=SimulationSettings(duration_s=2.0))
    assert np.all(result.max_abs_error_deg(after_s=0.5) < 0.05)


def test_unscaled_paper_gains_on_a_human_leg_diverge_with_a_clear_error():
    with pytest.raises(SimulationDivergedError, match="for_chain"):
        simulate(TrackingModel(plant=LEG), PAPER_REFERENCE, settings=SHORT)


def test_sampled_reference_per_member_matches_the_function():
    times = np.linspace(0.0, 0.5, 51)
    samples = PAPER_REFERENCE.evaluate(times, 0)[0][:, 0]
    per_member = np.stack([samples, samples + [0.05, 0.0]])
    result = simulate(TrackingModel(), (times, per_member), settings=SHORT)
    exact = simulate(TrackingModel(), PAPER_REFERENCE, settings=SHORT)
    assert result.reference_rad.shape[0] == 2
    assert np.abs(result.reference_rad[0] - exact.reference_rad[0]).max() < 1e-6
    assert np.allclose(result.reference_rad[1, :, 0] - result.reference_rad[0, :, 0], 0.05)


def test_user_disturbance_function_is_applied():
    def load(time_s, angle_rad, velocity_rad_s):
        return np.array([2.0 * np.sin(time_s), -1.0])

    result = simulate(TrackingModel(disturbance=load), PAPER_REFERENCE, settings=SHORT)
    assert np.allclose(result.disturbance_nm[0, :, 0], 2.0 * np.sin(result.time_s))
    assert np.allclose(result.disturbance_nm[0, :, 1], -1.0)


def test_without_disturbance_the_lumped_term_is_the_model_mismatch_only():
    result = simulate(TrackingModel(disturbance=None), PAPER_REFERENCE, settings=SHORT)
    assert np.all(result.disturbance_nm == 0)
    assert np.abs(result.lumped_disturbance_nm).max() > 1.0


def test_human_and_interaction_torque_are_exclusive():
    with pytest.raises(ValueError, match="either"):
        simulate(TrackingModel(), PAPER_REFERENCE, human=PAPER_REFERENCE,
                 interaction_torque=lambda t: np.zeros((len(t), 2)), settings=SHORT)


def test_sampled_trajectory_refuses_times_outside_its_samples():
    times = np.linspace(0.0, 0.2, 21)
    trajectory = SampledTrajectory(times, np.zeros((21, 2)))
    with pytest.raises(ValueError, match="sampled over"):
        simulate(TrackingModel(), trajectory, settings=SHORT)


@pytest.mark.parametrize("kwargs", [{"step_s": 0.0}, {"duration_s": 0.0001},
                                    {"record_every": 0}])
def test_bad_settings_are_rejected(kwargs):
    with pytest.raises(ValueError):
        SimulationSettings(**kwargs)
