"""Two-link Lagrange dynamics H(th) th'' + C(th, th') th' + G(th) = T + d (eq. 24).

Angles: theta1 is the proximal joint (hip or shoulder), the angle of the proximal segment from the
downward vertical; theta2 is the distal joint (knee or elbow), relative to the proximal segment.
With the paper's reference (theta1 in [-0.09, 1.22] rad, theta2 in [-1.62, -0.23] rad) that is hip
flexion positive and knee flexion negative.

Model (the paper gives H only, eq. 32; C and G are the standard forms consistent with it):

    H = [[Phi1 + 2 Phi3 cos th2, Phi2 + Phi3 cos th2],
         [Phi2 + Phi3 cos th2,   Phi2             ]]                           (eq. 32)
    C = Phi3 sin th2 [[-th2', -(th1' + th2')],
                      [ th1',  0            ]]    (Christoffel symbols of H)
    G = g [-Phi4 sin th1 + m sin(th1 + th2),  m sin(th1 + th2)],  m = Phi3 / a_th

Reading of Phi4 and a_th (the paper only lists their values): Phi3 = m2 a_th l_c2 for a distal
segment of mass m2 whose centre of mass is l_c2 from the distal joint and a proximal segment of
length a_th, so the distal gravity moment is m2 l_c2 = Phi3 / a_th; Phi4 is the coefficient of
g cos th1 in the potential energy V = g (Phi4 cos th1 - m cos(th1 + th2)), i.e.
Phi4 = -(m1 l_c1 + m2 a_th), negative as in the paper. With this C, H' - 2C is skew-symmetric
(the property eq. 27 uses). H is symmetric positive definite for every th2 iff Phi2 > 0,
Phi1 > Phi2 and (Phi1 - Phi2) Phi2 > Phi3^2 (the factorisation of eq. 37).

The module-level functions take joint-last arrays (..., 2); `ModelTerms`, which the controller
and observer classes use, works on joint-first arrays (2, ...). The simulator's compiled kernel
(`kernel.py`) has the same equations in scalar form. Parameter fields may be arrays of shape
(batch,) (`TwoLinkParams.stack`), so one simulation runs chains of different players at once.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import NamedTuple

import numpy as np

STANDARD_GRAVITY_MPS2 = 9.81
NOMINAL_SCALE = 0.8  # eq. 48: H-bar, C-bar, G-bar = 0.8 x the actual ones

# Winter, Biomechanics and Motor Control of Human Movement (4th ed., table 4.1): segment mass as a
# fraction of body mass, centre of mass and radius of gyration about it as fractions of the
# segment length (centre of mass measured from the proximal end).
ANTHROPOMETRY = {
    "thigh": (0.100, 0.433, 0.323),
    "leg_and_foot": (0.061, 0.606, 0.416),
    "upper_arm": (0.028, 0.436, 0.322),
    "forearm_and_hand": (0.022, 0.682, 0.468),
}
CHAINS = {
    "leg": (("thigh", "leg_and_foot"), ("hip", "knee")),
    "arm": (("upper_arm", "forearm_and_hand"), ("shoulder", "elbow")),
}


@dataclass(frozen=True, eq=False)
class TwoLinkParams:
    """Inertial parameters of a two-link chain; the defaults are the paper's (section 3)."""

    phi1_kgm2: float | np.ndarray = 25.68
    phi2_kgm2: float | np.ndarray = 6.91
    phi3_kgm2: float | np.ndarray = 1.32
    phi4_kgm: float | np.ndarray = -11.68
    proximal_length_m: float | np.ndarray = 0.38  # a_th
    gravity_mps2: float = STANDARD_GRAVITY_MPS2
    joint_names: tuple[str, str] = ("hip", "knee")

    def __post_init__(self) -> None:
        phi1, phi2, phi3 = (np.asarray(v) for v in (self.phi1_kgm2, self.phi2_kgm2, self.phi3_kgm2))
        if not np.all(np.asarray(self.proximal_length_m) > 0):
            raise ValueError("proximal_length_m must be positive")
        if not (np.all(phi2 > 0) and np.all(phi1 > phi2)
                and np.all((phi1 - phi2) * phi2 > phi3**2)):
            raise ValueError("H is not positive definite for every posture: need Phi2 > 0, "
                             "Phi1 > Phi2 and (Phi1 - Phi2) Phi2 > Phi3^2")

    @classmethod
    def from_segments(cls, segment_lengths_m: tuple[float, float], body_mass_kg: float,
                      chain: str = "leg", gravity_mps2: float = STANDARD_GRAVITY_MPS2
                      ) -> TwoLinkParams:
        """Parameters of a human leg (thigh, shank + foot) or arm (upper arm, forearm + hand)."""
        if chain not in CHAINS:
            raise ValueError(f"chain must be one of {sorted(CHAINS)}, not {chain!r}")
        (proximal, distal), joint_names = CHAINS[chain]
        length1, length2 = (np.asarray(v, dtype=float) for v in segment_lengths_m)
        mass1, com1, inertia1 = _segment(proximal, length1, body_mass_kg)
        mass2, com2, inertia2 = _segment(distal, length2, body_mass_kg)
        phi2 = inertia2 + mass2 * com2**2
        values = {"phi1_kgm2": inertia1 + mass1 * com1**2 + mass2 * length1**2 + phi2,
                  "phi2_kgm2": phi2, "phi3_kgm2": mass2 * length1 * com2,
                  "phi4_kgm": -(mass1 * com1 + mass2 * length1), "proximal_length_m": length1}
        return cls(gravity_mps2=gravity_mps2, joint_names=joint_names,
                   **{k: float(v) if np.ndim(v) == 0 else v for k, v in values.items()})

    @classmethod
    def stack(cls, chains: list[TwoLinkParams]) -> TwoLinkParams:
        """One parameter set whose fields are arrays of shape (batch,), for batched simulation.

        Chains with different joint names (legs and arms) are named ("proximal", "distal").
        """
        if len({c.gravity_mps2 for c in chains}) != 1:
            raise ValueError("stacked chains must share the gravity")
        names = {c.joint_names for c in chains}
        arrays = {f.name: np.array([np.asarray(getattr(c, f.name)) for c in chains], dtype=float)
                  for f in fields(cls) if f.name.startswith(("phi", "proximal"))}
        return replace(chains[0], joint_names=names.pop() if len(names) == 1
                       else ("proximal", "distal"), **arrays)

    def scaled(self, factor: float) -> TwoLinkParams:
        """The same chain with H, C and G multiplied by `factor` (the nominal model of eq. 48)."""
        return replace(self, phi1_kgm2=factor * self.phi1_kgm2, phi2_kgm2=factor * self.phi2_kgm2,
                       phi3_kgm2=factor * self.phi3_kgm2, phi4_kgm=factor * self.phi4_kgm)

    @property
    def distal_moment_kgm(self) -> float | np.ndarray:
        """m2 l_c2 = Phi3 / a_th: the distal segment's mass times its centre-of-mass distance."""
        return self.phi3_kgm2 / self.proximal_length_m


def smallest_inertia_kgm2(params: TwoLinkParams) -> float | np.ndarray:
    """The smallest eigenvalue of H over all postures (per chain for stacked parameters)."""
    distal = np.linspace(-np.pi, np.pi, 361).reshape((-1,) + (1,) * np.ndim(params.phi1_kgm2))
    angle = np.stack(np.broadcast_arrays(np.zeros_like(distal), distal), axis=-1)
    return np.linalg.eigvalsh(inertia_matrix(params, angle))[..., 0].min(axis=0)


def _segment(name: str, length_m: np.ndarray, body_mass_kg: float
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass (kg), centre-of-mass distance from the proximal joint (m), inertia about it (kg m^2)."""
    mass_fraction, com_fraction, gyration_fraction = ANTHROPOMETRY[name]
    mass_kg = mass_fraction * np.asarray(body_mass_kg, dtype=float)
    return mass_kg, com_fraction * length_m, mass_kg * (gyration_fraction * length_m) ** 2


def joint_column(values: float | tuple | np.ndarray) -> np.ndarray:
    """Per-joint (2,) or per-trajectory (batch, 2) values as joint-first (2, 1) or (2, batch)."""
    array = np.asarray(values, dtype=float)
    return array.T if array.ndim == 2 else np.broadcast_to(array, (2,))[:, None]


class Posture(NamedTuple):
    """The sines and cosines of a posture that H, C and G need (computed once for both models)."""

    sin_proximal: np.ndarray
    sin_distal: np.ndarray
    cos_distal: np.ndarray
    sin_sum: np.ndarray

    @classmethod
    def of(cls, angle_rad: np.ndarray) -> Posture:
        """From joint-first angles (2, ...)."""
        proximal, distal = angle_rad[0], angle_rad[1]
        return cls(np.sin(proximal), np.sin(distal), np.cos(distal), np.sin(proximal + distal))


class ModelTerms(NamedTuple):
    """H and G of one model at one posture, shared by the controller, the observer and the plant.

    Vectors here are joint-first, shape (2, ...) (cheap row access).
    """

    params: TwoLinkParams
    posture: Posture
    inertia: tuple[np.ndarray, np.ndarray, float | np.ndarray]  # (H11, H12, H22); H22 = Phi2
    gravity_nm: np.ndarray

    @classmethod
    def at(cls, params: TwoLinkParams, posture: Posture) -> ModelTerms:
        coupling = params.phi3_kgm2 * posture.cos_distal
        inertia = (params.phi1_kgm2 + 2.0 * coupling, params.phi2_kgm2 + coupling, params.phi2_kgm2)
        distal = (params.gravity_mps2 * params.distal_moment_kgm) * posture.sin_sum
        proximal = distal - (params.gravity_mps2 * params.phi4_kgm) * posture.sin_proximal
        return cls(params, posture, inertia, np.array((proximal, distal)))

    def inertia_times(self, vector: np.ndarray) -> np.ndarray:
        """H @ vector."""
        h11, h12, h22 = self.inertia
        return np.array((h11 * vector[0] + h12 * vector[1], h12 * vector[0] + h22 * vector[1]))

    def inertia_solve(self, vector: np.ndarray) -> np.ndarray:
        """H^-1 @ vector, in closed form for the symmetric 2 x 2 matrix."""
        h11, h12, h22 = self.inertia
        det = h11 * h22 - h12 * h12
        return np.array(((h22 * vector[0] - h12 * vector[1]) / det,
                         (h11 * vector[1] - h12 * vector[0]) / det))

    def coriolis_times(self, velocity_rad_s: np.ndarray, vector: np.ndarray) -> np.ndarray:
        """C(theta, theta') @ vector."""
        h = self.params.phi3_kgm2 * self.posture.sin_distal
        w1, w2 = velocity_rad_s[0], velocity_rad_s[1]
        return np.array((-h * (w2 * vector[0] + (w1 + w2) * vector[1]), h * w1 * vector[0]))

    def inverse_dynamics(self, velocity_rad_s: np.ndarray, acceleration_rad_s2: np.ndarray
                         ) -> np.ndarray:
        """H theta'' + C theta' + G."""
        return (self.inertia_times(acceleration_rad_s2) + self.gravity_nm
                + self.coriolis_times(velocity_rad_s, velocity_rad_s))

    def forward_dynamics(self, velocity_rad_s: np.ndarray, torque_nm: np.ndarray) -> np.ndarray:
        """theta'' = H^-1 (T - C theta' - G), with T the total torque (control + disturbance)."""
        return self.inertia_solve(
            torque_nm - self.gravity_nm - self.coriolis_times(velocity_rad_s, velocity_rad_s))


def _terms(params: TwoLinkParams, angle_rad: np.ndarray) -> ModelTerms:
    """ModelTerms for joint-last angles (..., 2)."""
    return ModelTerms.at(params, Posture.of(np.moveaxis(np.asarray(angle_rad, dtype=float), -1, 0)))


def _joint_first(vector: np.ndarray) -> np.ndarray:
    return np.moveaxis(np.asarray(vector, dtype=float), -1, 0)


def _joint_last(vector: np.ndarray) -> np.ndarray:
    return np.moveaxis(vector, 0, -1)


def inertia_matrix(params: TwoLinkParams, angle_rad: np.ndarray) -> np.ndarray:
    """H(theta) for joint-last angles (..., 2), shape (..., 2, 2)."""
    h11, h12, h22 = _terms(params, angle_rad).inertia
    h22 = np.broadcast_to(h22, h11.shape)
    return np.stack((np.stack((h11, h12), -1), np.stack((h12, h22), -1)), axis=-2)


def coriolis_matrix(params: TwoLinkParams, angle_rad: np.ndarray, velocity_rad_s: np.ndarray
                    ) -> np.ndarray:
    """C(theta, theta'), shape (..., 2, 2): column j is C @ (unit vector j)."""
    terms = _terms(params, angle_rad)
    velocity = _joint_first(velocity_rad_s)
    units = np.eye(2).reshape((2, 2) + (1,) * (velocity.ndim - 1))
    return np.stack([_joint_last(terms.coriolis_times(velocity, units[j])) for j in range(2)],
                    axis=-1)


def gravity_torque(params: TwoLinkParams, angle_rad: np.ndarray) -> np.ndarray:
    """G(theta) for joint-last angles, shape (..., 2)."""
    return _joint_last(_terms(params, angle_rad).gravity_nm)


def inverse_dynamics(params: TwoLinkParams, angle_rad: np.ndarray, velocity_rad_s: np.ndarray,
                     acceleration_rad_s2: np.ndarray) -> np.ndarray:
    """H theta'' + C theta' + G for joint-last arrays: the torque of this motion without d."""
    return _joint_last(_terms(params, angle_rad).inverse_dynamics(
        _joint_first(velocity_rad_s), _joint_first(acceleration_rad_s2)))
