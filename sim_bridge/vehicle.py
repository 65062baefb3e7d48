"""The one vehicle description: Table I of the paper, plus the few numbers the paper leaves open.

Everything that knows a mass, an inertia or a rotor constant reads it from a
:class:`VehicleParams`; compiled kernels read the same numbers packed into a flat
float64 array (:meth:`VehicleParams.to_array`, indices ``P_*`` below).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

# Indices into the packed parameter array used by the compiled kernels.
P_MASS = 0
P_GRAVITY = 1
P_IXX = 2
P_IYY = 3
P_IZZ = 4
P_JR = 5
P_KF = 6
P_KM = 7
P_ARM = 8
P_OMEGA_MAX_SQ = 9
P_GYRO = 10  # 1.0 = rotor gyroscopic term on
P_MINV = 11  # 16 entries: inverse of the eq-9 mixer, row-major
P_SIZE = P_MINV + 16


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of one quadrotor, SI units.

    Defaults are the paper's Table I. ``omega_max`` is not in the paper: 320 rad/s
    gives a thrust-to-weight ratio of 2.01 (hover needs 225.8 rad/s).
    ``rotor_gyro`` adds the rotor gyroscopic torque J_r·Ω_r·(−q, p, 0), which eqs 6–8
    leave out; it is off by default so that the plant is exactly the paper's.
    """

    mass: float = 0.65  # kg
    arm_length: float = 0.23  # m
    ixx: float = 0.0075  # kg m^2
    iyy: float = 0.0075  # kg m^2
    izz: float = 0.0130  # kg m^2
    rotor_inertia: float = 6.0e-5  # kg m^2 (J_r)
    k_f: float = 3.13e-5  # N / (rad/s)^2
    k_m: float = 7.5e-7  # N m / (rad/s)^2
    gravity: float = 9.81  # m/s^2
    omega_max: float = 320.0  # rad/s, rotor speed limit (our choice, see docstring)
    rotor_gyro: bool = False

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "rotor_gyro":
                continue
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"vehicle parameter {f.name}={value!r}: must be a finite number")
            if value <= 0.0:
                raise ValueError(f"vehicle parameter {f.name}={value!r}: must be > 0")
        if np.linalg.cond(self.mixer()) > 1e12:
            raise ValueError(
                f"vehicle parameters k_f={self.k_f!r}, k_m={self.k_m!r}, arm_length="
                f"{self.arm_length!r}: the eq-9 mixer is singular"
            )
        if self.thrust_to_weight <= 1.0:
            raise ValueError(
                f"vehicle parameter omega_max={self.omega_max!r}: thrust-to-weight "
                f"{self.thrust_to_weight:.2f} cannot hover"
            )

    def mixer(self) -> np.ndarray:
        """Eq 9: the 4×4 matrix M with [U1..U4] = M · [Ω1²..Ω4²]."""
        kf, km, kl = self.k_f, self.k_m, self.k_f * self.arm_length
        return np.array(
            [
                [kf, kf, kf, kf],
                [0.0, kl, 0.0, -kl],
                [-kl, 0.0, kl, 0.0],
                [km, -km, km, -km],
            ]
        )

    @property
    def hover_omega(self) -> float:
        """Rotor speed (rad/s) at which four rotors carry the weight."""
        return math.sqrt(self.mass * self.gravity / (4.0 * self.k_f))

    @property
    def thrust_to_weight(self) -> float:
        return 4.0 * self.k_f * self.omega_max**2 / (self.mass * self.gravity)

    def to_array(self) -> np.ndarray:
        """Pack into the flat array the compiled kernels read (layout ``P_*``)."""
        a = np.zeros(P_SIZE)
        a[P_MASS] = self.mass
        a[P_GRAVITY] = self.gravity
        a[P_IXX] = self.ixx
        a[P_IYY] = self.iyy
        a[P_IZZ] = self.izz
        a[P_JR] = self.rotor_inertia
        a[P_KF] = self.k_f
        a[P_KM] = self.k_m
        a[P_ARM] = self.arm_length
        a[P_OMEGA_MAX_SQ] = self.omega_max**2
        a[P_GYRO] = 1.0 if self.rotor_gyro else 0.0
        a[P_MINV : P_MINV + 16] = np.linalg.inv(self.mixer()).ravel()
        return a

    def replace(self, **changes) -> VehicleParams:
        """A copy with some fields changed (validated like a new one)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise ValueError(f"unknown vehicle parameter(s): {', '.join(sorted(unknown))}")
        return VehicleParams(**{**asdict(self), **changes})
