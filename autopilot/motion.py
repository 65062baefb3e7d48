"""Reference generators for automatic flight: hold a point, brake to a stop, move along a line.

Each fills the controller's reference vector (layout :mod:`autopilot.reference`, flight-core
frame: x east, y north, z up) for a simulation time ``t``, given the vehicle's state ``x``
(layout :mod:`sim_bridge.state`; motions that shape from the vehicle's motion read it).
Plain float math: they run every 5 ms step of the real-time vehicle.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from . import shaping as S


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Motion(ABC):
    """Base: a reference as a function of time."""

    @abstractmethod
    def fill(self, t: float, out, x) -> None:
        """Write the reference at time ``t`` into ``out`` (11 floats); ``x`` is the vehicle's state."""

    def done(self, t: float) -> bool:
        return True

    @abstractmethod
    def target(self) -> tuple[float, float, float]:
        """Where this motion ends (m)."""

    def axis_modes(self) -> tuple[int, int, int]:
        """Per axis, what is commanded (:mod:`autopilot.shaping` ``AXIS_*``): position here."""
        return (S.AXIS_POSITION,) * 3


class ShapedMotion(Motion):
    """A motion whose reference the setpoint shaper makes: a subclass says, each step, what
    to command (``command`` fills ``self.shaper.cmd``, layout :mod:`autopilot.shaping`)."""

    def __init__(self, limits: np.ndarray, x, dt: float, last=None) -> None:
        self.shaper = S.Shaper(limits, x)
        self.dt = dt
        self._last = np.zeros(11) if last is None else np.array(last, dtype=float)

    @abstractmethod
    def command(self, t: float, x) -> None:
        """Set the shaper's command for time ``t``."""

    def fill(self, t, out, x):
        self.command(t, x)
        self.shaper.step(x, self.dt, out)
        self._last[:] = out

    def done(self, t):
        return False

    def target(self):
        return tuple(self._last[0:3])

    def axis_modes(self) -> tuple[int, int, int]:
        """Position on each axis, unless it is flown on velocity or acceleration alone."""
        return tuple(int(self.shaper.cmd[S.C_MODE + i]) for i in range(3))


class YawTurn:
    """Yaw from ``yaw0`` to ``yaw1`` the short way at ``rate`` rad/s (``MPC_YAWRAUTO_MAX``), from t0."""

    def __init__(self, yaw0: float, yaw1: float, t0: float, rate: float) -> None:
        self.yaw0, self.t0, self.rate = yaw0, t0, max(float(rate), 1e-3)
        self.delta = _wrap(yaw1 - yaw0)
        self.duration = abs(self.delta) / self.rate

    def at(self, t: float) -> tuple[float, float]:
        tau = t - self.t0
        if tau >= self.duration or self.duration == 0.0:
            return _wrap(self.yaw0 + self.delta), 0.0
        rate = math.copysign(self.rate, self.delta)
        return _wrap(self.yaw0 + rate * max(tau, 0.0)), rate


class Hold(Motion):
    """Stay at a point; optionally turn to a new yaw first."""

    def __init__(self, pos, yaw: float, t0: float = 0.0, yaw_to: float | None = None, yaw_rate: float = 1.0) -> None:
        self.pos = (float(pos[0]), float(pos[1]), float(pos[2]))
        self.yaw = YawTurn(yaw, yaw if yaw_to is None else yaw_to, t0, yaw_rate)

    def fill(self, t, out, x):
        out[0], out[1], out[2] = self.pos
        for i in range(3, 9):
            out[i] = 0.0
        out[9], out[10] = self.yaw.at(t)

    def done(self, t):
        return t - self.yaw.t0 >= self.yaw.duration

    def target(self):
        return self.pos


class BrakeHold(ShapedMotion):
    """Brake from the vehicle's motion to a stop within the shaping limits, then hold there (PX4's Hold).

    While braking the reference is a velocity one (zero, approached at the jerk and
    acceleration limits) with the vehicle's own position, so nothing pulls the vehicle
    back to where the mode began; once stopped the point reached is held.
    """

    STOPPED = 0.05  # m/s: the reference's speed below which the position is locked

    def __init__(self, x, yaw: float, limits: np.ndarray, dt: float) -> None:
        super().__init__(limits, x, dt)
        self.hold_at = None
        c = self.shaper.cmd
        c[:] = 0.0
        c[S.C_MODE : S.C_MODE + 3] = S.AXIS_VELOCITY
        c[S.C_YAW] = float(yaw)

    def command(self, t, x):
        st, c = self.shaper.st, self.shaper.cmd
        if self.hold_at is None and math.sqrt(sum(st[S.S_V + i] ** 2 for i in range(3))) < self.STOPPED:
            self.hold_at = tuple(float(st[S.S_P + i]) for i in range(3))
            c[S.C_MODE : S.C_MODE + 3] = S.AXIS_POSITION
            c[S.C_P : S.C_P + 3] = self.hold_at

    def done(self, t):
        return self.hold_at is not None

    def target(self):
        return self.hold_at if self.hold_at is not None else tuple(self._last[0:3])


class Then(Motion):
    """Brake first (``first``, a :class:`BrakeHold`), then fly the motion ``make(t)`` builds once
    the vehicle has stopped: an automatic move never starts from rest while the vehicle is
    still moving (a Land or Return commanded at 10 m/s would otherwise be a 10 m/s step)."""

    def __init__(self, first: Motion, make) -> None:
        self.first, self.make, self.next = first, make, None

    def fill(self, t, out, x):
        if self.next is None and self.first.done(t):
            self.next = self.make(t)
        (self.next or self.first).fill(t, out, x)

    def done(self, t):
        return self.next is not None and self.next.done(t)

    def target(self):
        return (self.next or self.first).target()

    def axis_modes(self):
        return (self.next or self.first).axis_modes()


class LineMove(Motion):
    """Straight line from ``start`` to ``end``, rest to rest, on a jerk-limited speed profile.

    ``speed`` (m/s), ``accel`` (m/s²) and ``jerk`` (m/s³, PX4's ``MPC_JERK_AUTO``; ``inf``: a
    trapezoid) limit the profile; the velocity and acceleration of the reference are exact
    derivatives of its position, and the acceleration is continuous when ``jerk`` is finite
    (a step in it is a step in the attitude the laws are asked for, which an acceleration
    feed-forward passes on at once). ``yaw_rate`` (rad/s) turns the heading to ``yaw1``.
    """

    def __init__(
        self,
        start,
        end,
        speed: float,
        accel: float,
        t0: float,
        yaw0: float,
        yaw1: float | None = None,
        yaw_rate: float = 1.0,
        jerk: float = math.inf,
    ):
        self.start = tuple(float(v) for v in start)
        self.end = tuple(float(v) for v in end)
        d = [e - s for s, e in zip(self.start, self.end, strict=True)]
        self.length = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
        self.dir = tuple(v / self.length for v in d) if self.length > 1e-9 else (0.0, 0.0, 0.0)
        self.t0 = t0
        speed, accel = max(speed, 1e-3), max(accel, 1e-3)
        self.jerk = max(jerk, 1e-3)
        if self.length <= 1e-9:
            speed = 0.0
        elif speed * self._ramp(speed, accel)[3] > self.length:  # the speed is never reached: find the top
            lo, hi = 0.0, speed
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if mid * self._ramp(mid, accel)[3] <= self.length else (lo, mid)
            speed = lo
        self.vmax = speed
        self.t_jerk, self.a_peak, self.t_mid, self.t_acc = self._ramp(speed, accel)
        self.t_cruise = max(0.0, (self.length - speed * self.t_acc) / speed) if speed > 0 else 0.0
        self.duration = 2 * self.t_acc + self.t_cruise
        self.yaw = YawTurn(yaw0, yaw0 if yaw1 is None else yaw1, t0, yaw_rate)

    def _ramp(self, v: float, a: float) -> tuple[float, float, float, float]:
        """From rest to ``v``: jerk time, peak acceleration, time at the peak, whole duration."""
        if v <= 0.0:
            return 0.0, a, 0.0, 0.0
        if math.isinf(self.jerk):
            return 0.0, a, v / a, v / a
        if v * self.jerk >= a * a:  # the acceleration limit is reached
            tj = a / self.jerk
            return tj, a, v / a - tj, v / a + tj
        tj = math.sqrt(v / self.jerk)
        return tj, self.jerk * tj, 0.0, 2.0 * tj

    def _speed_up(self, tau: float) -> tuple[float, float, float]:
        """Distance, speed and acceleration ``tau`` s into the ramp from rest to ``vmax``."""
        j, tj, ap, tm = self.jerk, self.t_jerk, self.a_peak, self.t_mid
        if tau <= 0.0:
            return 0.0, 0.0, 0.0
        if tau < tj:
            return j * tau**3 / 6.0, 0.5 * j * tau * tau, j * tau
        v1 = 0.5 * ap * tj
        s1 = ap * tj * tj / 6.0
        if tau < tj + tm:
            u = tau - tj
            return s1 + v1 * u + 0.5 * ap * u * u, v1 + ap * u, ap
        v2, s2 = v1 + ap * tm, s1 + v1 * tm + 0.5 * ap * tm * tm
        w = min(tau - tj - tm, tj)
        if math.isinf(j):  # a trapezoid: no jerk phases
            return s2, v2, 0.0
        return s2 + v2 * w + 0.5 * ap * w * w - j * w**3 / 6.0, v2 + ap * w - 0.5 * j * w * w, ap - j * w

    def _profile(self, tau: float) -> tuple[float, float, float]:
        if tau <= 0.0:
            return 0.0, 0.0, 0.0
        if tau >= self.duration:
            return self.length, 0.0, 0.0
        if tau < self.t_acc:
            return self._speed_up(tau)
        if tau < self.t_acc + self.t_cruise:
            return 0.5 * self.vmax * self.t_acc + self.vmax * (tau - self.t_acc), self.vmax, 0.0
        s, v, a = self._speed_up(self.duration - tau)  # braking is the ramp run backwards
        return self.length - s, v, -a

    def fill(self, t, out, x):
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
