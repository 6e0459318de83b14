"""Tracking-model configuration: `defaults.toml` (the paper's values) overridden by a user file.

Any problem with the user's file (TOML syntax, an unknown section or key, a wrong type or length,
a value a model rejects) raises `InputError(path, problem)`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from tennis_coach.control.admittance import Admittance, HumanCoupling
from tennis_coach.control.disturbance import CoulombViscousFriction
from tennis_coach.control.dynamics import TwoLinkParams
from tennis_coach.control.observer import DisturbanceObserver
from tennis_coach.control.simulate import SimulationSettings, TrackingModel
from tennis_coach.control.smc import SlidingModeController
from tennis_coach.control.trajectory import Sinusoid
from tennis_coach.config import load_toml
from tennis_coach.errors import InputError


# Figures 8-10: the Admittance field each one sweeps, and the study's list of values for it.
# Largest runs accepted (memory and time): 1e7 RK4 steps (10 000 s at the 1 ms default step),
# 2e6 recorded samples per trajectory.
MAX_STEPS = 10_000_000
MAX_RECORDED_SAMPLES = 2_000_000
SWEEPS = {"stiffness_nm_per_rad": "stiffness_values", "damping_nms_per_rad": "damping_values",
          "inertia_kgm2": "inertia_values"}


@dataclass(frozen=True)
class AdmittanceStudy:
    """Figures 8-10: the human's knee leaves the reference by `human_offset_rad` (a smooth step
    at `onset_s` lasting `rise_s`); one admittance parameter of the knee is swept at a time."""

    duration_s: float
    human_offset_rad: tuple[float, float]
    onset_s: float
    rise_s: float
    inertia_kgm2: float
    damping_nms_per_rad: float
    stiffness_nm_per_rad: float
    torque_gain: float
    stiffness_values: tuple[float, ...]
    damping_values: tuple[float, ...]
    inertia_values: tuple[float, ...]

    def sweep(self, name: str, knee_values: tuple[float, ...]) -> Admittance:
        """One admittance per value (fields (value, 2)): the study's, with the knee's `name`
        (an Admittance field) set to each value."""
        base = {"inertia_kgm2": self.inertia_kgm2, "damping_nms_per_rad": self.damping_nms_per_rad,
                "stiffness_nm_per_rad": self.stiffness_nm_per_rad, "torque_gain": self.torque_gain}
        knee = np.asarray(knee_values, dtype=float)
        columns = {key: np.column_stack((np.full_like(knee, value),
                                         knee if key == name else np.full_like(knee, value)))
                   for key, value in base.items()}
        return Admittance(**columns)

    def human_offset(self, times_s: np.ndarray) -> np.ndarray:
        """th_h - th_r at `times_s`, shape (time, 2): a raised-cosine step."""
        progress = np.clip((np.asarray(times_s) - self.onset_s) / self.rise_s, 0.0, 1.0)
        return 0.5 * (1.0 - np.cos(np.pi * progress))[:, None] * np.asarray(self.human_offset_rad)


@dataclass(frozen=True, eq=False)
class SimulationConfig:
    """Everything the `simulate` command needs, built from the merged TOML."""

    model: TrackingModel
    settings: SimulationSettings
    reference: Sinusoid
    settle_s: float
    study: AdmittanceStudy


def load_config(path: Path | None = None) -> SimulationConfig:
    """The defaults, overridden by the TOML file at `path` when given."""
    values = load_toml(path, "defaults.toml", "tennis_coach.control")
    try:
        return _build(values)
    except (ValueError, TypeError) as error:
        raise InputError(path, f"bad parameter value: {error}") from error


def _check_size(duration_s: float, step_s: float, record_every: int, section: str) -> None:
    """Refuse runs beyond `MAX_STEPS` RK4 steps or `MAX_RECORDED_SAMPLES` recorded samples."""
    if step_s <= 0 or record_every < 1:
        return  # SimulationSettings names these problems
    n_steps = duration_s / step_s
    if n_steps > MAX_STEPS or n_steps / record_every > MAX_RECORDED_SAMPLES:
        raise ValueError(f"[{section}] duration_s / step_s = {n_steps:.3g} steps is beyond the "
                         f"limit of {MAX_STEPS:.0e} steps and {MAX_RECORDED_SAMPLES:.0e} recorded "
                         f"samples (raise record_every or step_s, or shorten duration_s)")


def _build(values: dict[str, dict[str, Any]]) -> SimulationConfig:
    chain, control = dict(values["chain"]), values["controller"]
    nominal_scale = chain.pop("nominal_scale")
    plant = TwoLinkParams(**chain)
    controller = SlidingModeController(
        surface_gain_per_s=tuple(control["surface_gain_per_s"]), switching=control["switching"],
        boundary_layer_rad_s=control["boundary_layer_rad_s"],
        switching_gain_nm=(None if control["gain_from_eq31"]
                           else tuple(control["switching_gain_nm"])),
        disturbance_bound_nm=tuple(control["disturbance_bound_nm"]))
    model = TrackingModel(
        plant=plant, nominal=plant.scaled(nominal_scale), controller=controller,
        observer=DisturbanceObserver(**values["observer"]),
        disturbance=CoulombViscousFriction(**_tuples(values["friction"])),
        coupling=HumanCoupling(**_tuples(values["coupling"])))
    simulation = dict(values["simulation"])
    settle_s = simulation.pop("settle_s")
    _check_size(simulation["duration_s"], simulation["step_s"], simulation["record_every"],
                "simulation")
    study = values["admittance_study"]
    _check_size(study["duration_s"], simulation["step_s"], simulation["record_every"],
                "admittance_study")
    if not 0.0 <= settle_s < simulation["duration_s"]:
        raise ValueError("[simulation] settle_s must be in [0, duration_s)")
    reference = values["reference"]
    return SimulationConfig(
        model=model, settings=SimulationSettings(**simulation),
        reference=Sinusoid(offset=tuple(reference["offset_rad"]),
                           amplitude=tuple(reference["amplitude_rad"]),
                           frequency_rad_s=tuple(reference["frequency_rad_s"]),
                           phase_rad=tuple(reference["phase_rad"])),
        settle_s=settle_s, study=_study(values["admittance_study"]))


def _study(table: dict[str, Any]) -> AdmittanceStudy:
    """The study, checked by building each of its sweeps."""
    study = AdmittanceStudy(**_tuples(table))
    if not (study.rise_s > 0 and study.duration_s > study.onset_s + study.rise_s):
        raise ValueError("admittance_study needs rise_s > 0 and duration_s > onset_s + rise_s")
    for name, values in SWEEPS.items():
        study.sweep(name, getattr(study, values))
    return study


def _tuples(table: dict[str, Any]) -> dict[str, Any]:
    return {key: tuple(value) if isinstance(value, list) else value for key, value in table.items()}
