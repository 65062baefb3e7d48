"""Attitude-level setpoints: what the attitude loop flies (flight-core frame, SI).

* :class:`AttitudeSetpoint`: an offboard attitude or body-rate command (SET_ATTITUDE_TARGET,
  converted at the MAVLink boundary).
* :class:`AttitudeSource`: anything that fills the attitude reference each step
  (layout :mod:`autopilot.controllers.attitude`): offboard attitude here, the Altitude and
  Stabilized stick modes in :mod:`autopilot.sticks`.

Thrust travels normalised, 0..1, as PX4's clients send it. PX4 passes it to the mixer
unscaled and learns where hover is; here the map is piecewise linear through the hover
point instead, 0 → 0 N, ``MPC_THR_HOVER`` → m g, 1 → all four rotors at Ω_max, so that a
client that sends ``MPC_THR_HOVER`` hovers on any airframe (with Table I and
``MPC_THR_HOVER = 0.5`` the map is within 1 % of the plain linear one: full thrust is
2.01 m g).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from sim_bridge.state import PHI, PSI, THETA, VZ, Z
from sim_bridge.vehicle import VehicleParams

from .controllers.attitude import (
    A_P,
    A_PHI,
    A_PSI,
    A_Q,
    A_R,
    A_THETA,
    A_THRUST,
    A_VZ,
    A_Z,
    F_RATES,
    F_YAW_RATE,
)
from .motion import _wrap


def thrust_newtons(thrust: float, hover: float, vehicle: VehicleParams) -> float:
    """Normalised thrust 0..1 → collective thrust U1 (N), through the hover point."""
    mg = vehicle.mass * vehicle.gravity
    full = 4.0 * vehicle.k_f * vehicle.omega_max**2
    t = min(max(float(thrust), 0.0), 1.0)
    if t <= hover:
        return mg * t / hover
    return mg + (full - mg) * (t - hover) / (1.0 - hover)


def thrust_normalised(u1: float, hover: float, vehicle: VehicleParams) -> float:
    """The inverse of :func:`thrust_newtons` (for telemetry), clamped to 0..1."""
    mg = vehicle.mass * vehicle.gravity
    full = 4.0 * vehicle.k_f * vehicle.omega_max**2
    if u1 <= mg:
        return max(0.0, hover * u1 / mg)
    return min(1.0, hover + (1.0 - hover) * (u1 - mg) / (full - mg))


@dataclass
class AttitudeSetpoint:
    t: float  # simulation time it is meant for, s
    euler: tuple | None = None  # (φ, θ, ψ) rad, flight core; None: attitude ignored, rates flown
    rates: tuple = (None, None, None)  # (p, q, r) rad/s, body FLU; None = not given
    thrust: float | None = None  # normalised 0..1; None: keep the last (or hover)


class AttitudeSource(ABC):
    """Fills the attitude reference each step."""

    thrust_norm = 0.0  # the normalised thrust asked for (NaN: altitude control), for telemetry

    @abstractmethod
    def fill(self, t: float, aref, x) -> None:
        """Write the attitude reference at ``t`` into ``aref``; ``x`` is the vehicle's state."""


class OffboardAttitude(AttitudeSource):
    """An offboard attitude or body-rate setpoint, held between arrivals (yaw moves on with
    its yaw-rate feed-forward, at most ``horizon`` s)."""

    def __init__(self, x, hover: float, vehicle: VehicleParams, horizon: float = 1.0) -> None:
        self.hover = hover
        self.vehicle = vehicle
        self.horizon = horizon
        self.sp: AttitudeSetpoint | None = None
        self.hold = (float(x[PHI]), float(x[THETA]), float(x[PSI]))
        self.thrust_norm = hover

    def update(self, sp: AttitudeSetpoint) -> None:
        if sp.thrust is not None:
            self.thrust_norm = sp.thrust
        self.sp = sp

    def fill(self, t, aref, x):
        sp = self.sp
        aref[:] = 0.0
        flags = 0
        if sp is None:
            aref[A_PHI], aref[A_THETA], aref[A_PSI] = self.hold
        else:
            p, q, r = ((v if v is not None else 0.0) for v in sp.rates)
            aref[A_P], aref[A_Q], aref[A_R] = p, q, r
            if sp.euler is None:
                flags = F_RATES | F_YAW_RATE
            else:
                tau = min(max(t - sp.t, 0.0), self.horizon)
                aref[A_PHI], aref[A_THETA] = sp.euler[0], sp.euler[1]
                aref[A_PSI] = _wrap(sp.euler[2] + r * tau)
        aref[A_THRUST] = thrust_newtons(self.thrust_norm, self.hover, self.vehicle)
        aref[A_Z], aref[A_VZ] = x[Z], x[VZ]
        aref[9] = flags


def quaternion_to_euler(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX Euler angles (roll, pitch, yaw) of a unit quaternion, in its own frames."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def aref_euler(aref) -> np.ndarray:
    return np.array([aref[A_PHI], aref[A_THETA], aref[A_PSI]])
