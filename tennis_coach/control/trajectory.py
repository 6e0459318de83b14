"""Joint trajectories given to the simulator: reference th_r(t), human th_h(t), interaction torque.

A trajectory evaluates its values and time derivatives at any times. Values are joint-last:
(time, 2) for one trajectory shared by the whole batch, or (batch, time, 2) for one per member.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Protocol, Union

import numpy as np
from scipy.interpolate import CubicSpline


class Trajectory(Protocol):
    """Anything with `evaluate`: Sinusoid, FunctionTrajectory, SampledTrajectory or a user's."""

    def evaluate(self, times_s: np.ndarray, order: int) -> list[np.ndarray]:
        """[value, first derivative, ...] up to `order`, each of shape (time, batch or 1, 2)."""


@dataclass(frozen=True, eq=False)
class Sinusoid:
    """offset + amplitude sin(frequency t + phase) per joint, with exact derivatives.

    Fields are (2,) per joint, or (batch, 2) arrays for one sinusoid per batch member.
    """

    offset: tuple[float, float]
    amplitude: tuple[float, float]
    frequency_rad_s: tuple[float, float]
    phase_rad: tuple[float, float] = (0.0, 0.0)

    def evaluate(self, times_s: np.ndarray, order: int) -> list[np.ndarray]:
        frequency = np.asarray(self.frequency_rad_s, dtype=float)
        argument = frequency * np.asarray(times_s, dtype=float)[:, None, None] + self.phase_rad
        amplitude = np.asarray(self.amplitude, dtype=float)
        sine = np.sin(argument)
        derivatives = [np.asarray(self.offset) + amplitude * sine]
        if order >= 1:
            derivatives.append(amplitude * frequency * np.cos(argument))
        if order >= 2:
            derivatives.append(-amplitude * frequency**2 * sine)
        return derivatives


# The paper's desired trajectories:
# th1 = 0.565 + 0.655 sin(0.5 pi t), th2 = -0.925 + 0.695 cos(0.5 pi t).
PAPER_REFERENCE = Sinusoid(offset=(0.565, -0.925), amplitude=(0.655, 0.695),
                           frequency_rad_s=(0.5 * np.pi, 0.5 * np.pi), phase_rad=(0.0, 0.5 * np.pi))


@dataclass(frozen=True, eq=False)
class FunctionTrajectory:
    """A vectorised function of time; derivatives by central differences of `step_s`."""

    function: Callable[[np.ndarray], np.ndarray]
    step_s: float = 1e-4

    def evaluate(self, times_s: np.ndarray, order: int) -> list[np.ndarray]:
        times = np.asarray(times_s, dtype=float)
        values = [self._time_first(self.function(times))]
        if order >= 1:
            ahead = self._time_first(self.function(times + self.step_s))
            behind = self._time_first(self.function(times - self.step_s))
            values.append((ahead - behind) / (2.0 * self.step_s))
            values.append((ahead - 2.0 * values[0] + behind) / self.step_s**2)
        return values[: order + 1]

    @staticmethod
    def _time_first(values: np.ndarray) -> np.ndarray:
        values = np.asarray(values, dtype=float)
        return values[:, None, :] if values.ndim == 2 else np.swapaxes(values, 0, 1)


@dataclass(frozen=True, eq=False)
class SampledTrajectory:
    """Samples (e.g. measured joint angles) through a cubic spline; defined on their time span."""

    times_s: np.ndarray
    values: np.ndarray
    spline: CubicSpline = field(init=False, repr=False)

    def __post_init__(self) -> None:
        times = np.asarray(self.times_s, dtype=float)
        values = np.asarray(self.values, dtype=float)
        if values.ndim not in (2, 3) or values.shape[-1] != 2 or values.shape[-2] != times.size:
            raise ValueError("sampled trajectory values must be (time, 2) or (batch, time, 2)")
        if not np.all(np.isfinite(values)):
            raise ValueError("sampled trajectory values must be finite (fill gaps first)")
        spline_values = values[:, None, :] if values.ndim == 2 else np.swapaxes(values, 0, 1)
        object.__setattr__(self, "spline", CubicSpline(times, spline_values, axis=0))

    def evaluate(self, times_s: np.ndarray, order: int) -> list[np.ndarray]:
        times = np.asarray(times_s, dtype=float)
        span = self.spline.x[0], self.spline.x[-1]
        if times.size and (times.min() < span[0] - 1e-9 or times.max() > span[1] + 1e-9):
            raise ValueError(f"trajectory sampled over [{span[0]:g}, {span[1]:g}] s only, "
                             f"asked for [{times.min():g}, {times.max():g}] s")
        return [self.spline(times, nu) for nu in range(order + 1)]


TrajectoryLike = Union[Trajectory, Callable[[np.ndarray], np.ndarray], tuple]


def as_trajectory(source: TrajectoryLike) -> Trajectory:
    """A Trajectory from itself, a function of time, or a (times_s, values) pair of arrays."""
    if hasattr(source, "evaluate"):
        return source
    if callable(source):
        return FunctionTrajectory(source)
    times_s, values = source
    return SampledTrajectory(np.asarray(times_s, dtype=float), np.asarray(values, dtype=float))
