"""Stick input (MANUAL_CONTROL) and the three modes a pilot flies with it, PX4's way.

Sticks arrive normalised (the MAVLink layer checks and converts them): pitch and roll in
−1..1 (forward, right positive), yaw in −1..1 (clockwise positive), throttle −1..1 with 0
at the stick's centre (MANUAL_CONTROL z = 500). Pitch, roll (in Position), throttle and
yaw go through PX4's deadzone (``MAN_DEADZONE``) and expo (0.6) curve.

* **Position** (a :class:`~autopilot.motion.Motion`): sticks command velocity in the
  heading frame, up to ``MPC_VEL_MANUAL``; throttle commands climb rate up to
  ``MPC_Z_VEL_MAX_UP`` / ``MPC_Z_VEL_MAX_DN``; yaw stick commands yaw rate up to
  ``MPC_MAN_Y_MAX``. All of it is shaped (``MPC_ACC_HOR_MAX``, ``MPC_JERK_MAX``); an axis
  whose stick is centred brakes and then holds where it stopped.
* **Altitude** and **Stabilized** (:class:`~autopilot.attitude.AttitudeSource`): roll/pitch
  sticks command tilt, up to ``MPC_MAN_TILT_MAX`` (no expo, as PX4); yaw stick commands yaw
  rate. Altitude: throttle commands climb rate and the altitude is held at its centre.
  Stabilized: throttle commands thrust, PX4's curve through ``MPC_MANTHR_MIN`` (in the air),
  ``MPC_THR_HOVER`` (centre) and full thrust.

Without valid sticks (none yet, or none for ``COM_RC_LOSS_T``) every stick reads centred.
"""

from __future__ import annotations

import math

import numpy as np

from sim_bridge.state import PSI, VX, VY, VZ, X, Y, Z

from . import shaping as S
from .attitude import AttitudeSource, thrust_newtons
from .controllers.attitude import A_P, A_PHI, A_PSI, A_Q, A_R, A_THETA, A_THRUST, A_VZ, A_Z
from .motion import ShapedMotion

EXPO = 0.6  # PX4's stick expo, hard-coded in newer PX4
TAKEOFF_THROTTLE = 0.3  # zero-centred throttle above which a landed vehicle climbs (PX4)
STOPPED = 0.05  # m/s: a braking axis slower than this is held where it is
YAW_STOPPED = 0.02  # rad/s


def deadzone(v: float, dz: float) -> float:
    return (v - math.copysign(dz, v)) / (1.0 - dz) if abs(v) > dz else 0.0


def expo(v: float, e: float = EXPO) -> float:
    return (1.0 - e) * v + e * v * v * v


class Sticks:
    """The latest valid MANUAL_CONTROL, normalised, and when it came (simulation time)."""

    def __init__(self) -> None:
        self.pitch = self.roll = self.yaw = self.throttle = 0.0
        self.t: float | None = None  # arrival of the last valid input
        self.received = 0
        self.refused = 0

    def update(self, t: float, pitch: float, roll: float, throttle: float, yaw: float) -> None:
        self.pitch, self.roll, self.throttle, self.yaw = pitch, roll, throttle, yaw
        self.t = t
        self.received += 1

    def valid(self, t: float, timeout: float) -> bool:
        return self.t is not None and t - self.t <= timeout

    def read(self, t: float, timeout: float, dz: float) -> tuple[float, float, float, float]:
        """(pitch, roll, throttle, yaw) after deadzone and expo; centred if not valid."""
        if not self.valid(t, timeout):
            return 0.0, 0.0, 0.0, 0.0
        return (
            expo(deadzone(self.pitch, dz)),
            expo(deadzone(self.roll, dz)),
            expo(deadzone(self.throttle, dz)),
            expo(deadzone(self.yaw, dz)),
        )

    def raw(self, t: float, timeout: float) -> tuple[float, float, float, float]:
        """(pitch, roll, throttle, yaw) as sent (no curve); centred if not valid."""
        if not self.valid(t, timeout):
            return 0.0, 0.0, 0.0, 0.0
        return self.pitch, self.roll, self.throttle, self.yaw


class FixedSticks(Sticks):
    """Sticks held still at one place, always valid: the flight logic's own pilot when it flies
    a stick mode with no pilot (level, holding or descending without a position estimate)."""

    def __init__(self, throttle: float = 0.0) -> None:
        super().__init__()
        self.throttle = float(throttle)

    def valid(self, t: float, timeout: float) -> bool:
        return True

    def read(self, t: float, timeout: float, dz: float) -> tuple[float, float, float, float]:
        return 0.0, 0.0, self.throttle, 0.0

    def raw(self, t: float, timeout: float) -> tuple[float, float, float, float]:
        return 0.0, 0.0, self.throttle, 0.0


def stick_limits(p) -> np.ndarray:
    """Shaping limits for stick flight (PX4's manual-mode parameters)."""
    lim = S.limits_from_params(p)
    lim[S.L_VXY] = float(p["MPC_VEL_MANUAL"])
    lim[S.L_AXY] = float(p["MPC_ACC_HOR_MAX"])
    lim[S.L_JERK] = float(p["MPC_JERK_MAX"])
    lim[S.L_YAW_RATE] = math.radians(float(p["MPC_MAN_Y_MAX"]))
    lim[S.L_YAW_ACC] = 10.0 * lim[S.L_YAW_RATE]  # ≈ PX4's 0.08 s yaw-stick filter
    return lim


class _StickShaping:
    """What the three modes share: a shaper, the stick reading and per-axis braking and locks."""

    def __init__(self, sticks: Sticks, params, x, shaper: S.Shaper, dt: float, landed) -> None:
        self.sticks = sticks
        self.params = params
        self.dt = dt
        self.landed = landed  # callable: is the vehicle on the ground?
        self.shaper = shaper
        self.lock_xy: tuple | None = None
        self.lock_z: float | None = None
        self.lock_yaw: float | None = None
        if landed():
            self.lock_xy, self.lock_z, self.lock_yaw = (float(x[X]), float(x[Y])), float(x[Z]), float(x[PSI])

    def read(self, t):
        return self.sticks.read(t, float(self.params["COM_RC_LOSS_T"]), float(self.params["MAN_DEADZONE"]))

    def set_command(self, t, x, horizontal: bool) -> tuple[float, float, float, float]:
        """Set the shaper's command from the sticks; returns the curved (pitch, roll, throttle, yaw)."""
        pitch, roll, thr, yaw = self.read(t)
        st, c = self.shaper.st, self.shaper.cmd
        c[:] = 0.0
        p = self.params
        on_ground = self.landed() and thr <= TAKEOFF_THROTTLE
        # Horizontal: velocity in the heading frame (Position mode only).
        if horizontal:
            n = math.hypot(pitch, roll)
            if n > 1.0:
                pitch, roll = pitch / n, roll / n
            if (pitch or roll) and not on_ground:
                self.lock_xy = None
                vm = float(p["MPC_VEL_MANUAL"])
                cps, sps = math.cos(x[PSI]), math.sin(x[PSI])
                # forward = (cos ψ, sin ψ); right = (sin ψ, −cos ψ) in x east / y north
                c[S.C_V] = vm * (pitch * cps + roll * sps)
                c[S.C_V + 1] = vm * (pitch * sps - roll * cps)
                c[S.C_MODE], c[S.C_MODE + 1] = S.AXIS_VELOCITY, S.AXIS_VELOCITY
            else:
                if self.lock_xy is None and math.hypot(st[S.S_V], st[S.S_V + 1]) < STOPPED:
                    if math.hypot(x[VX], x[VY]) < STOPPED:  # braked, and the vehicle has stopped too
                        self.lock_xy = (float(x[X]), float(x[Y]))
                if self.lock_xy is None:
                    c[S.C_MODE], c[S.C_MODE + 1] = S.AXIS_VELOCITY, S.AXIS_VELOCITY
                else:
                    c[S.C_P], c[S.C_P + 1] = self.lock_xy
        else:
            c[S.C_MODE], c[S.C_MODE + 1] = S.AXIS_VELOCITY, S.AXIS_VELOCITY
        # Vertical: climb rate, altitude held at centre stick.
        if thr and not on_ground:
            self.lock_z = None
            up = thr > 0.0
            c[S.C_V + 2] = thr * float(p["MPC_Z_VEL_MAX_UP"] if up else p["MPC_Z_VEL_MAX_DN"])
            c[S.C_MODE + 2] = S.AXIS_VELOCITY
        else:
            if on_ground:
                self.lock_z = float(x[Z])
            elif self.lock_z is None and abs(st[S.S_V + 2]) < STOPPED and abs(x[VZ]) < STOPPED:
                self.lock_z = float(x[Z])
            if self.lock_z is None:
                c[S.C_MODE + 2] = S.AXIS_VELOCITY
            else:
                c[S.C_P + 2] = self.lock_z
        # Yaw: rate from the stick (clockwise positive → ψ, counter-clockwise, decreases).
        if yaw and not on_ground:
            self.lock_yaw = None
            c[S.C_YAW_MODE] = S.YAW_RATE
            c[S.C_YAW_RATE] = -yaw * math.radians(float(p["MPC_MAN_Y_MAX"]))
        else:
            if on_ground:
                self.lock_yaw = float(x[PSI])
            elif self.lock_yaw is None and abs(st[S.S_YAW_RATE]) < YAW_STOPPED:
                self.lock_yaw = float(st[S.S_YAW])
            if self.lock_yaw is None:
                c[S.C_YAW_MODE] = S.YAW_RATE
            else:
                c[S.C_YAW] = self.lock_yaw
        return pitch, roll, thr, yaw


class PositionSticks(ShapedMotion, _StickShaping):
    """Position mode: the reference the position laws fly, from the sticks."""

    def __init__(self, sticks, params, x, dt, landed) -> None:
        ShapedMotion.__init__(self, stick_limits(params), x, dt)
        _StickShaping.__init__(self, sticks, params, x, self.shaper, dt, landed)

    def command(self, t, x):
        self.set_command(t, x, horizontal=True)


class TiltSticks(AttitudeSource, _StickShaping):
    """Altitude (``stabilized=False``) and Stabilized (``True``) modes."""

    def __init__(self, sticks, params, x, dt, landed, vehicle, stabilized: bool) -> None:
        _StickShaping.__init__(self, sticks, params, x, S.Shaper(stick_limits(params), x), dt, landed)
        self.vehicle = vehicle
        self.stabilized = stabilized
        self._out = np.zeros(11)

    def fill(self, t, aref, x):
        p = self.params
        _, _, thr_curved, _ = self.set_command(t, x, horizontal=False)
        raw_pitch, raw_roll, raw_thr, _ = self.sticks.raw(t, float(p["COM_RC_LOSS_T"]))
        self.shaper.step(x, self.dt, self._out)
        tilt = math.radians(float(p["MPC_MAN_TILT_MAX"]))
        n = math.hypot(raw_pitch, raw_roll)
        scale = tilt / n if n > 1.0 else tilt
        aref[:] = 0.0
        # Forward stick pitches the nose down (θ > 0 accelerates forward); right stick rolls right (φ > 0).
        aref[A_THETA] = raw_pitch * scale
        aref[A_PHI] = raw_roll * scale
        aref[A_PSI] = self._out[9]
        aref[A_R] = self._out[10]
        aref[A_P] = aref[A_Q] = 0.0
        if self.stabilized:
            hover = float(p["MPC_THR_HOVER"])
            low = 0.0 if self.landed() else float(p["MPC_MANTHR_MIN"])
            thr = raw_thr  # PX4's Stabilized throttle has no deadzone curve
            norm = low + (hover - low) * (thr + 1.0) if thr <= 0.0 else hover + (1.0 - hover) * thr
            self.thrust_norm = norm
            aref[A_THRUST] = thrust_newtons(norm, hover, self.vehicle)
        else:
            self.thrust_norm = float("nan")
            aref[A_THRUST] = -1.0
            aref[A_Z], aref[A_VZ] = self._out[2], self._out[5]
            if self.landed() and thr_curved <= TAKEOFF_THROTTLE:  # on the ground, stick low: stay down
                aref[A_VZ] = min(aref[A_VZ], 0.0)
        aref[9] = 0
