"""Telemetry streams: one class per message, PX4-like default rates, a per-link scheduler.

Rates are in **simulation** time, so a log taken at 20× holds what a 1× log holds. So that
telemetry cannot starve the control loop at high speed-up, each link has a budget of
messages per *wall* second (``WALL_BUDGET``); when speed-up × the sum of the rates exceeds
it, every interval but the heartbeat's is stretched by the same factor (reported in the
benchmark). The heartbeat is sent every simulated second, and at least once per wall
second when the simulation runs slower than real time.
"""

from __future__ import annotations

import math

from ..commander import Mode
from . import frames
from .dialect import mavlink
from .modes import custom_mode

WALL_BUDGET = 3000.0  # messages per wall second per link, heartbeat excluded
MIN_INTERVAL = 0.001  # s of simulation time: no stream faster than 1 kHz

M = mavlink
_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
)
LANDED = {
    "on_ground": M.MAV_LANDED_STATE_ON_GROUND,
    "in_air": M.MAV_LANDED_STATE_IN_AIR,
    "takeoff": M.MAV_LANDED_STATE_TAKEOFF,
    "landing": M.MAV_LANDED_STATE_LANDING,
}
AUTO_MODES = {Mode.LOITER, Mode.TAKEOFF, Mode.MISSION, Mode.RTL, Mode.LAND}


class Stream:
    name = ""
    msg_id = -1
    rates = (0.0, 0.0)  # Hz (gcs link, api link)
    count = 1  # messages per send

    def build(self, v):
        """The message to send now, or None for nothing (a subclass gives one or overrides ``messages``)."""
        return None

    def messages(self, v):
        m = self.build(v)
        return [] if m is None else [m]


class Heartbeat(Stream):
    name, msg_id, rates = "HEARTBEAT", M.MAVLINK_MSG_ID_HEARTBEAT, (1.0, 1.0)

    def build(self, v):
        c = v.commander
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED
        if c.mode in AUTO_MODES:
            base |= M.MAV_MODE_FLAG_AUTO_ENABLED
        if c.armed:
            base |= M.MAV_MODE_FLAG_SAFETY_ARMED
        if v.core.fault and not c.landed:
            state = M.MAV_STATE_EMERGENCY
        else:
            state = M.MAV_STATE_ACTIVE if c.armed else M.MAV_STATE_STANDBY
        return M.MAVLink_heartbeat_message(
            M.MAV_TYPE_QUADROTOR, M.MAV_AUTOPILOT_PX4, base, custom_mode(c.mode), state, 3
        )


class SysStatus(Stream):
    name, msg_id, rates = "SYS_STATUS", M.MAVLINK_MSG_ID_SYS_STATUS, (1.0, 5.0)

    def build(self, v):
        b = v.battery
        health = _SENSORS
        prearm = M.MAV_SYS_STATUS_PREARM_CHECK
        if not v.commander.prearm_failures() or v.commander.armed:
            health |= prearm
        return M.MAVLink_sys_status_message(
            _SENSORS | prearm,
            _SENSORS | prearm,
            health,
            int(min(1000, v.loop_load * 1000)),
            min(int(b.voltage * 1000), 65535),
            min(int(b.current * 100), 32767),
            int(round(100 * b.remaining)),
            0,
            0,
            0,
            0,
            0,
            0,
        )


class Attitude(Stream):
    name, msg_id, rates = "ATTITUDE", M.MAVLINK_MSG_ID_ATTITUDE, (50.0, 100.0)

    def build(self, v):
        x = v.core.x
        roll, pitch, yaw = frames.attitude_to_ned(x[6], x[7], x[8])
        p, q, r = frames.rates_to_frd(x[9], x[10], x[11])
        return M.MAVLink_attitude_message(v.time_boot_ms, roll, pitch, yaw, p, q, r)


class AttitudeQuaternion(Stream):
    name, msg_id, rates = "ATTITUDE_QUATERNION", M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, (50.0, 50.0)

    def build(self, v):
        x = v.core.x
        roll, pitch, yaw = frames.attitude_to_ned(x[6], x[7], x[8])
        w, qx, qy, qz = frames.quaternion_ned(roll, pitch, yaw)
        p, q, r = frames.rates_to_frd(x[9], x[10], x[11])
        return M.MAVLink_attitude_quaternion_message(v.time_boot_ms, w, qx, qy, qz, p, q, r, [0.0] * 4)


class LocalPositionNed(Stream):
    name, msg_id, rates = "LOCAL_POSITION_NED", M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, (50.0, 30.0)

    def build(self, v):
        x = v.core.x
        n, e, d = frames.enu_to_ned(x[0], x[1], x[2])
        vn, ve, vd = frames.enu_to_ned(x[3], x[4], x[5])
        return M.MAVLink_local_position_ned_message(v.time_boot_ms, n, e, d, vn, ve, vd)


class GlobalPositionInt(Stream):
    name, msg_id, rates = "GLOBAL_POSITION_INT", M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, (50.0, 50.0)

    def build(self, v):
        x = v.core.x
        lat, lon = v.home.to_global(x[0], x[1])
        vn, ve, vd = frames.enu_to_ned(x[3], x[4], x[5])
        hdg = math.degrees(frames.yaw_enu_to_ned(x[8])) % 360.0
        return M.MAVLink_global_position_int_message(
            v.time_boot_ms,
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            int(round(v.home.local_z_to_amsl(x[2]) * 1000)),
            int(round((x[2] - v.home.home_local()[2]) * 1000)),
            int(round(vn * 100)),
            int(round(ve * 100)),
            int(round(vd * 100)),
            int(round(hdg * 100)) % 36000,
        )


class GpsRawInt(Stream):
    name, msg_id, rates = "GPS_RAW_INT", M.MAVLINK_MSG_ID_GPS_RAW_INT, (5.0, 10.0)

    def build(self, v):
        x = v.core.x
        lat, lon = v.home.to_global(x[0], x[1])
        gs = math.hypot(x[3], x[4])
        cog = (math.degrees(math.atan2(x[3], x[4])) % 360.0) if gs > 0.1 else 0.0
        return M.MAVLink_gps_raw_int_message(
            v.time_usec,
            M.GPS_FIX_TYPE_3D_FIX,
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            int(round(v.home.local_z_to_amsl(x[2]) * 1000)),
            70,
            90,
            int(round(gs * 100)),
            int(round(cog * 100)) % 36000,
            14,
        )


class HomePosition(Stream):
    name, msg_id, rates = "HOME_POSITION", M.MAVLINK_MSG_ID_HOME_POSITION, (0.5, 0.5)

    def build(self, v):
        h = v.home
        n, e, d = frames.enu_to_ned(*h.home_local())
        return M.MAVLink_home_position_message(
            int(round(h.lat * 1e7)),
            int(round(h.lon * 1e7)),
            int(round(h.alt * 1000)),
            n,
            e,
            d,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            v.time_usec,
        )


class ExtendedSysState(Stream):
    name, msg_id, rates = "EXTENDED_SYS_STATE", M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, (1.0, 5.0)

    def build(self, v):
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, LANDED[v.commander.landed_state])


class VfrHud(Stream):
    name, msg_id, rates = "VFR_HUD", M.MAVLINK_MSG_ID_VFR_HUD, (4.0, 10.0)

    def build(self, v):
        x = v.core.x
        gs = math.hypot(x[3], x[4])
        hdg = int(round(math.degrees(frames.yaw_enu_to_ned(x[8])) % 360.0)) % 360
        thr = int(round(100 * v.throttle))
        return M.MAVLink_vfr_hud_message(gs, gs, hdg, thr, v.home.local_z_to_amsl(x[2]), x[5])


class BatteryStatus(Stream):
    name, msg_id, rates = "BATTERY_STATUS", M.MAVLINK_MSG_ID_BATTERY_STATUS, (0.5, 0.5)

    def build(self, v):
        b = v.battery
        cell_mv = int(b.voltage / b.cells * 1000)
        cells = [min(cell_mv, 65534)] * b.cells + [65535] * (10 - b.cells)
        rem = b.remaining
        charge = M.MAV_BATTERY_CHARGE_STATE_OK
        if rem < float(v.params["BAT_LOW_THR"]):
            charge = M.MAV_BATTERY_CHARGE_STATE_LOW
        t_left = int(b.capacity_mah * rem / 1000 / max(b.current, 0.1) * 3600)
        return M.MAVLink_battery_status_message(
            0,
            M.MAV_BATTERY_FUNCTION_ALL,
            M.MAV_BATTERY_TYPE_LIPO,
            32767,
            cells,
            min(int(b.current * 100), 32767),
            int(b.consumed_mah),
            -1,
            int(round(100 * rem)),
            t_left,
            charge,
            [0] * 4,
            0,
            0,
        )


class SystemTime(Stream):
    name, msg_id, rates = "SYSTEM_TIME", M.MAVLINK_MSG_ID_SYSTEM_TIME, (1.0, 1.0)

    def build(self, v):
        return M.MAVLink_system_time_message(v.unix_usec, v.time_boot_ms)


class MissionCurrent(Stream):
    name, msg_id, rates = "MISSION_CURRENT", M.MAVLINK_MSG_ID_MISSION_CURRENT, (1.0, 1.0)

    def build(self, v):
        return v.missions.current_message()


class CurrentMode(Stream):
    name, msg_id, rates = "CURRENT_MODE", M.MAVLINK_MSG_ID_CURRENT_MODE, (1.0, 1.0)

    def build(self, v):
        from .modes import TABLE

        mode = v.commander.mode
        cm = custom_mode(mode)
        return M.MAVLink_current_mode_message(TABLE[mode][3], cm, cm)


class ProjectValues(Stream):
    """The project's own values as NAMED_VALUE_FLOAT: CTL_TYPE (0 PD, 1 LQR, 2 LQI),
    TRK_ERR (m, distance from the vehicle to the reference point it is flying),
    WIND_N / WIND_E / WIND_D (N, the disturbance force being applied, local NED)."""

    name, msg_id, rates = "NAMED_VALUE_FLOAT", M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT, (5.0, 5.0)
    count = 5

    def messages(self, v):
        t = v.time_boot_ms
        x, r, f = v.core.x, v.core.ref, v.core.force
        err = math.sqrt((x[0] - r[0]) ** 2 + (x[1] - r[1]) ** 2 + (x[2] - r[2]) ** 2) if v.core.motors_on else 0.0
        n, e, d = frames.enu_to_ned(f[0], f[1], f[2])
        return [
            M.MAVLink_named_value_float_message(t, b"CTL_TYPE", float(v.core.kind)),
            M.MAVLink_named_value_float_message(t, b"TRK_ERR", err),
            M.MAVLink_named_value_float_message(t, b"WIND_N", n),
            M.MAVLink_named_value_float_message(t, b"WIND_E", e),
            M.MAVLink_named_value_float_message(t, b"WIND_D", d),
        ]


STREAMS = [
    Heartbeat(),
    SysStatus(),
    Attitude(),
    AttitudeQuaternion(),
    LocalPositionNed(),
    GlobalPositionInt(),
    GpsRawInt(),
    HomePosition(),
    ExtendedSysState(),
    VfrHud(),
    BatteryStatus(),
    SystemTime(),
    MissionCurrent(),
    CurrentMode(),
    ProjectValues(),
]
BY_ID = {s.msg_id: s for s in STREAMS}

# REQUEST_DATA_STREAM groups (ArduPilot's grouping of the same messages).
DATA_STREAM_GROUPS = {
    M.MAV_DATA_STREAM_EXTENDED_STATUS: ["SYS_STATUS", "GPS_RAW_INT", "MISSION_CURRENT", "EXTENDED_SYS_STATE"],
    M.MAV_DATA_STREAM_POSITION: ["GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"],
    M.MAV_DATA_STREAM_EXTRA1: ["ATTITUDE", "ATTITUDE_QUATERNION"],
    M.MAV_DATA_STREAM_EXTRA2: ["VFR_HUD"],
    M.MAV_DATA_STREAM_EXTRA3: ["BATTERY_STATUS", "SYSTEM_TIME", "HOME_POSITION", "NAMED_VALUE_FLOAT"],
}


class Scheduler:
    """Which stream is due on one link, in simulation time."""

    def __init__(self, profile: str) -> None:
        col = 0 if profile == "gcs" else 1
        self.default = {s.msg_id: (1.0 / s.rates[col] if s.rates[col] > 0 else 0.0) for s in STREAMS}
        self.interval = dict(self.default)  # s of simulation time; 0 = off
        self.next_due = {mid: 0.0 for mid in self.interval}
        self.stretch = 1.0
        self.speedup = 1.0

    def set_interval(self, msg_id: int, interval_s: float | None) -> None:
        """``None`` = the default rate; 0 = off; anything else at most 1 kHz of simulation time."""
        if interval_s is None:
            self.interval[msg_id] = self.default[msg_id]
        else:
            self.interval[msg_id] = 0.0 if interval_s <= 0.0 else max(MIN_INTERVAL, interval_s)
        self.next_due[msg_id] = 0.0
        self.retune(self.speedup)

    def retune(self, speedup: float) -> None:
        self.speedup = speedup
        rate = sum(BY_ID[mid].count / iv for mid, iv in self.interval.items() if iv > 0 and mid != Heartbeat.msg_id)
        self.stretch = max(1.0, speedup * rate / WALL_BUDGET)

    def due(self, t: float) -> list[int]:
        out = []
        for mid, iv in self.interval.items():
            if iv <= 0.0 or t < self.next_due[mid]:
                continue
            if mid == Heartbeat.msg_id:
                step = iv * min(1.0, self.speedup)
            else:
                step = iv * self.stretch
            nxt = self.next_due[mid] + step
            self.next_due[mid] = nxt if nxt > t else t + step
            out.append(mid)
        return out

    def effective_rate(self, msg_id: int) -> float:
        iv = self.interval.get(msg_id, 0.0)
        return 0.0 if iv <= 0 else 1.0 / (iv * (1.0 if msg_id == Heartbeat.msg_id else self.stretch))
