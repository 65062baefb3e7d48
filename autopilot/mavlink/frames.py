"""The one place where the flight core's frame meets MAVLink's.

Flight core: local x east, y north, z up (ENU); body x forward, y left, z up (FLU);
ZYX Euler angles (φ, θ, ψ) with ψ measured from east, counter-clockwise.
MAVLink: local NED; body FRD; yaw from north, clockwise.

    north = y, east = x, down = −z
    roll_frd = φ, pitch_frd = −θ, yaw_ned = π/2 − ψ
    p_frd = p, q_frd = −q, r_frd = −r
"""

from __future__ import annotations

import math


def wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def ned_to_enu(n: float, e: float, d: float) -> tuple[float, float, float]:
    return e, n, -d


def enu_to_ned(x: float, y: float, z: float) -> tuple[float, float, float]:
    return y, x, -z


def yaw_ned_to_enu(yaw_ned: float) -> float:
    return wrap_pi(math.pi / 2 - yaw_ned)


def yaw_enu_to_ned(psi: float) -> float:
    return wrap_pi(math.pi / 2 - psi)


def attitude_to_ned(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """(roll, pitch, yaw) as MAVLink reports them, from the flight core's Euler angles."""
    return phi, -theta, yaw_enu_to_ned(psi)


def rates_to_frd(p: float, q: float, r: float) -> tuple[float, float, float]:
    return p, -q, -r


def quaternion_ned(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the NED→FRD rotation for ZYX angles, as ATTITUDE_QUATERNION carries it."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


# ---- positions that arrive in MAVLink frames ---------------------------------------------
F_GLOBAL, F_LOCAL_NED, F_MISSION, F_GLOBAL_REL, F_GLOBAL_INT, F_GLOBAL_REL_INT = 0, 1, 2, 3, 5, 6
F_LOCAL_OFFSET_NED, F_BODY_NED, F_BODY_OFFSET_NED, F_GLOBAL_TERRAIN_INT, F_BODY_FRD = 7, 8, 9, 11, 12
_AMSL_FRAMES = (F_GLOBAL, F_GLOBAL_INT)


def _num(v):
    return None if v is None or math.isnan(v) else float(v)


def global_to_local(lat, lon, alt, frame: int, home, allow_zero_latlon: bool = True):
    """(x east, y north, z up) about home for a WGS84 point; NaN parts → None."""
    lat, lon, alt = _num(lat), _num(lon), _num(alt)
    x = y = None
    if lat is not None and lon is not None and (allow_zero_latlon or lat != 0.0 or lon != 0.0):
        x, y = home.to_local(lat, lon)
    z = None if alt is None else (home.amsl_to_local_z(alt) if frame in _AMSL_FRAMES else home.rel_to_local_z(alt))
    return x, y, z


def mission_target(frame: int, x, y, z, home, allow_zero_latlon: bool = False):
    """Flight-core position of a mission item (None where the item leaves it open)."""
    if frame == F_LOCAL_NED:
        n, e, d = _num(x), _num(y), _num(z)
        return e, n, (None if d is None else -d)
    if frame == F_MISSION:
        return None, None, None
    return global_to_local(x, y, z, frame, home, allow_zero_latlon)


# ---- offboard setpoints ----------------------------------------------------------------
IGNORE_X, IGNORE_Y, IGNORE_Z = 1, 2, 4
IGNORE_VX, IGNORE_VY, IGNORE_VZ = 8, 16, 32
IGNORE_AX, IGNORE_AY, IGNORE_AZ = 64, 128, 256
IGNORE_YAW, IGNORE_YAW_RATE = 1024, 2048
LOCAL_SETPOINT_FRAMES = {F_LOCAL_NED, F_LOCAL_OFFSET_NED, F_BODY_NED, F_BODY_OFFSET_NED, F_BODY_FRD}
GLOBAL_SETPOINT_FRAMES = {F_GLOBAL, F_GLOBAL_REL, F_GLOBAL_INT, F_GLOBAL_REL_INT, F_GLOBAL_TERRAIN_INT}
LIMIT_POS, LIMIT_VEL, LIMIT_ACC, LIMIT_YAW_RATE = 1e5, 30.0, 30.0, 10.0


def _take(mask, bits, names, values, limit, what):
    """Per axis: the value if its bit is clear (checked finite and within ``limit``), else None."""
    out = []
    for bit, name, v in zip(bits, names, values, strict=True):
        if mask & bit:
            out.append(None)
            continue
        if not math.isfinite(v):
            raise ValueError(f"{name} is {v} but not masked out")
        if abs(v) > limit:
            raise ValueError(f"{name}={v:g} beyond the {what} limit {limit:g}")
        out.append(float(v))
    return out


def _ned_triplet_to_enu(t):
    n, e, d = t
    return e, n, (None if d is None else -d)


def _rotate_body(t, yaw_ned):
    """Body (forward, right, down) components → NED, by the vehicle's heading."""
    f, r, d = t
    if f is None and r is None:
        return None, None, d
    f, r = f or 0.0, r or 0.0
    c, s = math.cos(yaw_ned), math.sin(yaw_ned)
    return c * f - s * r, s * f + c * r, d


def setpoint_from_local_ned(msg, t: float, state):
    """SET_POSITION_TARGET_LOCAL_NED → :class:`autopilot.setpoints.Setpoint` (raises ValueError)."""
    from ..setpoints import Setpoint

    frame, mask = int(msg.coordinate_frame), int(msg.type_mask)
    if frame not in LOCAL_SETPOINT_FRAMES:
        raise ValueError(f"coordinate_frame {frame} not supported (use MAV_FRAME_LOCAL_NED)")
    pos = _take(mask, (IGNORE_X, IGNORE_Y, IGNORE_Z), ("x", "y", "z"), (msg.x, msg.y, msg.z), LIMIT_POS, "position")
    vel, acc = _vel_acc(msg, mask)
    yaw, yaw_rate = _yaws(mask, msg.yaw, msg.yaw_rate)
    here_ned = enu_to_ned(state[0], state[1], state[2])
    if frame in (F_BODY_NED, F_BODY_OFFSET_NED, F_BODY_FRD):
        heading = yaw_enu_to_ned(state[8])
        pos = _rotate_body(pos, heading)
        pos = tuple(None if p is None else p + h for p, h in zip(pos, here_ned, strict=True))
        vel, acc = _rotate_body(vel, heading), _rotate_body(acc, heading)
    elif frame == F_LOCAL_OFFSET_NED:
        pos = tuple(None if p is None else p + h for p, h in zip(pos, here_ned, strict=True))
    return Setpoint(t, _ned_triplet_to_enu(pos), _ned_triplet_to_enu(vel), _ned_triplet_to_enu(acc), yaw, yaw_rate)


def setpoint_from_global_int(msg, t: float, home):
    """SET_POSITION_TARGET_GLOBAL_INT → Setpoint (raises ValueError)."""
    from ..setpoints import Setpoint

    frame, mask = int(msg.coordinate_frame), int(msg.type_mask)
    if frame not in GLOBAL_SETPOINT_FRAMES:
        raise ValueError(f"coordinate_frame {frame} not supported (use MAV_FRAME_GLOBAL_INT or _RELATIVE_ALT_INT)")
    lat = None if mask & IGNORE_X else msg.lat_int / 1e7
    lon = None if mask & IGNORE_Y else msg.lon_int / 1e7
    if lat is not None and not -90 <= lat <= 90:
        raise ValueError(f"lat_int={msg.lat_int} is not a latitude")
    if lon is not None and not -180 <= lon <= 180:
        raise ValueError(f"lon_int={msg.lon_int} is not a longitude")
    alt = _take(mask, (IGNORE_Z,), ("alt",), (msg.alt,), LIMIT_POS, "altitude")[0]
    if (lat is None) != (lon is None):
        raise ValueError("latitude and longitude must be given together")
    x = y = None
    if lat is not None:
        x, y = home.to_local(lat, lon)
    z = None if alt is None else (home.amsl_to_local_z(alt) if frame in _AMSL_FRAMES else home.rel_to_local_z(alt))
    vel, acc = _vel_acc(msg, mask)
    yaw, yaw_rate = _yaws(mask, msg.yaw, msg.yaw_rate)
    return Setpoint(t, (x, y, z), _ned_triplet_to_enu(vel), _ned_triplet_to_enu(acc), yaw, yaw_rate)


def _vel_acc(msg, mask):
    """The velocity and acceleration (NED, None where masked) both setpoint messages carry."""
    vel = _take(
        mask, (IGNORE_VX, IGNORE_VY, IGNORE_VZ), ("vx", "vy", "vz"), (msg.vx, msg.vy, msg.vz), LIMIT_VEL, "velocity"
    )
    acc = _take(
        mask,
        (IGNORE_AX, IGNORE_AY, IGNORE_AZ),
        ("afx", "afy", "afz"),
        (msg.afx, msg.afy, msg.afz),
        LIMIT_ACC,
        "acceleration",
    )
    return vel, acc


def _yaws(mask, yaw_ned, rate_ned):
    yaw = rate = None
    if not mask & IGNORE_YAW:
        if not math.isfinite(yaw_ned):
            raise ValueError(f"yaw is {yaw_ned} but not masked out")
        yaw = yaw_ned_to_enu(float(yaw_ned))
    if not mask & IGNORE_YAW_RATE:
        if not math.isfinite(rate_ned) or abs(rate_ned) > LIMIT_YAW_RATE:
            raise ValueError(f"yaw_rate={rate_ned} invalid")
        rate = -float(rate_ned)
    return yaw, rate
