"""`tennis-coach simulate`: reproduce the paper's Figures 2, 3, 4 and 8-10 as PNG + CSV + JSON.

- Figure 2: the observer's estimate d-hat against the friction d and the lumped disturbance d_l
  it actually estimates (the observer runs on the nominal model);
- Figure 3: friction torque against joint velocity (eq. 49 along the run);
- Figure 4: hip and knee angle tracking, with the sgn() and observer-off variants in the JSON;
- Figures 8, 9, 10: the knee's corrected trajectory th_d when the admittance stiffness K,
  damping B or inertia M is swept while the human's knee leaves the reference.
Files: `figure_<n>.png`, `figure_<n>.csv` and `figures.json` (headline numbers), each written
to a temporary file in `outdir` and then renamed, so an interrupted run leaves no partial file.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pandas as pd

from tennis_coach.control.admittance import response_times
from tennis_coach.control.config import SWEEPS, SimulationConfig, load_config
from tennis_coach.control.simulate import (SimulationDivergedError, SimulationResult,
                                           TrackingModel, simulate)
from tennis_coach.errors import InputError
from tennis_coach.files import atomic_path, write_atomic

FIGURES = ("2", "3", "4", "8", "9", "10")
TRACKING_FIGURES = ("2", "3", "4")
SWEPT_FIELD = dict(zip(("8", "9", "10"), SWEEPS))
SWEPT_TITLE = {"8": "stiffness", "9": "damping", "10": "inertia"}
KNEE = 1
SWEPT_LABEL = {"stiffness_nm_per_rad": "K = {:g} N m/rad",
               "damping_nms_per_rad": "B = {:g} N m s/rad", "inertia_kgm2": "M = {:g} kg m^2"}


def run_figures(figure: str, outdir: Path, config_path: Path | None) -> dict[str, Any]:
    """Write the requested figure ("2" ... "10" or "all") and return its headline numbers."""
    if figure not in FIGURES + ("all",):
        raise InputError(None, f"unknown figure {figure!r} (choose from {', '.join(FIGURES)}, all)")
    config = load_config(config_path)
    outdir = Path(outdir)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(outdir, f"cannot create the output folder: {error.strerror}") from None
    wanted = FIGURES if figure == "all" else (figure,)
    try:
        headline = _make_figures(config, wanted, outdir)
    except SimulationDivergedError as error:
        raise InputError(config_path, str(error)) from None
    write_atomic(outdir / "figures.json", json.dumps(headline, indent=2) + "\n")
    return headline


def _make_figures(config: SimulationConfig, wanted: tuple[str, ...], outdir: Path
                  ) -> dict[str, Any]:
    tracking = (simulate(config.model, config.reference, settings=config.settings)
                if set(wanted) & set(TRACKING_FIGURES) else None)
    makers = {"2": _observer_figure, "3": _friction_figure, "4": _tracking_figure}
    return {f"figure_{name}": makers[name](config, tracking, outdir) if name in makers
            else _admittance_figure(config, name, outdir) for name in wanted}


def _settled(config: SimulationConfig, result: SimulationResult) -> np.ndarray:
    return result.time_s >= config.settle_s


def _rms(values: np.ndarray) -> np.ndarray:
    return np.sqrt(np.mean(values**2, axis=0))


def _observer_figure(config: SimulationConfig, result: SimulationResult, outdir: Path
                     ) -> dict[str, Any]:
    settled = _settled(config, result)
    friction, lumped, estimate = (a[0] for a in (result.disturbance_nm,
                                                 result.lumped_disturbance_nm, result.estimate_nm))
    numbers = {}
    for j, joint in enumerate(result.joint_names):
        rms_lumped = float(_rms(lumped[settled, j]))
        rms_friction = float(_rms(friction[settled, j]))
        lumped_error = float(_rms(lumped[settled, j] - estimate[settled, j]))
        friction_error = float(_rms(friction[settled, j] - estimate[settled, j]))
        numbers[joint] = {"rms_lumped_nm": rms_lumped, "rms_lumped_minus_estimate_nm": lumped_error,
                          "lumped_error_ratio": lumped_error / rms_lumped,
                          "rms_friction_nm": rms_friction,
                          "rms_friction_minus_estimate_nm": friction_error,
                          "friction_error_ratio": friction_error / rms_friction}
    table = _joint_table(result, {"friction_nm": friction, "lumped_nm": lumped,
                                  "estimate_nm": estimate})

    def draw(axes: np.ndarray) -> None:
        for j, (ax, joint) in enumerate(zip(axes, result.joint_names)):
            ax.plot(result.time_s, friction[:, j], label="friction d (eq. 49)")
            ax.plot(result.time_s, lumped[:, j], label="lumped d_l (d + model mismatch)")
            ax.plot(result.time_s, estimate[:, j], "--", label="observer estimate d-hat")
            ax.set(title=f"{joint}", xlabel="time (s)", ylabel="torque (N m)")
            ax.legend(fontsize=8)

    _save_figure(outdir, "2", "Disturbance observer (paper Figure 2)", draw, table)
    return numbers


def _friction_figure(config: SimulationConfig, result: SimulationResult, outdir: Path
                     ) -> dict[str, Any]:
    velocity, friction = result.velocity_rad_s[0], result.disturbance_nm[0]
    numbers = {joint: {"max_abs_friction_nm": float(np.abs(friction[:, j]).max()),
                       "max_abs_velocity_rad_s": float(np.abs(velocity[:, j]).max())}
               for j, joint in enumerate(result.joint_names)}
    table = _joint_table(result, {"velocity_rad_s": velocity, "friction_nm": friction})

    def draw(axes: np.ndarray) -> None:
        for j, (ax, joint) in enumerate(zip(axes, result.joint_names)):
            ax.plot(velocity[:, j], friction[:, j], ".", markersize=2)
            ax.axvline(0.0, color="grey", linewidth=0.5)
            ax.set(title=joint, xlabel="joint velocity (rad/s)", ylabel="friction torque (N m)")

    _save_figure(outdir, "3", "Friction against joint velocity (paper Figure 3)", draw, table)
    return numbers


def _tracking_figure(config: SimulationConfig, result: SimulationResult, outdir: Path
                     ) -> dict[str, Any]:
    model = config.model
    variants = {
        "saturation": replace(model, controller=replace(model.controller, switching="saturation")),
        "sign": replace(model, controller=replace(model.controller, switching="sign")),
        "saturation_observer_off": replace(
            model, controller=replace(model.controller, switching="saturation"),
            observer=replace(model.observer, enabled=False)),
    }
    configured = (model.controller.switching, model.observer.enabled)
    numbers: dict[str, Any] = {"plotted": f"{configured[0]}, observer "
                                          f"{'on' if configured[1] else 'off'}"}
    for name, variant in variants.items():
        same = (variant.controller.switching, variant.observer.enabled) == configured
        run = result if same else simulate(variant, config.reference, settings=config.settings)
        numbers[name] = _max_errors(config, run)
    desired, angle = np.degrees(result.desired_rad[0]), np.degrees(result.angle_rad[0])
    error = np.degrees(result.error_rad[0])
    table = _joint_table(result, {"desired_deg": desired, "angle_deg": angle, "error_deg": error})

    def draw(axes: np.ndarray) -> None:
        for j, (ax, joint) in enumerate(zip(axes, result.joint_names)):
            ax.plot(result.time_s, desired[:, j], label="desired th_d")
            ax.plot(result.time_s, angle[:, j], "--", label="actual th_e")
            ax.set(title=joint, xlabel="time (s)", ylabel="angle (deg)")
            twin = ax.twinx()
            twin.plot(result.time_s, error[:, j], color="tab:red", linewidth=0.7)
            twin.set_ylabel("error (deg)", color="tab:red")
            ax.legend(fontsize=8, loc="upper left")

    _save_figure(outdir, "4", "Hip and knee angle tracking (paper Figure 4)", draw, table)
    return numbers


def _max_errors(config: SimulationConfig, result: SimulationResult) -> dict[str, float]:
    errors = result.max_abs_error_deg(after_s=config.settle_s)[0]
    return {f"max_abs_{joint}_error_deg": float(e) for joint, e in zip(result.joint_names, errors)}


def _admittance_figure(config: SimulationConfig, name: str, outdir: Path) -> dict[str, Any]:
    study, field_name = config.study, SWEPT_FIELD[name]
    values = getattr(study, SWEEPS[field_name])
    labels = [SWEPT_LABEL[field_name].format(v) for v in values]
    human = _study_human(config)
    model = replace(config.model, admittance=study.sweep(field_name, values))
    settings = replace(config.settings, duration_s=study.duration_s)
    result = simulate(model, config.reference, human=human, settings=settings)
    correction = np.degrees(result.correction_rad[:, :, KNEE])
    columns = {"time_s": result.time_s,
               "reference_deg": np.degrees(result.reference_rad[0, :, KNEE]),
               "human_deg": np.degrees(human(result.time_s)[:, KNEE])}
    for i, label in enumerate(labels):
        columns[f"desired_deg ({label})"] = np.degrees(result.desired_rad[i, :, KNEE])
        columns[f"correction_deg ({label})"] = correction[i]

    def draw(axes: np.ndarray) -> None:
        top, bottom = axes
        top.plot(result.time_s, columns["reference_deg"], "k", label="reference th_r")
        top.plot(result.time_s, columns["human_deg"], "k:", label="human th_h")
        for i, label in enumerate(labels):
            top.plot(result.time_s, columns[f"desired_deg ({label})"], label=f"th_d, {label}")
            bottom.plot(result.time_s, correction[i], label=label)
        top.set(title="knee trajectory", xlabel="time (s)", ylabel="angle (deg)")
        bottom.set(title="correction th_d - th_r", xlabel="time (s)", ylabel="angle (deg)")
        top.legend(fontsize=7)
        bottom.legend(fontsize=8)

    title = f"Influence of the knee admittance {SWEPT_TITLE[name]} (paper Figure {name})"
    _save_figure(outdir, name, title, draw, pd.DataFrame(columns))
    return _sweep_numbers(config, model, result.time_s, correction, labels)


def _study_human(config: SimulationConfig) -> Callable[[np.ndarray], np.ndarray]:
    """th_h(t) of the admittance study: the reference plus the study's smooth offset."""
    def human(times_s: np.ndarray) -> np.ndarray:
        return config.reference.evaluate(times_s, 0)[0][:, 0] + config.study.human_offset(times_s)

    return human


def _sweep_numbers(config: SimulationConfig, model: TrackingModel, time_s: np.ndarray,
                   correction_deg: np.ndarray, labels: list[str]) -> dict[str, Any]:
    """Per swept value: final and static correction (alpha K_he offset / (K + alpha K_he)),
    and the times to 10 % and 90 % of the final correction after the offset's onset."""
    study = config.study
    coupling = model.coupling.stiffness_nm_per_rad[KNEE] * study.torque_gain
    stiffness = np.asarray(model.admittance.stiffness_nm_per_rad)[:, KNEE]
    static = np.degrees(study.human_offset_rad[KNEE]) * coupling / (stiffness + coupling)
    numbers = {}
    for i, label in enumerate(labels):
        start, rise = response_times(time_s, correction_deg[i], study.onset_s)
        numbers[label] = {"final_correction_deg": float(correction_deg[i, -1]),
                          "static_correction_deg": float(static[i]),
                          "time_to_10_percent_s": round(start, 9),
                          "time_to_90_percent_s": round(rise, 9)}
    return numbers


def _joint_table(result: SimulationResult, series: dict[str, np.ndarray]) -> pd.DataFrame:
    """time_s plus one column per joint and series (each series (time, 2))."""
    columns: dict[str, np.ndarray] = {"time_s": result.time_s}
    for j, joint in enumerate(result.joint_names):
        for name, values in series.items():
            columns[f"{joint}_{name}"] = values[:, j]
    return pd.DataFrame(columns)


def _save_figure(outdir: Path, name: str, title: str, draw: Callable[[np.ndarray], None],
                 table: pd.DataFrame) -> None:
    """Draw on a 1 x 2 (or 2 x 1 for admittance) grid, save PNG and CSV atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    layout = (2, 1) if name in SWEPT_FIELD else (1, 2)
    fig, axes = plt.subplots(*layout, figsize=(11, 4.5) if layout == (1, 2) else (8, 7.5))
    try:
        draw(np.atleast_1d(axes))
        fig.suptitle(title)
        fig.tight_layout()
        with atomic_path(outdir / f"figure_{name}.png") as tmp:
            fig.savefig(tmp, format="png", dpi=110)
    finally:
        plt.close(fig)
    write_atomic(outdir / f"figure_{name}.csv", table.to_csv(index=False))
