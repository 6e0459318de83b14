"""The reachable target: the expert reference driven through the paper's tracking model.

For each two-link chain (both legs: hip, knee; the hitting arm: shoulder, elbow) the admitted
exoskeleton of `tennis_coach.control` tracks theta_r, the class reference time-aligned to the
student, while coupled to the student's own angles theta_h by a spring-damper (eq. 55):

    M dth'' + B dth' + K dth = alpha T_int,  theta_d = theta_r + dth           (eq. 54)
    T_int = K_he (theta_h - theta_e) + B_he (theta_h' - theta_e')              (eq. 55)

and the DOB-SMC controller (eqs. 20, 25, 29, 31) makes the chain's angle theta_e follow
theta_d. theta_e is the target this student can reach. Passive mode (stiff K) keeps it on the
reference; active mode (compliant K) lets it yield towards the student. The chain is scaled to
the student (`TwoLinkParams.from_segments`: segment lengths from the skeleton, body mass), with no
friction (a virtual chain, not the paper's exoskeleton). Both modes of all three chains run in
one batch of six trajectories. Trunk lean and shoulder tilt have no chain: their target is the
aligned reference itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tennis_coach.control import Admittance, HumanCoupling, TrackingModel, TwoLinkParams, simulate
from tennis_coach.correction.config import MODES, CorrectionConfig
from tennis_coach.control.simulate import SimulationSettings
from tennis_coach.correction.chains import CHAIN_KIND, CHAINS, CHANNELS, segment_lengths_m
from tennis_coach.correction.warping import GRID_S, RATE_HZ, fill_unknown
from tennis_coach.pose.sequence import SkeletonSequence

STEPS_PER_SAMPLE = 34  # RK4 steps per grid sample: a 0.98 ms step, the paper's 1 ms nearly


@dataclass(frozen=True)
class Targets:
    """theta_e of each mode on the grid, (N, C) degrees, and the coupling torque T_int (N, C)."""

    target_deg: dict[str, np.ndarray]
    interaction_nm: dict[str, np.ndarray]  # NaN for the channels without a chain


def reachable_targets(reference_deg: np.ndarray, student_deg: np.ndarray,
                      prepared: SkeletonSequence, config: CorrectionConfig = CorrectionConfig()
                      ) -> Targets:
    """Simulate every chain in both modes; inputs are (N, C) degrees on `GRID_S` (NaN allowed)."""
    reference = fill_unknown(reference_deg, student_deg)
    human = fill_unknown(student_deg, reference)
    plants, refs, humans = [], [], []
    for chain, joints in CHAINS.items():
        kind = CHAIN_KIND[chain]
        lengths = segment_lengths_m(prepared, kind, left=chain == "left_leg",
                                    body_height_m=config.body_height_m)
        plants.append(TwoLinkParams.from_segments(lengths, config.body_mass_kg, kind))
        columns = [CHANNELS.index(j) for j in joints]
        refs.append(np.radians(reference[:, columns]))
        humans.append(np.radians(human[:, columns]))
    # the batch is mode-major: every chain in passive mode, then every chain in active mode
    plants, refs, humans = plants * len(MODES), refs * len(MODES), humans * len(MODES)
    table = np.array([config.admittance(mode) for mode in MODES for _ in CHAINS])  # M, B, K
    model = TrackingModel.for_chain(
        TwoLinkParams.stack(plants), disturbance=None,
        admittance=Admittance(inertia_kgm2=np.repeat(table[:, :1], 2, axis=1),
                              damping_nms_per_rad=np.repeat(table[:, 1:2], 2, axis=1),
                              stiffness_nm_per_rad=np.repeat(table[:, 2:], 2, axis=1),
                              torque_gain=(config.torque_gain,) * 2),
        coupling=HumanCoupling((config.coupling_stiffness_nm_per_rad,) * 2,
                               (config.coupling_damping_nms_per_rad,) * 2))
    times = GRID_S - GRID_S[0]
    settings = SimulationSettings(duration_s=float(times[-1]),
                                  step_s=1.0 / (RATE_HZ * STEPS_PER_SAMPLE),
                                  record_every=STEPS_PER_SAMPLE)
    result = simulate(model, (times, np.stack(refs)), human=(times, np.stack(humans)),
                      settings=settings)
    return _per_mode(result.angle_rad, result.interaction_nm, reference)


def _per_mode(angle_rad: np.ndarray, interaction_nm: np.ndarray, reference_deg: np.ndarray
              ) -> Targets:
    """Unstack the batch (mode-major, then chains) into (N, C) tables per mode."""
    targets, torques = {}, {}
    k = 0
    for mode in MODES:
        target = reference_deg.copy()
        torque = np.full(reference_deg.shape, np.nan)
        for joints in CHAINS.values():
            columns = [CHANNELS.index(j) for j in joints]
            target[:, columns] = np.degrees(angle_rad[k])
            torque[:, columns] = interaction_nm[k]
            k += 1
        targets[mode], torques[mode] = target, torque
    return Targets(targets, torques)


def warm_up() -> None:
    """Load the compiled tracking-model kernel (from numba's cache) with a 2-step run."""
    times = np.array([0.0, 0.002])
    simulate(TrackingModel(), (times, np.zeros((2, 2))), human=(times, np.zeros((2, 2))),
             settings=SimulationSettings(duration_s=0.002, step_s=0.001))
