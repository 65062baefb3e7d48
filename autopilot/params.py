"""The parameter table: the one list the parameter protocol, validation, persistence and
the documentation (``docs/parameters.md``) read.

Each parameter: name (≤ 16 chars, the MAVLink id), type (``int`` travels as INT32, encoded
byte-wise in PARAM_VALUE's float; ``float`` as REAL32), unit, range [min, max], default,
description, the subsystem a change affects (``group``: ``pd``, ``lqr``, ``lqi`` and ``ctl``
re-design the controllers at once, ``shape`` re-limits the setpoint shaping), and for an
enumerated integer the values it may take and their meaning (``values``).
"""

from __future__ import annotations

import atexit
import contextlib
import json
import logging
import math
import os
import tempfile
import threading
import time

from sim_bridge.figures import FIGURES, WORLDS

from .controllers.registry import controller_params, specs
from .paramdef import Param, eparam, fparam, iparam

_f, _i, _e = fparam, iparam, eparam
log = logging.getLogger("quadsim.params")

# Persistence timing: PX4's parameter autosave (src/lib/parameters/autosave.cpp, ParamAutosave::request).
SAVE_DELAY = 0.3  # s from the first unsaved change to its write: a burst of sets becomes one write
SAVE_INTERVAL = 2.0  # s, at most one write per this: a change is on disk at most this long after it was made
SYNC_ENV = "QUADSIM_PARAM_SYNC"  # "1": every save() writes at once, in the caller (the behaviour before the writer)
CONTROLLER_PARAMS = controller_params()


ACTIONS = ((0, "off (warn only)"), (1, "hold"), (2, "return"), (3, "land"))


TABLE: tuple[Param, ...] = (
    # Controllers: CTL_TYPE, the shared limits and each controller's own (the registry's).
    *CONTROLLER_PARAMS,
    # Simulation.
    _f("SIM_WIND_N", "N", -20.0, 20.0, 0.0, "Disturbance force on the vehicle, north component (local NED).", "sim"),
    _f("SIM_WIND_E", "N", -20.0, 20.0, 0.0, "Disturbance force on the vehicle, east component (local NED).", "sim"),
    _f("SIM_WIND_D", "N", -20.0, 20.0, 0.0, "Disturbance force on the vehicle, down component (local NED).", "sim"),
    _f("SIM_SPEEDUP", "", 0.1, 1000.0, 1.0, "Simulation speed as a multiple of real time.", "sim"),
    _e(
        "SIM_WORLD",
        0,
        "The simulated world: 0 = paper (ideal, the estimator reads the true state), 1 = typical (the "
        "datasheet sensors, motor lag and delay, the EKF on). Setting it sets every world figure and "
        "EKF_TYPE to that world's values; each can then be overridden. Disarmed only.",
        "world",
        ((0, "paper"), (1, "typical")),
    ),
    _f("SIM_BAT_DRAIN", "", 0.0, 1000.0, 1.0, "Battery discharge multiplier (0 = never drains).", "sim"),
    # Flight logic (PX4 names where PX4 has one).
    _f("MIS_TAKEOFF_ALT", "m", 0.5, 100.0, 2.5, "Take-off altitude above home.", "nav", increment=0.5),
    _f(
        "MPC_XY_CRUISE", "m/s", 0.1, 20.0, 5.0, "Horizontal speed of missions, go-to and return (PX4's default).", "nav"
    ),
    _f("MPC_Z_VEL_UP", "m/s", 0.1, 5.0, 1.0, "Climb speed in take-off and return.", "nav"),
    _f("MPC_LAND_SPEED", "m/s", 0.1, 3.0, 0.7, "Descent speed when landing.", "nav"),
    _f(
        "MPC_ACC_HOR",
        "m/s²",
        0.1,
        15.0,
        3.0,
        "Horizontal acceleration limit of automatic moves and of offboard setpoint shaping (PX4's default); "
        "at most 70 % of what CTL_MAX_TILT allows (g·tan), which the vehicle can follow.",
        "shape",
    ),
    # Setpoint shaping (autopilot/shaping.py), PX4's names and defaults. None may be 0.
    _f("MPC_XY_VEL_MAX", "m/s", 0.1, 20.0, 12.0, "Largest horizontal speed a shaped setpoint asks for.", "shape"),
    _f(
        "MPC_Z_VEL_MAX_UP",
        "m/s",
        0.1,
        8.0,
        3.0,
        "Largest climb rate a shaped setpoint (or full stick) asks for.",
        "shape",
    ),
    _f(
        "MPC_Z_VEL_MAX_DN",
        "m/s",
        0.1,
        4.0,
        1.5,
        "Largest descent rate a shaped setpoint (or full stick) asks for.",
        "shape",
    ),
    _f("MPC_ACC_UP_MAX", "m/s²", 0.1, 15.0, 4.0, "Upward acceleration limit of the shaping.", "shape"),
    _f("MPC_ACC_DOWN_MAX", "m/s²", 0.1, 15.0, 3.0, "Downward acceleration limit of the shaping.", "shape"),
    _f(
        "MPC_JERK_AUTO",
        "m/s³",
        0.1,
        80.0,
        4.0,
        "Jerk limit of the shaping (norm of the acceleration's change) and of the auto modes' straight legs "
        "(go-to, land, return, mission; a takeoff leaves the ground at once).",
        "shape",
    ),
    _f("MPC_YAWRAUTO_MAX", "deg/s", 1.0, 360.0, 60.0, "Yaw rate limit of shaped yaw and yaw-rate setpoints.", "shape"),
    _f("MPC_YAWRAUTO_ACC", "deg/s²", 1.0, 720.0, 20.0, "Limit on the change of the shaped yaw rate.", "shape"),
    _f(
        "MPC_THR_HOVER",
        "",
        0.1,
        0.8,
        0.6,
        "Normalised thrust that hovers: SET_ATTITUDE_TARGET and Stabilized thrust 0..1 map piecewise "
        "linearly 0 → 0, MPC_THR_HOVER → m g, 1 → full thrust (0.6: PX4's simulated x500).",
        "man",
    ),
    # Stick input (MANUAL_CONTROL), PX4's names and defaults.
    _f("MPC_MAN_TILT_MAX", "deg", 1.0, 70.0, 35.0, "Tilt at full roll/pitch stick in Altitude and Stabilized.", "man"),
    _f("MPC_MAN_Y_MAX", "deg/s", 1.0, 400.0, 150.0, "Yaw rate at full yaw stick.", "man"),
    _f("MPC_VEL_MANUAL", "m/s", 0.1, 20.0, 10.0, "Horizontal speed at full stick in Position.", "man"),
    _f("MPC_ACC_HOR_MAX", "m/s²", 0.1, 15.0, 5.0, "Horizontal acceleration limit of Position (stick) flight.", "man"),
    _f("MPC_JERK_MAX", "m/s³", 0.1, 500.0, 8.0, "Jerk limit of Position and Altitude (stick) flight.", "man"),
    _f("MPC_MANTHR_MIN", "", 0.0, 1.0, 0.08, "Thrust at the lowest throttle stick in Stabilized, in the air.", "man"),
    _f(
        "MAN_DEADZONE",
        "",
        0.0,
        0.9,
        0.1,
        "Stick deadzone (fraction of full deflection) before PX4's expo curve.",
        "man",
    ),
    _f("NAV_ACC_RAD", "m", 0.05, 50.0, 0.5, "Default waypoint acceptance radius.", "nav"),
    # Orbit (MAV_CMD_DO_ORBIT) and Follow Me (FOLLOW_TARGET): PX4's names, ranges and defaults.
    _f("MC_ORBIT_RAD_MAX", "m", 1.0, 10000.0, 1000.0, "Largest orbit radius a DO_ORBIT may ask for.", "nav"),
    _e(
        "MC_ORBIT_YAW_MOD",
        0,
        "Heading in an orbit when DO_ORBIT leaves it open (its param3 NaN).",
        "nav",
        (
            (0, "front to the circle centre"),
            (1, "hold the initial heading"),
            (2, "uncontrolled"),
            (3, "front tangent to the circle"),
            (4, "yaw stick"),
        ),
    ),
    _f("FLW_TGT_HT", "m", 8.0, 100.0, 8.0, "Follow Me: height above the target (FLW_TGT_ALT_M 2) or home.", "nav"),
    _f("FLW_TGT_DST", "m", 1.0, 100.0, 8.0, "Follow Me: horizontal distance from the target.", "nav"),
    _f(
        "FLW_TGT_FA",
        "deg",
        -180.0,
        180.0,
        180.0,
        "Follow Me: angle round the target, 0 = in front of its course, clockwise (90 its right, 180 behind).",
        "nav",
    ),
    _e(
        "FLW_TGT_ALT_M",
        0,
        "Follow Me altitude: 0 = constant height above home, 1 = above the terrain (flat here: as 0), "
        "2 = track the target's altitude.",
        "nav",
        ((0, "2D: height above home"), (1, "2D + terrain"), (2, "3D: track the target's altitude")),
    ),
    _f(
        "FLW_TGT_MAX_VEL",
        "m/s",
        0.0,
        20.0,
        5.0,
        "Follow Me: fastest the vehicle circles the target when its angle changes.",
        "nav",
    ),
    _f(
        "FLW_TGT_RS",
        "",
        0.0,
        1.0,
        0.1,
        "Follow Me: target estimate smoothing (0 = take each fix as it is; higher filters more, lags more).",
        "nav",
    ),
    _f(
        "FLW_TGT_LOSS_T",
        "s",
        0.5,
        60.0,
        3.0,
        "Follow Me: no target fix for this long (simulation time) and the vehicle holds (PX4's 3 s).",
        "nav",
    ),
    _f(
        "RTL_RETURN_ALT",
        "m",
        0.5,
        200.0,
        5.0,
        "Altitude above home at which the vehicle returns.",
        "nav",
        increment=0.5,
    ),
    _f("COM_OF_LOSS_T", "s", 0.1, 60.0, 1.0, "Offboard setpoint timeout (simulation time) before holding.", "nav"),
    _f("COM_DISARM_LAND", "s", 0.0, 60.0, 2.0, "Disarm this long after landing (0 = at once).", "nav"),
    _i(
        "COM_FLIGHT_UUID",
        "",
        0,
        2147483647,
        0,
        "Flight counter, as PX4's: the next flight's number, raised at each disarm after a flight "
        "(FLIGHT_INFORMATION's flight_uuid); kept in the parameter file.",
        "nav",
    ),
    _f(
        "COM_DISARM_PRFLT",
        "s",
        0.0,
        600.0,
        10.0,
        "Disarm if armed this long on the ground without taking off (0 = never).",
        "nav",
    ),
    _f("BAT_CAPACITY", "mAh", 100.0, 100000.0, 2200.0, "Battery capacity.", "bat"),
    _i("BAT_N_CELLS", "", 1, 12, 3, "Battery cells in series.", "bat"),
    _f(
        "BAT_LOW_THR",
        "",
        0.0,
        1.0,
        0.15,
        "Charge fraction under which arming is refused and, in flight, the vehicle returns.",
        "bat",
    ),
    _f("BAT_CRIT_THR", "", 0.0, 1.0, 0.07, "Charge fraction under which the vehicle lands where it is.", "bat"),
    # Failsafes (simulation time). Actions: 0 = off (warn only), 1 = hold, 2 = return, 3 = land.
    _e(
        "NAV_DLL_ACT",
        0,
        "GCS link loss action: 0 off, 1 hold, 2 hold then return, 3 hold then land (armed by a first GCS heartbeat).",
        "fs",
        ACTIONS,
    ),
    _f(
        "COM_DL_LOSS_T", "s", 1.0, 300.0, 10.0, "No GCS heartbeat for this long (simulation time) is a link loss.", "fs"
    ),
    _f("COM_DLL_HOLD_T", "s", 0.0, 300.0, 5.0, "After a link loss, hold this long before returning or landing.", "fs"),
    _e("GF_ACTION", 2, "Geofence breach action: 0 warn, 1 hold, 2 return, 3 land.", "fs", ACTIONS),
    _f("GF_MAX_HOR_DIST", "m", 0.0, 100000.0, 0.0, "Largest horizontal distance from home (0 = no limit).", "fs"),
    _f("GF_MAX_VER_DIST", "m", 0.0, 10000.0, 0.0, "Largest altitude above home (0 = no limit).", "fs"),
    _e(
        "FD_ACT",
        1,
        "Flight-envelope failsafe (tilt or speed beyond the limits below): 0 cut the motors, 1 land.",
        "fs",
        ((0, "cut the motors"), (1, "land")),
    ),
    _f("FD_FAIL_TILT", "deg", 10.0, 80.0, 60.0, "Roll or pitch beyond this is a flight-envelope failure.", "fs"),
    _f("FD_FAIL_SPEED", "m/s", 1.0, 50.0, 20.0, "Speed beyond this is a flight-envelope failure.", "fs"),
    _e(
        "SYS_FAILURE_EN",
        0,
        "Failure injection (MAV_CMD_INJECT_FAILURE) into the simulated world: 0 refused (DENIED), "
        "1 allowed. As PX4's SITL.",
        "fs",
        ((0, "disabled"), (1, "enabled")),
    ),
    _e(
        "COM_RC_IN_MODE",
        1,
        "Where manual control may come from (PX4's values; 1, as PX4's simulator: MAVLink, QGroundControl's "
        "joystick). The simulated vehicle has no RC receiver: 0 and 4 ignore MANUAL_CONTROL.",
        "fs",
        (
            (0, "RC only"),
            (1, "MAVLink only"),
            (2, "RC or MAVLink, fallback"),
            (3, "RC or MAVLink, keep first"),
            (4, "disabled"),
        ),
    ),
    _f(
        "COM_RC_LOSS_T",
        "s",
        0.1,
        35.0,
        0.5,
        "No MANUAL_CONTROL for this long (simulation time) is a loss of manual control.",
        "fs",
    ),
    _e(
        "NAV_RCL_ACT",
        2,
        "Manual-control loss action, once sticks were seen since arming (PX4's values).",
        "fs",
        (
            (0, "off (warn only)"),
            (1, "hold"),
            (2, "return"),
            (3, "land"),
            (5, "terminate"),
            (6, "disarm"),
            (7, "hold mode (no failsafe)"),
        ),
    ),
    _i(
        "COM_RCL_EXCEPT",
        "",
        0,
        7,
        0,
        "Modes in which manual-control loss is ignored (bits): 1 mission, 2 hold/take-off/land/return, 4 offboard.",
        "fs",
        bits=((0, "mission"), (1, "hold, take-off, land, return"), (2, "offboard")),
    ),
    # The estimator (autopilot.estimator): what the flight stack flies on.
    _e(
        "EKF_TYPE",
        0,
        "State estimate the flight stack flies on: 0 = the ideal state sensor (the paper's assumption), "
        "1 = the onboard EKF on IMU, magnetometer, barometer and GPS. Disarmed only.",
        "ekf",
        ((0, "truth pass-through"), (1, "onboard EKF")),
    ),
    _e(
        "EKF_HGT_REF",
        0,
        "EKF height reference (PX4's EKF2_HGT_REF): 0 = barometer (GPS height only while the barometer "
        "is silent; the height drifts as the barometer does), 1 = GPS (fused; the barometer's bias estimated).",
        "ekf",
        ((0, "barometer"), (1, "GPS")),
    ),
    _f("EKF_ACC_NOISE", "m/s²/√Hz", 1e-5, 1.0, 6.9e-4, "EKF: accelerometer white-noise density.", "ekf"),
    _f("EKF_GYR_NOISE", "rad/s/√Hz", 1e-6, 0.1, 4.9e-5, "EKF: gyroscope white-noise density.", "ekf"),
    _f("EKF_ACC_B_NOISE", "m/s³/√Hz", 0.0, 0.1, 1.0e-4, "EKF: accelerometer bias random walk.", "ekf"),
    _f("EKF_GYR_B_NOISE", "rad/s²/√Hz", 0.0, 0.01, 2.0e-5, "EKF: gyroscope bias random walk.", "ekf"),
    _f("EKF_BARO_B_NOISE", "m/√s", 0.0, 10.0, 0.01, "EKF: barometer bias random walk (height drift).", "ekf"),
    _f("EKF_GPS_P_NOISE", "m", 0.01, 50.0, 0.5, "EKF: GPS horizontal position noise (1σ).", "ekf"),
    _f("EKF_GPS_Z_NOISE", "m", 0.01, 50.0, 0.8, "EKF: GPS height noise (1σ).", "ekf"),
    _f("EKF_GPS_V_NOISE", "m/s", 0.01, 10.0, 0.05, "EKF: GPS velocity noise (1σ).", "ekf"),
    _f("EKF_BARO_NOISE", "m", 0.01, 50.0, 0.1, "EKF: barometer height noise (1σ).", "ekf"),
    _f("EKF_MAG_NOISE", "µT", 0.01, 100.0, 0.6, "EKF: magnetometer noise per axis (1σ).", "ekf"),
    _f("EKF_GPS_DELAY", "s", 0.0, 0.5, 0.11, "EKF: GPS delay it assumes (PX4's EKF2_GPS_DELAY).", "ekf"),
    _f("EKF_BARO_DELAY", "s", 0.0, 0.3, 0.01, "EKF: barometer delay it assumes.", "ekf"),
    _f("EKF_MAG_DELAY", "s", 0.0, 0.3, 0.005, "EKF: magnetometer delay it assumes.", "ekf"),
    _f("EKF_GPS_GATE", "σ", 1.0, 100.0, 5.0, "EKF: GPS innovation gate.", "ekf"),
    _f("EKF_BARO_GATE", "σ", 1.0, 100.0, 5.0, "EKF: barometer innovation gate.", "ekf"),
    _f("EKF_MAG_GATE", "σ", 1.0, 100.0, 3.0, "EKF: magnetometer innovation gate.", "ekf"),
    _f(
        "EKF_NOAID_TOUT",
        "s",
        0.5,
        60.0,
        5.0,
        "EKF: dead-reckoning limit; with no GPS fused for this long the horizontal estimate is invalid.",
        "ekf",
    ),
    _f("EKF_REQ_EPH", "m", 0.5, 100.0, 3.0, "EKF: GPS horizontal accuracy needed to start navigating.", "ekf"),
    _i("EKF_REQ_NSATS", "", 4, 20, 6, "EKF: satellites needed to start navigating.", "ekf"),
    _e(
        "EKF_FAIL_ACT",
        3,
        "What the vehicle does in flight when the horizontal position estimate is lost (GPS gone past "
        "EKF_NOAID_TOUT, a rejected or diverged estimate): 1 = hold level at the estimated altitude "
        "(drifts with the wind), 3 = land (descend level).",
        "fs",
        ((1, "hold (altitude, level)"), (3, "land (descend)")),
    ),
)

TABLE += tuple(
    Param(f.name, f.kind, f.unit, f.min, f.max, f.paper, f"{f.description} (typical world: {f.typical:g})", "world")
    for f in FIGURES
)

# The values SIM_WORLD sets: every world figure, and the estimator the world comes with.
WORLD_EKF_TYPE = {"paper": 0, "typical": 1}
PRESETS: dict[str, dict] = {
    w: {**{f.name: getattr(f, w) for f in FIGURES}, "EKF_TYPE": WORLD_EKF_TYPE[w]} for w in WORLDS
}

BY_NAME: dict[str, Param] = {p.name: p for p in TABLE}
INDEX: dict[str, int] = {p.name: i for i, p in enumerate(TABLE)}

# The group a ground station's parameter editor shows a parameter in (QGroundControl's tree, the
# component metadata's "group"): PX4's group name where PX4 has the parameter, else the subsystem.
# A parameter's own ``display_group`` wins, then its name here, its world or controller, its prefix.
DISPLAY_GROUP_BY_NAME = {"NAV_ACC_RAD": "Mission", "NAV_DLL_ACT": "Commander", "NAV_RCL_ACT": "Commander"}
DISPLAY_GROUP_BY_PREFIX = (
    ("CTL_", "Controller"),
    ("MIS_", "Mission"),
    ("MPC_", "Multicopter Position Control"),
    ("MAN_", "Multicopter Position Control"),
    ("MC_ORBIT_", "Orbit"),
    ("FLW_", "Follow Me"),
    ("RTL_", "Return Mode"),
    ("COM_", "Commander"),
    ("BAT_", "Battery"),
    ("GF_", "Geofence"),
    ("FD_", "Failure Detector"),
    ("SYS_", "System"),
    ("EKF_", "Estimator (EKF)"),
    ("SIM_", "Simulation"),
)


def display_group(p: Param) -> str:
    """The editor's group of ``p`` (see DISPLAY_GROUP_BY_NAME); a controller's own parameters are
    "Controller <its label>" (plugins included), the world figures "Simulated world"."""
    if p.display_group:
        return p.display_group
    if p.name in DISPLAY_GROUP_BY_NAME:
        return DISPLAY_GROUP_BY_NAME[p.name]
    if p.group == "world":
        return "Simulated world"
    for spec in specs().values():
        if any(q.name == p.name for q in spec.params):
            return f"Controller {spec.label}"
    for prefix, group in DISPLAY_GROUP_BY_PREFIX:
        if p.name.startswith(prefix):
            return group
    return p.name.split("_", 1)[0]  # what QGroundControl does for a parameter it has no metadata for


class ParamError(ValueError):
    """A parameter set that was refused; the message names the parameter and the reason."""


def check(name: str, value) -> float | int:
    """Validate ``value`` for ``name``; return it as the parameter's type, or raise ParamError."""
    p = BY_NAME.get(name)
    if p is None:
        raise ParamError(f"unknown parameter {name!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParamError(f"{name}: {value!r} is not a number") from None
    if not math.isfinite(v):
        raise ParamError(f"{name}: {value!r} is not finite")
    if p.type == "int":
        if v != round(v):
            raise ParamError(f"{name}: {value!r} is not an integer")
        v = int(round(v))
        if p.values and v not in dict(p.values):
            allowed = ", ".join(f"{k} ({m})" for k, m in p.values)
            raise ParamError(f"{name}: {v} is not one of {allowed}")
    if not (p.min <= v <= p.max):
        # A bound typed into a ground station arrives as float32 (0.0001 → 9.9999997e-05):
        # within float32 rounding of a bound is that bound.
        for bound in (p.min, p.max):
            if abs(v - bound) <= 1e-6 * max(abs(bound), 1e-30):
                return type(v)(bound)
        if v <= 0 < p.min:
            raise ParamError(f"{name}: {value!r} refused: must be > 0 (range [{p.min:g}, {p.max:g}])")
        raise ParamError(f"{name}: {value!r} outside [{p.min:g}, {p.max:g}]")
    return v


class ParamStore:
    """Current values, validated sets, atomic persistence. Knows nothing of MAVLink.

    ``save()`` asks for the current values to be written. By default a background writer thread
    (started by the first ``save()`` of a store with a path) writes them with PX4's autosave timing:
    ``SAVE_DELAY`` after the first unsaved change, at most one write per ``SAVE_INTERVAL``, so the
    caller (the vehicle's loop) never waits on the disk and a burst of sets costs one write.
    ``flush()`` writes a pending save now, in the caller; ``close()`` flushes and stops the writer
    (also run at exit). With ``sync=True`` (default: the environment variable ``QUADSIM_PARAM_SYNC=1``)
    ``save()`` writes at once. Each write is atomic (temporary file in the same folder, fsync, rename,
    fsync of the folder): kill -9 leaves the previous file or the new one. A write that fails (disk
    full, permission) is logged, never raised: the values stay in memory and the next save retries.
    """

    def __init__(self, path: str | None = None, sync: bool | None = None) -> None:
        self.values: dict[str, float | int] = {
            p.name: (int(p.default) if p.type == "int" else p.default) for p in TABLE
        }
        self.path = path
        self.load_message = ""
        self.sync = os.environ.get(SYNC_ENV, "") not in ("", "0") if sync is None else sync
        self.writes = 0  # files written
        self.error = ""  # why the last write failed ('' once one succeeds)
        self._cond = threading.Condition()  # guards the fields below
        self._io = threading.Lock()  # one write at a time, in snapshot order
        self._snapshot: dict[str, float | int] | None = None  # the values of the newest unwritten save()
        self._requested = False  # the writer thread has a save to do
        self._closed = False
        self._last_write = -math.inf  # time.monotonic() of the last write's snapshot
        self._thread: threading.Thread | None = None

    def __getitem__(self, name: str):
        return self.values[name]

    def set(self, name: str, value) -> float | int:
        """Validated set (raises ParamError and changes nothing if refused)."""
        v = check(name, value)
        self.values[name] = v
        return v

    def load(self) -> str:
        """Load ``path`` if it exists. A bad file is left in place and defaults are kept."""
        if not self.path or not os.path.exists(self.path):
            self.load_message = f"no parameter file at {self.path}: defaults" if self.path else "defaults"
            return self.load_message
        try:
            with open(self.path, encoding="utf-8") as f:
                data = json.load(f)
            if not isinstance(data, dict):
                raise ValueError("the file does not hold a JSON object")
            staged = dict(self.values)
            for name, value in data.items():
                staged[name] = check(name, value)
        except (OSError, ValueError) as exc:
            return self.reject(str(exc))
        self.values = staged
        self.load_message = f"loaded {len(data)} parameters from {self.path}"
        return self.load_message

    def reject(self, reason: str) -> str:
        """The file cannot be used: keep it aside as ``<path>.rejected``, go on with defaults."""
        self.values = {p.name: (int(p.default) if p.type == "int" else p.default) for p in TABLE}
        kept = self.path + ".rejected"
        try:
            os.replace(self.path, kept)
        except OSError:
            kept = self.path
        self.load_message = (
            f"parameter file {self.path} not used ({reason}); defaults in use, the file is kept as {kept}"
        )
        return self.load_message

    def save(self) -> None:
        """Ask for the current values to be written: by the writer thread (debounced), or at once
        if ``sync`` or after ``close()``. Never raises on a write error (see ``flush``)."""
        if not self.path:
            return
        with self._cond:
            self._snapshot = dict(self.values)  # in the thread that changes the values
            if not (self.sync or self._closed):
                self._requested = True
                if self._thread is None:
                    self._thread = threading.Thread(target=self._run, name="param-writer", daemon=True)
                    self._thread.start()
                    atexit.register(self.close)
                self._cond.notify()
                return
        self.flush()

    def flush(self, force: bool = False) -> bool:
        """Write the pending save now, in the caller (``force``: the current values, pending or
        not). Returns whether the file holds them; a failed write is logged and stays pending."""
        if not self.path:
            return True
        with self._io:
            with self._cond:
                if force:
                    self._snapshot = dict(self.values)
                snap, self._snapshot = self._snapshot, None
                if snap is None:
                    return True
                self._last_write = time.monotonic()
            try:
                self._write(snap)
            except OSError as exc:
                with self._cond:
                    if self._snapshot is None:
                        self._snapshot = snap  # for the next save or flush to retry
                self.error = f"parameter file {self.path} not written ({exc}); values kept in memory"
                log.warning("%s, retried on the next change", self.error)
                return False
        self.writes += 1
        if self.error:
            log.warning("parameter file %s written again", self.path)
            self.error = ""
        return True

    def close(self) -> bool:
        """Stop the writer thread and flush. Later saves write at once. Returns ``flush()``'s answer."""
        with self._cond:
            self._closed = True
            thread, self._thread = self._thread, None
            self._cond.notify_all()
        if thread is not None:
            atexit.unregister(self.close)
            if thread is not threading.current_thread():
                thread.join(10.0)
        return self.flush()

    def _run(self) -> None:
        """The writer thread: PX4's autosave timing, SAVE_DELAY after the first request, at most
        one write per SAVE_INTERVAL (later requests join the pending one)."""
        while True:
            with self._cond:
                while not (self._requested or self._closed):
                    self._cond.wait()
                due = max(time.monotonic() + SAVE_DELAY, self._last_write + SAVE_INTERVAL)
                while not self._closed and (left := due - time.monotonic()) > 0:
                    self._cond.wait(left)
                if self._closed:
                    return  # close() flushes
                self._requested = False
            self.flush()

    def _write(self, values: dict[str, float | int]) -> None:
        """One atomic write: a temporary file in the same folder, fsync, rename, fsync of the folder."""
        folder = os.path.dirname(os.path.abspath(self.path))
        os.makedirs(folder, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".params-", dir=folder)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                json.dump(values, f, indent=1, sort_keys=True)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.path)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
            raise
        if hasattr(os, "O_DIRECTORY"):  # the rename itself durable (POSIX)
            dfd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)


def markdown_table() -> str:
    """The parameter list as a Markdown table (docs/parameters.md is this, regenerated)."""
    lines = ["| name | type | unit | range | default | description |", "|---|---|---|---|---|---|"]
    for p in TABLE:
        default = f"{int(p.default)}" if p.type == "int" else f"{p.default:g}"
        rng = "; ".join(f"{k} {m}" for k, m in p.values) if p.values else f"{p.min:g} … {p.max:g}"
        lines.append(f"| `{p.name}` | {p.type} | {p.unit or '—'} | {rng} | {default} | {p.description} |")
    return "\n".join(lines)
