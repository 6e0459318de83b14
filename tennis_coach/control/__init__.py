"""Exoskeleton-style tracking model (paper section 3): two-link dynamics, disturbance observer,
sliding-mode control and admittance, simulated in batches. See docs/control.md.

    from tennis_coach.control import TrackingModel, TwoLinkParams, simulate, PAPER_REFERENCE
    result = simulate(TrackingModel(), PAPER_REFERENCE)
    result.max_abs_error_deg(after_s=2.0)
"""

from tennis_coach.control.admittance import ACTIVE, PASSIVE, Admittance, HumanCoupling
from tennis_coach.control.config import SimulationConfig, load_config
from tennis_coach.control.disturbance import ConstantTorque, CoulombViscousFriction, Disturbance
from tennis_coach.control.dynamics import (TwoLinkParams, coriolis_matrix, gravity_torque,
                                           inertia_matrix, inverse_dynamics)
from tennis_coach.control.observer import DisturbanceObserver, ObserverConditionWarning
from tennis_coach.control.simulate import (SimulationDivergedError, SimulationResult,
                                           SimulationSettings, TrackingModel, simulate)
from tennis_coach.control.smc import MismatchBounds, SlidingModeController
from tennis_coach.control.trajectory import (PAPER_REFERENCE, FunctionTrajectory,
                                             SampledTrajectory, Sinusoid, Trajectory)

__all__ = [
    "ACTIVE", "PASSIVE", "Admittance", "HumanCoupling",
    "SimulationConfig", "load_config",
    "ConstantTorque", "CoulombViscousFriction", "Disturbance",
    "TwoLinkParams", "coriolis_matrix", "gravity_torque", "inertia_matrix", "inverse_dynamics",
    "DisturbanceObserver", "ObserverConditionWarning",
    "SimulationDivergedError", "SimulationResult", "SimulationSettings", "TrackingModel",
    "simulate",
    "MismatchBounds", "SlidingModeController",
    "PAPER_REFERENCE", "FunctionTrajectory", "SampledTrajectory", "Sinusoid", "Trajectory",
]
