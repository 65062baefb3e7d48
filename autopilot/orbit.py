"""Orbit (PX4's Orbit mode, ``MAV_CMD_DO_ORBIT``): fly to the circle, then round it.

Flight-core frame (x east, y north, z up, yaw ψ from east anticlockwise), SI, simulation
time. Direction as MAVLink gives it: a positive radius (times the sign of the velocity) is
**clockwise** seen from above; here that is a negative angular rate about z up.

The approach is an automatic move (brake first if moving, then a straight line at
``MPC_XY_CRUISE`` to the nearest point of the circle at the orbit's altitude, facing the
centre, as PX4). On the circle the tangential speed ramps from what it is to the commanded
one at ``TANGENTIAL_ACC``; position, velocity and acceleration of the reference are exact
derivatives of each other, so the laws fly it as a trajectory. Yaw follows
``ORBIT_YAW_BEHAVIOUR`` and never steps: it turns at most at ``MPC_YAWRAUTO_MAX``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .motion import Motion, _wrap

RADIUS_MIN = 1.0  # m (PX4's FlightTaskOrbit _radius_min)
DEFAULT_SPEED = 1.0  # m/s: PX4's orbit velocity when none is given
TANGENTIAL_SHARE = 0.5  # of MPC_ACC_HOR: the ramp of the tangential speed (the rest is for the turn)
ON_CIRCLE_XY, ON_CIRCLE_Z = 0.5, 0.5  # m: a reference this close to the circle is on it

# ORBIT_YAW_BEHAVIOUR (MAVLink common.xml)
YAW_TO_CENTER, YAW_HOLD_INITIAL, YAW_UNCONTROLLED, YAW_TANGENT, YAW_RC, YAW_UNCHANGED = range(6)
YAW_NAMES = {
    YAW_TO_CENTER: "front to the centre",
    YAW_HOLD_INITIAL: "initial heading",
    YAW_UNCONTROLLED: "uncontrolled",
    YAW_TANGENT: "front along the circle",
    YAW_RC: "yaw stick",
}


@dataclass
class OrbitSpec:
    """What is flown: centre (m), altitude (m, z up), radius (m, > 0), speed (m/s, signed:
    positive clockwise seen from above, MAVLink's sense), yaw behaviour, and how far to go
    round (rad; 0 = until another mode is chosen)."""

    cx: float
    cy: float
    z: float
    radius: float
    speed: float
    yaw_mode: int = YAW_TO_CENTER
    turns: float = 0.0

    @property
    def clockwise(self) -> bool:
        return self.speed >= 0.0

    def on_circle(self, x: float, y: float, z: float) -> bool:
        return abs(math.hypot(x - self.cx, y - self.cy) - self.radius) < ON_CIRCLE_XY and abs(z - self.z) < ON_CIRCLE_Z


class YawSlew:
    """A yaw reference that follows a wanted yaw (and its rate) at no more than ``rate_max``
    rad/s: what keeps a change of heading source (orbit start, ROI set or cleared) from
    stepping the yaw."""

    def __init__(self, yaw: float, rate_max: float) -> None:
        self.yaw = float(yaw)
        self.rate_max = max(float(rate_max), 1e-3)
        self.t: float | None = None
        self.tracking = False

    def step(self, t: float, want: float, want_rate: float = 0.0) -> tuple[float, float]:
        dt = 0.0 if self.t is None else max(t - self.t, 0.0)
        self.t = t
        err = _wrap(want - self.yaw)
        reach = self.rate_max * dt
        if abs(err) <= max(reach, 1e-9) or (dt == 0.0 and abs(err) < 1e-6):
            self.yaw, rate = _wrap(want), float(want_rate)
            self.tracking = True
        else:
            rate = math.copysign(self.rate_max, err)
            self.yaw = _wrap(self.yaw + rate * dt)
            self.tracking = False
        return self.yaw, rate


class CircleMotion(Motion):
    """Round the circle of ``spec`` from angle ``theta0`` (rad, from east anticlockwise) and
    anticlockwise speed ``u0`` (m/s) at ``t0``, the speed ramping at ``acc`` (m/s²) to the
    spec's. ``yaw_source(t, px, py, theta, omega)`` gives the wanted yaw and rate."""

    def __init__(self, spec: OrbitSpec, theta0: float, u0: float, t0: float, acc: float, slew: YawSlew, yaw_of) -> None:
        self.spec = spec
        self.theta0, self.u0, self.t0 = float(theta0), float(u0), float(t0)
        self.u1 = -spec.speed  # anticlockwise-positive
        self.acc = max(float(acc), 1e-3)
        self.t_ramp = abs(self.u1 - self.u0) / self.acc
        self.slew = slew
        self.yaw_of = yaw_of
        self.theta = self.theta0
        self.u = self.u0

    def _at(self, t: float) -> tuple[float, float, float]:
        """Angle travelled (rad), speed (m/s, anticlockwise) and its rate at ``t``."""
        tau = max(t - self.t0, 0.0)
        r = self.spec.radius
        a = math.copysign(self.acc, self.u1 - self.u0) if self.t_ramp > 0 else 0.0
        if tau < self.t_ramp:
            return (self.u0 * tau + 0.5 * a * tau * tau) / r, self.u0 + a * tau, a
        s_ramp = self.u0 * self.t_ramp + 0.5 * a * self.t_ramp**2
        return (s_ramp + self.u1 * (tau - self.t_ramp)) / r, self.u1, 0.0

    def travelled(self, t: float) -> float:
        return abs(self._at(t)[0])

    def fill(self, t, out, x):
        sp = self.spec
        dtheta, u, du = self._at(t)
        th = self.theta0 + dtheta
        c, s = math.cos(th), math.sin(th)
        r = sp.radius
        out[0], out[1], out[2] = sp.cx + r * c, sp.cy + r * s, sp.z
        out[3], out[4], out[5] = -u * s, u * c, 0.0
        cent = u * u / r
        out[6], out[7], out[8] = -cent * c - du * s, -cent * s + du * c, 0.0
        self.theta, self.u = th, u
        want, rate = self.yaw_of(t, out[0], out[1], th, u / r)
        out[9], out[10] = self.slew.step(t, want, rate)

    def done(self, t):
        return self.spec.turns > 0 and self.travelled(t) >= self.spec.turns

    def target(self):
        return (
            self.spec.cx + self.spec.radius * math.cos(self.theta),
            self.spec.cy + self.spec.radius * math.sin(self.theta),
            self.spec.z,
        )


class Orbit(Motion):
    """Approach (``approach``, a Motion that ends on the circle; None if already on it), then
    the circle. ``stick_yaw_rate()`` is the pilot's yaw-stick rate (rad/s) for ``YAW_RC``."""

    def __init__(
        self,
        spec: OrbitSpec,
        approach: Motion | None,
        t: float,
        yaw: float,
        acc: float,
        yaw_rate_max: float,
        start: tuple[float, float] | None = None,
        stick_yaw_rate=lambda: 0.0,
    ) -> None:
        self.spec = spec
        self.approach = approach
        self.acc = acc
        self.initial_heading = float(yaw)
        self.slew = YawSlew(yaw, yaw_rate_max)
        self.stick_yaw_rate = stick_yaw_rate
        self.circle: CircleMotion | None = None
        self._free_yaw = float(yaw)
        if approach is None:
            theta, u0 = start if start is not None else (0.0, 0.0)
            self.circle = CircleMotion(spec, theta, u0, t, acc, self.slew, self._yaw_want)

    @property
    def on_circle(self) -> bool:
        return self.circle is not None

    def _yaw_want(self, t, px, py, theta, omega):
        m = self.spec.yaw_mode
        if m == YAW_HOLD_INITIAL:
            return self.initial_heading, 0.0
        if m == YAW_TANGENT:
            return _wrap(theta + math.copysign(math.pi / 2, omega if omega != 0 else -self.spec.speed)), omega
        if m == YAW_UNCONTROLLED:
            return self.slew.yaw, 0.0
        if m == YAW_RC:
            rate = float(self.stick_yaw_rate())
            dt = 0.0 if self.slew.t is None else max(t - self.slew.t, 0.0)
            return _wrap(self.slew.yaw + rate * dt), rate
        return _wrap(theta + math.pi), omega  # front to the centre

    def fill(self, t, out, x):
        if self.circle is None:
            self.approach.fill(t, out, x)
            self.slew.yaw, self.slew.t = float(out[9]), t
            if self.approach.done(t):
                sp = self.spec
                theta = math.atan2(out[1] - sp.cy, out[0] - sp.cx)
                self.circle = CircleMotion(sp, theta, 0.0, t, self.acc, self.slew, self._yaw_want)
            return
        self.circle.fill(t, out, x)

    def done(self, t):
        return self.circle is not None and self.circle.done(t)

    def target(self):
        return self.circle.target() if self.circle is not None else self.approach.target()

    def state(self) -> tuple[float, float] | None:
        """(angle, anticlockwise speed) on the circle, for continuing round it; None if approaching."""
        return None if self.circle is None else (self.circle.theta, self.circle.u)


def circle_point_nearest(spec: OrbitSpec, x: float, y: float) -> tuple[float, float, float]:
    """The point of the circle nearest (x, y), at the orbit's altitude (east of the centre if
    (x, y) is the centre)."""
    dx, dy = x - spec.cx, y - spec.cy
    d = math.hypot(dx, dy)
    ux, uy = (dx / d, dy / d) if d > 1e-6 else (1.0, 0.0)
    return spec.cx + spec.radius * ux, spec.cy + spec.radius * uy, spec.z


def check_speed(radius: float, speed: float, vmax: float, acc_max: float) -> str:
    """Why ``speed`` (m/s) cannot be flown on ``radius`` (m), or ''."""
    if abs(speed) > vmax:
        return f"velocity {abs(speed):g} m/s above MPC_XY_VEL_MAX {vmax:g} m/s"
    if speed * speed >= acc_max * radius:
        return (
            f"velocity {abs(speed):g} m/s on a {radius:g} m radius needs {speed * speed / radius:.2f} m/s² "
            f"(MPC_ACC_HOR {acc_max:g}): at most {math.sqrt(acc_max * radius) * 0.99:.2f} m/s"
        )
    return ""
