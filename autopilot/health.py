"""Sensor and estimator health, from what reaches the flight stack (PX4's health and arming
checks): which sensors deliver, whether what they deliver is plausible, whether the rotors
follow their commands, and whether the estimate may be flown on.

It reads only the sensor frame (:mod:`sim_bridge.boundary`) and the estimator's status: a
failure injected into the world shows here as it would on a real vehicle, by its effects.
The MAVLink layer turns :meth:`Health.sys_status` into SYS_STATUS bits; the commander adds
:meth:`Health.prearm_failures` to its arming checks and the failsafes read
:meth:`Health.position_valid`.
"""

from __future__ import annotations

import math

from sim_bridge.boundary import (
    GPS_FIX_3D,
    S_ACC,
    S_ACC_NEW,
    S_BARO_NEW,
    S_BARO_P,
    S_ESC,
    S_GPS_EPH,
    S_GPS_FIX,
    S_GPS_NEW,
    S_GPS_NSATS,
    S_GYR,
    S_GYR_NEW,
    S_MAG,
    S_MAG_NEW,
)

from .estimator import EKF_TRUTH
from .estimator.layout import (
    E_FAULTS,
    E_FLAGS,
    E_MODE,
    EC_TYPE,
    F_ATTITUDE,
    F_POS_HORIZ_ABS,
    F_POS_VERT_ABS,
    F_VELOCITY_HORIZ,
    MODE_NAV,
)

# Seconds without a sample before a sensor counts as missing.
TIMEOUT = {"gyro": 0.1, "accel": 0.1, "mag": 0.5, "baro": 0.5, "gps": 1.0}
# What a plausible sample stays within (a garbage or stuck-at-rail sensor does not).
PLAUSIBLE_ACC = 15.5 * 9.80665  # m/s²
ACC_FULL_SCALE = 0.999 * 16.0 * 9.80665  # m/s²: the IMU's ±16 g range, where samples clip
PLAUSIBLE_GYR = math.radians(1900.0)  # rad/s
PLAUSIBLE_MAG = (10.0, 100.0)  # µT: the field's magnitude anywhere on Earth is 22–67 µT
PLAUSIBLE_P = (30000.0, 110000.0)  # Pa
BAD_HOLD = 1.0  # s an implausible sample keeps its sensor unhealthy (a faulty one flickers)
# A rotor is failing when it turns below this share of its command for MOTOR_FAIL_T.
MOTOR_FAIL_SHARE = 0.5
MOTOR_FAIL_T = 0.3  # s
MOTOR_MIN_CMD = 100.0  # rad/s: below this command a rotor is not judged
ARM_EPH = 3.0  # m: the estimate's horizontal accuracy needed to arm (PX4's COM_ARM_EKF_POS-like)


_NONE4 = [None] * 4


def _inside(x, y, z, limit) -> bool:
    """Finite and within ±limit on every axis (NaN compares false)."""
    return abs(x) < limit and abs(y) < limit and abs(z) < limit


class Health:
    """Health of sensors, rotors and estimate; :meth:`update` once per step after sensing."""

    def __init__(self, core) -> None:
        self.core = core
        self.last = dict.fromkeys(TIMEOUT, -math.inf)  # time of the last sample of each sensor
        self.bad_until = dict.fromkeys(TIMEOUT, -math.inf)  # implausible samples count this long
        self.gps_fix = 0
        self.accel_clipping = 0  # samples at the accelerometer's full scale (VIBRATION.clipping_0)
        self.gps_nsats = 0
        self.gps_eph = math.inf
        self.motor_low_since = [None] * 4
        self.motor_failed = [False] * 4

    # ---- per step ------------------------------------------------------------------------
    def update(self) -> None:
        c = self.core
        s, t = c.sens, c.t
        if s[S_ACC_NEW]:
            self.last["accel"] = t
            if not _inside(s[S_ACC], s[S_ACC + 1], s[S_ACC + 2], PLAUSIBLE_ACC):
                self.bad_until["accel"] = t + BAD_HOLD
            if not _inside(s[S_ACC], s[S_ACC + 1], s[S_ACC + 2], ACC_FULL_SCALE):
                self.accel_clipping += 1
        if s[S_GYR_NEW]:
            self.last["gyro"] = t
            if not _inside(s[S_GYR], s[S_GYR + 1], s[S_GYR + 2], PLAUSIBLE_GYR):
                self.bad_until["gyro"] = t + BAD_HOLD
        if s[S_MAG_NEW]:
            self.last["mag"] = t
            m = math.sqrt(float(s[S_MAG] ** 2 + s[S_MAG + 1] ** 2 + s[S_MAG + 2] ** 2))
            if not PLAUSIBLE_MAG[0] <= m <= PLAUSIBLE_MAG[1]:
                self.bad_until["mag"] = t + BAD_HOLD
        if s[S_BARO_NEW]:
            self.last["baro"] = t
            if not PLAUSIBLE_P[0] <= float(s[S_BARO_P]) <= PLAUSIBLE_P[1]:
                self.bad_until["baro"] = t + BAD_HOLD
        if s[S_GPS_NEW]:
            self.last["gps"] = t
            self.gps_fix = int(s[S_GPS_FIX])
            self.gps_nsats = int(s[S_GPS_NSATS])
            self.gps_eph = float(s[S_GPS_EPH])
            if self.gps_fix < GPS_FIX_3D:
                self.bad_until["gps"] = t + BAD_HOLD
        if c.motors_on or self.motor_low_since != _NONE4:
            self._motors(t)

    def _motors(self, t: float) -> None:
        c = self.core
        if not c.motors_on:
            self.motor_low_since = [None] * 4
            return
        esc = c.sens[S_ESC : S_ESC + 4]
        for i in range(4):
            cmd = math.sqrt(max(float(c.omega_sq[i]), 0.0))
            low = cmd > MOTOR_MIN_CMD and float(esc[i]) < MOTOR_FAIL_SHARE * cmd
            if not low:
                self.motor_low_since[i] = None
                continue
            if self.motor_low_since[i] is None:
                self.motor_low_since[i] = t
            elif t - self.motor_low_since[i] >= MOTOR_FAIL_T:
                self.motor_failed[i] = True

    # ---- what it concludes ---------------------------------------------------------------
    def present(self, name: str) -> bool:
        return self.core.t - self.last[name] <= TIMEOUT[name]

    def ok(self, name: str) -> bool:
        """Delivering, and what it delivers is plausible."""
        return self.present(name) and self.core.t >= self.bad_until[name]

    @property
    def uses_ekf(self) -> bool:
        return self.core.estimator.ec[EC_TYPE] != EKF_TRUTH

    @property
    def flags(self) -> int:
        return int(self.core.estimator.est[E_FLAGS])

    def attitude_valid(self) -> bool:
        return bool(self.flags & F_ATTITUDE)

    def position_valid(self) -> bool:
        """Horizontal position and velocity may be flown on."""
        f = self.flags
        return bool(f & F_POS_HORIZ_ABS and f & F_VELOCITY_HORIZ and f & F_ATTITUDE)

    def height_valid(self) -> bool:
        return bool(self.flags & F_POS_VERT_ABS)

    def sys_status(self) -> dict[str, bool]:
        """Health of each SYS_STATUS sensor group (names as MAV_SYS_STATUS_SENSOR_*)."""
        ekf = self.uses_ekf
        motors = not any(self.motor_failed)
        return {
            "3D_GYRO": self.ok("gyro"),
            "3D_ACCEL": self.ok("accel"),
            "3D_MAG": self.ok("mag"),
            "ABSOLUTE_PRESSURE": self.ok("baro"),
            "GPS": self.ok("gps"),
            "AHRS": self.attitude_valid() and (not ekf or self.core.estimator.est[E_MODE] != 0),
            "ATTITUDE_STABILIZATION": self.attitude_valid(),
            "ANGULAR_RATE_CONTROL": self.attitude_valid(),
            "YAW_POSITION": self.attitude_valid(),
            "Z_ALTITUDE_CONTROL": self.height_valid(),
            "XY_POSITION_CONTROL": self.position_valid(),
            "MOTOR_OUTPUTS": motors,
        }

    def prearm_failures(self) -> list[str]:
        """Why the vehicle may not arm, in PX4's words where PX4 has them."""
        fails = []
        for name, what in (("gyro", "Gyro"), ("accel", "Accel"), ("mag", "Compass"), ("baro", "Barometer")):
            if not self.present(name):
                fails.append(f"{what} sensor missing")
            elif not self.ok(name):
                fails.append(f"{what} sensor unhealthy")
        if any(self.motor_failed):
            fails.append("motor failure detected")
        if not self.uses_ekf:
            return fails
        p = self.core.params
        if not self.present("gps"):
            fails.append("GPS missing")
        elif self.gps_fix < GPS_FIX_3D:
            fails.append("GPS fix too low")
        elif self.gps_nsats < int(p["EKF_REQ_NSATS"]):
            fails.append(f"GPS: not enough satellites ({self.gps_nsats})")
        elif self.gps_eph > float(p["EKF_REQ_EPH"]):
            fails.append(f"GPS horizontal accuracy too low ({self.gps_eph:.1f} m)")
        est = self.core.estimator
        if not self.attitude_valid():
            fails.append("estimator not converged (attitude)")
        elif est.est[E_MODE] != MODE_NAV or not self.position_valid():
            fails.append("estimator not converged (no position)")
        else:
            eph, _ = est.pos_accuracy
            if eph > ARM_EPH:
                fails.append(f"estimator not converged (horizontal accuracy {eph:.1f} m)")
        if est.est[E_FAULTS] > 0 and not self.position_valid():
            fails.append("estimator fault")
        return fails

    def clear_motor_failures(self) -> None:
        """On disarm (PX4 clears its motor failure flags when the vehicle is disarmed)."""
        self.motor_failed = [False] * 4
        self.motor_low_since = [None] * 4
