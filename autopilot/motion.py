"""Reference generators for automatic flight: hold a point, move along a line.

Each fills the controller's reference vector (layout :mod:`autopilot.reference`, flight-core
frame: x east, y north, z up) for a simulation time ``t``. Plain float math: they run every
5 ms step of the real-time vehicle.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

YAW_RATE_AUTO = 0.8  # rad/s, yaw turn rate of automatic moves (PX4's MPC_YAWRAUTO_MAX ≈ 45°/s)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Motion(ABC):
    """Base: a reference as a function of time."""

    @abstractmethod
    def fill(self, t: float, out) -> None:
        """Write the reference at time ``t`` into ``out`` (11 floats)."""

    def done(self, t: float) -> bool:
        return True

    @abstractmethod
    def target(self) -> tuple[float, float, float]:
        """Where this motion ends (m)."""


class YawTurn:
    """Yaw from ``yaw0`` to ``yaw1`` the short way at YAW_RATE_AUTO, starting at t0."""

    def __init__(self, yaw0: float, yaw1: float, t0: float) -> None:
        self.yaw0, self.t0 = yaw0, t0
        self.delta = _wrap(yaw1 - yaw0)
        self.duration = abs(self.delta) / YAW_RATE_AUTO

    def at(self, t: float) -> tuple[float, float]:
        tau = t - self.t0
        if tau >= self.duration or self.duration == 0.0:
            return _wrap(self.yaw0 + self.delta), 0.0
        rate = math.copysign(YAW_RATE_AUTO, self.delta)
        return _wrap(self.yaw0 + rate * max(tau, 0.0)), rate


class Hold(Motion):
    """Stay at a point; optionally turn to a new yaw first."""

    def __init__(self, pos, yaw: float, t0: float = 0.0, yaw_to: float | None = None) -> None:
        self.pos = (float(pos[0]), float(pos[1]), float(pos[2]))
        self.yaw = YawTurn(yaw, yaw if yaw_to is None else yaw_to, t0)

    def fill(self, t, out):
        out[0], out[1], out[2] = self.pos
        for i in range(3, 9):
            out[i] = 0.0
        out[9], out[10] = self.yaw.at(t)

    def done(self, t):
        return t - self.yaw.t0 >= self.yaw.duration

    def target(self):
        return self.pos


class LineMove(Motion):
    """Straight line from ``start`` to ``end`` with a trapezoidal speed profile.

    ``speed`` (m/s) and ``accel`` (m/s²) limit the profile; the velocity and acceleration
    of the reference are exact derivatives of its position.
    """

    def __init__(self, start, end, speed: float, accel: float, t0: float, yaw0: float, yaw1: float | None = None):
        self.start = tuple(float(v) for v in start)
        self.end = tuple(float(v) for v in end)
        d = [e - s for s, e in zip(self.start, self.end, strict=True)]
        self.length = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        self.dir = tuple(v / self.length for v in d) if self.length > 1e-9 else (0.0, 0.0, 0.0)
        self.t0 = t0
        speed, accel = max(speed, 1e-3), max(accel, 1e-3)
        t_acc = speed / accel
        if self.length < speed * t_acc:  # triangular profile
            t_acc = math.sqrt(self.length / accel)
            speed = accel * t_acc
        self.vmax, self.acc, self.t_acc = speed, accel, t_acc
        self.t_cruise = (self.length - speed * t_acc) / speed if speed > 0 else 0.0
        self.duration = 2 * t_acc + max(self.t_cruise, 0.0)
        self.yaw = YawTurn(yaw0, yaw0 if yaw1 is None else yaw1, t0)

    def _profile(self, tau: float) -> tuple[float, float, float]:
        a, ta, v = self.acc, self.t_acc, self.vmax
        if tau <= 0.0:
            return 0.0, 0.0, 0.0
        if tau < ta:
            return 0.5 * a * tau * tau, a * tau, a
        tc = self.t_cruise
        if tau < ta + tc:
            return 0.5 * a * ta * ta + v * (tau - ta), v, 0.0
        td = tau - ta - tc
        if td < ta:
            return 0.5 * a * ta * ta + v * tc + v * td - 0.5 * a * td * td, v - a * td, -a
        return self.length, 0.0, 0.0

    def fill(self, t, out):
        s, v, a = self._profile(t - self.t0)
        for i in range(3):
            out[i] = self.start[i] + self.dir[i] * s
            out[3 + i] = self.dir[i] * v
            out[6 + i] = self.dir[i] * a
        out[9], out[10] = self.yaw.at(t)

    def done(self, t):
        return t - self.t0 >= max(self.duration, self.yaw.duration)

    def target(self):
        return self.end
