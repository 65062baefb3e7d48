"""Follow Me (PX4's Follow Me mode): the target's fixes, its estimate, and the reference
that keeps the vehicle at ``FLW_TGT_DST`` from it, ``FLW_TGT_HT`` up, at ``FLW_TGT_FA``.

Flight-core frame (x east, y north, z up), SI, simulation time. A fix is what a
``FOLLOW_TARGET`` message carries once the MAVLink layer has put it in this frame; the
sender's own timestamp only orders fixes (a ground station's clock is not the vehicle's),
and 0 means it has none (MAVSDK 4 always sends 0): then the arrival time is used.

The follow angle is PX4's: 0° in front of the target's course, growing clockwise seen from
above (90° its right, 180° behind). The vehicle's angle round the target moves towards it at
no more than ``FLW_TGT_MAX_VEL`` along the circle, and the reference goes through the
setpoint shaping (``MPC_*`` limits), so a target that jumps is approached, not jumped at.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim_bridge.state import X, Y

from . import shaping as S
from .motion import ShapedMotion, _wrap

MAX_TARGET_SPEED = 50.0  # m/s: a timestamped fix implying a faster target than this is impossible (ignored)
MAX_TARGET_RANGE = 10_000.0  # m from home, horizontally or vertically: a target farther away is impossible
PREDICT_MAX = 1.0  # s: the estimate is extrapolated at most this far past the last fix
MOVING = 0.3  # m/s: a slower target's course is not trusted (the offset keeps its direction)
MIN_HEIGHT = 1.0  # m above home: the lowest follow height (PX4's MINIMUM_SAFETY_ALTITUDE)
YAW_MIN_DISTANCE = 1.0  # m: closer than this to the target the heading is kept (PX4's)
SENDER_RESTART_MS = 10_000  # a timestamp this far behind the last one: the sender restarted


@dataclass
class TargetFix:
    t: float  # vehicle simulation time of arrival, s
    stamp_ms: int  # the sender's timestamp, ms
    pos: tuple[float, float, float]  # m
    vel: tuple[float, float, float] | None = None  # m/s, when the sender gives one


class TargetEstimator:
    """Position and velocity of the target: an α-β filter on the fixes, α = 1 − FLW_TGT_RS
    (0 takes each fix as it is; towards 1 it smooths more and lags more)."""

    def __init__(self) -> None:
        self.pos: list[float] | None = None
        self.vel = [0.0, 0.0, 0.0]
        self.t = -math.inf  # vehicle time of the last accepted fix
        self.stamp: int | None = None
        self.accepted = 0
        self.rejected = 0

    def reset(self) -> None:
        self.__init__()

    def offer(self, fix: TargetFix, responsiveness: float) -> str:
        """Take ``fix``; return why it was ignored ('' if taken)."""
        why = self._why_not(fix)
        if why:
            self.rejected += 1
            return why
        self.accepted += 1
        if self.pos is None:
            self.pos = list(fix.pos)
            self.vel = list(fix.vel) if fix.vel is not None else [0.0, 0.0, 0.0]
        else:
            dt = fix.t - self.t
            alpha = min(max(1.0 - float(responsiveness), 0.05), 1.0)
            beta = alpha * alpha / (2.0 - alpha)
            pred = [self.pos[i] + self.vel[i] * min(dt, PREDICT_MAX) for i in range(3)]
            err = [fix.pos[i] - pred[i] for i in range(3)]
            self.pos = [pred[i] + alpha * err[i] for i in range(3)]
            if fix.vel is not None:
                self.vel = [self.vel[i] + alpha * (fix.vel[i] - self.vel[i]) for i in range(3)]
            elif dt > 1e-3:
                self.vel = [self.vel[i] + beta * err[i] / dt for i in range(3)]
            speed = math.sqrt(sum(v * v for v in self.vel))
            if speed > MAX_TARGET_SPEED:
                self.vel = [v * MAX_TARGET_SPEED / speed for v in self.vel]
        self.t = fix.t
        self.stamp = fix.stamp_ms
        return ""

    def _why_not(self, fix: TargetFix) -> str:
        if not all(math.isfinite(v) for v in fix.pos):
            return "position is not a number"
        if fix.vel is not None and not all(math.isfinite(v) and abs(v) <= MAX_TARGET_SPEED for v in fix.vel):
            return f"velocity beyond {MAX_TARGET_SPEED:g} m/s"
        if max(math.hypot(fix.pos[0], fix.pos[1]), abs(fix.pos[2])) > MAX_TARGET_RANGE:
            return f"more than {MAX_TARGET_RANGE / 1000:g} km from home"
        if self.pos is None:
            return ""
        # 0: no timestamp (MAVSDK 4 sends 0). Without one, order and speed cannot be judged: a
        # client re-sending the last position just before a new one is not a jump.
        if fix.stamp_ms <= 0 or not self.stamp:
            return ""
        if fix.stamp_ms <= self.stamp and self.stamp - fix.stamp_ms < SENDER_RESTART_MS:
            return f"stale (timestamp {fix.stamp_ms} ms not after the last one, {self.stamp} ms)"
        if fix.stamp_ms > self.stamp:
            dt = (fix.stamp_ms - self.stamp) / 1000.0
            jump = math.dist(fix.pos, self.pos)
            if jump > MAX_TARGET_SPEED * dt + 5.0:
                return f"moved {jump:.0f} m in {dt:.2f} s (more than {MAX_TARGET_SPEED:g} m/s)"
        return ""

    def age(self, t: float) -> float:
        """Simulation time since the last accepted fix (inf if none)."""
        return t - self.t

    def at(self, t: float):
        """(position, velocity) predicted for ``t``, or (None, None) with no fix yet."""
        if self.pos is None:
            return None, None
        tau = min(max(t - self.t, 0.0), PREDICT_MAX)
        return [self.pos[i] + self.vel[i] * tau for i in range(3)], list(self.vel)


class FollowMotion(ShapedMotion):
    """The reference of Follow Me. ``settings()`` returns (distance m, height m, angle deg,
    altitude mode, max tangential speed m/s) each step, so a parameter set acts at once.
    With no fix yet it holds where it began and waits."""

    def __init__(self, est: TargetEstimator, settings, home_z: float, x, ref_now, limits, dt: float) -> None:
        super().__init__(limits, x, dt, last=ref_now)
        self.est = est
        self.settings = settings
        self.home_z = float(home_z)
        self.hold = (float(ref_now[0]), float(ref_now[1]), float(ref_now[2]))
        self.yaw = float(ref_now[9])
        self.course: float | None = None
        self.angle: float | None = None  # where the vehicle is round the target (rad, from east anticlockwise)
        self.t_last: float | None = None

    def command(self, t, x):
        c = self.shaper.cmd
        c[:] = 0.0
        c[S.C_YAW_MODE] = S.YAW_ANGLE
        p, v = self.est.at(t)
        if p is None:
            c[S.C_P : S.C_P + 3] = self.hold
            c[S.C_YAW] = self.yaw
            return
        dist, height, fa_deg, alt_mode, vmax = self.settings()
        dt = 0.0 if self.t_last is None else max(t - self.t_last, 0.0)
        self.t_last = t
        px, py = float(x[X]), float(x[Y])
        if math.hypot(v[0], v[1]) > MOVING:
            self.course = math.atan2(v[1], v[0])
        if self.angle is None:
            self.angle = math.atan2(py - p[1], px - p[0]) if math.hypot(px - p[0], py - p[1]) > 0.5 else math.pi
        if self.course is None:  # a still target: keep the side the vehicle is on
            self.course = _wrap(self.angle + math.radians(fa_deg))
        want = _wrap(self.course - math.radians(fa_deg))
        step = (vmax / max(dist, 0.5)) * dt
        err = _wrap(want - self.angle)
        self.angle = _wrap(self.angle + max(-step, min(step, err)))
        gx, gy = p[0] + dist * math.cos(self.angle), p[1] + dist * math.sin(self.angle)
        gz = (p[2] if alt_mode == 2 else self.home_z) + height
        gz = max(gz, self.home_z + MIN_HEIGHT)
        c[S.C_P], c[S.C_P + 1], c[S.C_P + 2] = gx, gy, gz
        c[S.C_V], c[S.C_V + 1] = v[0], v[1]
        c[S.C_V + 2] = v[2] if alt_mode == 2 and gz > self.home_z + MIN_HEIGHT else 0.0
        c[S.C_FF] = 1.0
        if math.hypot(p[0] - px, p[1] - py) > YAW_MIN_DISTANCE:
            self.yaw = math.atan2(p[1] - py, p[0] - px)
        c[S.C_YAW] = self.yaw

    def goal(self):
        """Where the vehicle is meant to be now (m), for telemetry; None with no fix."""
        return None if self.est.pos is None else tuple(float(v) for v in self.shaper.cmd[S.C_P : S.C_P + 3])
