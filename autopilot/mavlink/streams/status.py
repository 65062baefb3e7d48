"""Status streams: heartbeat, system status, landed state, battery, time, mission, mode,
and the project's own values."""

from __future__ import annotations

import math

from sim_bridge.state import X, Y, Z

from ...commander import STICK_MODES, Mode
from .. import frames
from ..dialect import mavlink as M
from ..modes import custom_mode
from .base import _SENSORS, AUTO_MODES, LANDED, Stream


class Heartbeat(Stream):
    name, msg_id, rates = "HEARTBEAT", M.MAVLINK_MSG_ID_HEARTBEAT, (1.0, 1.0)

    def build(self, v):
        c = v.commander
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_STABILIZE_ENABLED
        if c.mode in AUTO_MODES:
            base |= M.MAV_MODE_FLAG_AUTO_ENABLED | M.MAV_MODE_FLAG_GUIDED_ENABLED
        elif c.mode in STICK_MODES:  # as PX4: the pilot's sticks fly it
            base |= M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
            if c.mode is Mode.POSCTL:
                base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
        else:
            base |= M.MAV_MODE_FLAG_GUIDED_ENABLED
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
        health = M.MAV_SYS_STATUS_SENSOR_BATTERY if b.remaining > 0.0 else 0
        for name, ok in v.health.sys_status().items():
            if ok:
                health |= getattr(M, "MAV_SYS_STATUS_" + ("AHRS" if name == "AHRS" else "SENSOR_" + name))
        prearm = M.MAV_SYS_STATUS_PREARM_CHECK
        if not v.commander.prearm_failures() or v.commander.armed:
            health |= prearm
        # Manual control (PX4): enabled always, present and healthy while sticks arrive.
        rc = M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
        present = _SENSORS | prearm
        if v.commander.manual_control_valid():
            present |= rc
            health |= rc
        return M.MAVLink_sys_status_message(
            present,
            _SENSORS | prearm | rc,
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


class ExtendedSysState(Stream):
    name, msg_id, rates = "EXTENDED_SYS_STATE", M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, (1.0, 5.0)

    def build(self, v):
        return M.MAVLink_extended_sys_state_message(M.MAV_VTOL_STATE_UNDEFINED, LANDED[v.commander.landed_state])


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
        from ..modes import TABLE

        mode = v.commander.mode
        cm = custom_mode(mode)
        return M.MAVLink_current_mode_message(TABLE[mode][3], cm, cm)


class ProjectValues(Stream):
    """The project's own values as NAMED_VALUE_FLOAT: CTL_TYPE (the controller's kind, autopilot.controllers.registry),
    TRK_ERR (m, distance from the vehicle to the reference point it is flying),
    WIND_N / WIND_E / WIND_D (N, the disturbance force being applied, local NED),
    IN_REJECT (count of setpoints and stick inputs refused as invalid since start),
    LAW_FALLBK (steps since start that flew a law's LQR fallback: an MPC solve that failed or
    timed out, a Python law that failed), MPC_SLV_MS (the MPC's last QP solve, ms; 0 when the
    LQR plan met every limit, or another controller flies)."""

    name, msg_id, rates = "NAMED_VALUE_FLOAT", M.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT, (5.0, 5.0)
    count = 8

    def messages(self, v):
        t = v.time_boot_ms
        x, r, f = v.core.truth, v.core.ref, v.core.force
        err = math.sqrt((x[X] - r[0]) ** 2 + (x[Y] - r[1]) ** 2 + (x[Z] - r[2]) ** 2) if v.core.motors_on else 0.0
        n, e, d = frames.enu_to_ned(f[0], f[1], f[2])
        return [
            M.MAVLink_named_value_float_message(t, b"CTL_TYPE", float(v.core.kind)),
            M.MAVLink_named_value_float_message(t, b"TRK_ERR", err),
            M.MAVLink_named_value_float_message(t, b"WIND_N", n),
            M.MAVLink_named_value_float_message(t, b"WIND_E", e),
            M.MAVLink_named_value_float_message(t, b"WIND_D", d),
            M.MAVLink_named_value_float_message(t, b"IN_REJECT", float(v.inputs_refused)),
            M.MAVLink_named_value_float_message(t, b"LAW_FALLBK", float(v.core.law_faults + v.core.solver_fallbacks)),
            M.MAVLink_named_value_float_message(
                t, b"MPC_SLV_MS", 1e3 * getattr(v.core.controller, "last_solve_s", 0.0)
            ),
        ]


class OrbitExecutionStatus(Stream):
    """ORBIT_EXECUTION_STATUS while orbiting, which QGroundControl draws: the radius signed
    (positive clockwise), the centre (degE7) and the altitude (m AMSL) in MAV_FRAME_GLOBAL,
    as PX4's FlightTaskOrbit reports them; nothing in other modes. PX4's 2 Hz on both links."""

    name, msg_id, rates = "ORBIT_EXECUTION_STATUS", M.MAVLINK_MSG_ID_ORBIT_EXECUTION_STATUS, (2.0, 2.0)

    def build(self, v):
        spec = v.commander.orbit_spec()
        if spec is None:
            return None
        lat, lon = v.home.to_global(spec.cx, spec.cy)
        return M.MAVLink_orbit_execution_status_message(
            v.time_usec,
            spec.radius if spec.clockwise else -spec.radius,
            M.MAV_FRAME_GLOBAL,
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            v.home.local_z_to_amsl(spec.z),
        )


class FlightInformation(Stream):
    """FLIGHT_INFORMATION, on request (MAVSDK's info plugin asks for it every second until it
    has it, and again after each disarm). As the message defines them, whatever the field
    names say: the last arming, this arming's takeoff (µs) and landing (ms), all since boot
    and 0 until they happen (takeoff and landing reset on arming); ``flight_uuid`` the flight
    number, PX4's ``COM_FLIGHT_UUID``."""

    name, msg_id, rates = "FLIGHT_INFORMATION", M.MAVLINK_MSG_ID_FLIGHT_INFORMATION, (0.0, 0.0)

    def build(self, v):
        c = v.commander

        def us(t):
            return 0 if t is None else int(t * 1e6)

        landing = 0 if c.landed_at is None else int(c.landed_at * 1000) & 0xFFFFFFFF
        uuid = int(v.params["COM_FLIGHT_UUID"])
        return M.MAVLink_flight_information_message(v.time_boot_ms, us(c.armed_at), us(c.takeoff_at), uuid, landing)
