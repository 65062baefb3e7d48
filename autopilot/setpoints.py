"""Offboard setpoints (flight-core frame) and the reference they imply between arrivals.

A setpoint may carry, per axis, a position, a velocity and an acceleration, and a yaw and
a yaw rate; what it does not carry is held. Between two setpoints the reference moves on
with the last velocity and acceleration (exactly integrated), so a 50 Hz stream of a
smooth trajectory tracks as well as the 200 Hz control loop does.
"""

from __future__ import annotations

from dataclasses import dataclass

from .motion import Motion, _wrap


@dataclass
class Setpoint:
    t: float  # simulation time of arrival, s
    pos: tuple = (None, None, None)  # m, x east / y north / z up; None = not given
    vel: tuple = (None, None, None)  # m/s
    acc: tuple = (None, None, None)  # m/s²
    yaw: float | None = None  # rad (flight-core convention)
    yaw_rate: float | None = None  # rad/s


class SetpointFollower(Motion):
    """The reference of offboard flight. ``horizon`` caps the extrapolation (s)."""

    def __init__(self, ref_now, horizon: float = 1.0) -> None:
        # Anchor: where each axis was when the last setpoint came (continuity).
        self.anchor_p = [float(ref_now[0]), float(ref_now[1]), float(ref_now[2])]
        self.anchor_yaw = float(ref_now[9])
        self.sp: Setpoint | None = None
        self.horizon = horizon
        self._last = list(ref_now)

    def update(self, sp: Setpoint) -> None:
        cur = self._last
        for i in range(3):
            self.anchor_p[i] = sp.pos[i] if sp.pos[i] is not None else cur[i]
        self.anchor_yaw = sp.yaw if sp.yaw is not None else cur[9]
        self.sp = sp

    def fill(self, t, out):
        sp = self.sp
        if sp is None:
            for i in range(3):
                out[i] = self.anchor_p[i]
            for i in range(3, 9):
                out[i] = 0.0
            out[9], out[10] = self.anchor_yaw, 0.0
        else:
            tau = min(max(t - sp.t, -self.horizon), self.horizon)  # < 0 for a setpoint stamped ahead
            for i in range(3):
                v = sp.vel[i] or 0.0
                a = sp.acc[i] or 0.0
                out[i] = self.anchor_p[i] + v * tau + 0.5 * a * tau * tau
                out[3 + i] = v + a * tau
                out[6 + i] = a
            rate = sp.yaw_rate or 0.0
            out[9] = _wrap(self.anchor_yaw + rate * tau)
            out[10] = rate
        self._last = list(out)

    def done(self, t):
        return False

    def target(self):
        return tuple(self._last[0:3])
