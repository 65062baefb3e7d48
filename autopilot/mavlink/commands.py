"""COMMAND_LONG / COMMAND_INT: every command gets a COMMAND_ACK, sent to whoever sent it.

Handlers return a MAV_RESULT. Lat/lon arrive as degrees in COMMAND_LONG (param5/6) and as
degE7 integers in COMMAND_INT (x/y); both are turned into the flight-core frame by
:mod:`.frames`.
"""

from __future__ import annotations

import math

from sim_bridge.state import X, Y, Z

from ..commander import Mode
from . import frames
from .dialect import mavlink as M
from .modes import STANDARD_TO_MODE, from_main_sub

ACCEPTED, DENIED, UNSUPPORTED, FAILED = (
    M.MAV_RESULT_ACCEPTED,
    M.MAV_RESULT_DENIED,
    M.MAV_RESULT_UNSUPPORTED,
    M.MAV_RESULT_FAILED,
)
FORCE_MAGIC = 21196
FAILURE_UNIT_MAVLINK = 105


class Cmd:
    """A command, whichever message carried it."""

    def __init__(self, msg) -> None:
        self.command = int(msg.command)
        self.is_int = msg.get_type() == "COMMAND_INT"
        self.p = [float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4)]
        if self.is_int:
            self.frame = int(msg.frame)
            self.lat = msg.x / 1e7
            self.lon = msg.y / 1e7
            self.latlon_given = not (msg.x == 0 and msg.y == 0) and msg.x != 0x7FFFFFFF
            self.alt = float(msg.z)
            self.p += [float("nan"), float("nan"), self.alt]
        else:
            self.frame = M.MAV_FRAME_GLOBAL
            p5, p6, p7 = float(msg.param5), float(msg.param6), float(msg.param7)
            self.p += [p5, p6, p7]
            self.lat, self.lon, self.alt = p5, p6, p7
            self.latlon_given = math.isfinite(p5) and math.isfinite(p6) and not (p5 == 0 and p6 == 0)


class CommandService:
    def __init__(self, server, vehicle) -> None:
        self.server = server
        self.vehicle = vehicle
        c = M
        self.handlers = {
            c.MAV_CMD_COMPONENT_ARM_DISARM: self.arm_disarm,
            c.MAV_CMD_NAV_TAKEOFF: self.takeoff,
            c.MAV_CMD_NAV_LAND: self.land,
            c.MAV_CMD_NAV_RETURN_TO_LAUNCH: self.rtl,
            c.MAV_CMD_NAV_LOITER_UNLIM: self.loiter,
            c.MAV_CMD_DO_SET_MODE: self.set_mode,
            c.MAV_CMD_DO_SET_STANDARD_MODE: self.set_standard_mode,
            c.MAV_CMD_DO_REPOSITION: self.reposition,
            c.MAV_CMD_DO_CHANGE_SPEED: self.change_speed,
            c.MAV_CMD_DO_ORBIT: self.orbit,
            c.MAV_CMD_DO_SET_ROI_LOCATION: self.roi_location,
            c.MAV_CMD_DO_SET_ROI_NONE: self.roi_none,
            c.MAV_CMD_DO_SET_ROI: self.roi_legacy,
            c.MAV_CMD_MISSION_START: self.mission_start,
            c.MAV_CMD_DO_SET_MISSION_CURRENT: self.set_mission_current,
            c.MAV_CMD_REQUEST_MESSAGE: self.request_message,
            c.MAV_CMD_SET_MESSAGE_INTERVAL: self.set_message_interval,
            c.MAV_CMD_GET_MESSAGE_INTERVAL: self.get_message_interval,
            c.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self.autopilot_capabilities,
            c.MAV_CMD_REQUEST_PROTOCOL_VERSION: self.protocol_version,
            c.MAV_CMD_GET_HOME_POSITION: self.get_home_position,
            c.MAV_CMD_DO_SET_HOME: self.set_home,
            c.MAV_CMD_DO_FLIGHTTERMINATION: self.flight_termination,
            c.MAV_CMD_PREFLIGHT_STORAGE: self.preflight_storage,
            c.MAV_CMD_INJECT_FAILURE: self.inject_failure,
            c.MAV_CMD_DO_MOTOR_TEST: self.motor_test,
            c.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: self.reboot_shutdown,
        }

    def handle(self, link, peer, msg) -> None:
        cmd = Cmd(msg)
        handler = self.handlers.get(cmd.command)
        self._after = None
        self._after_ack = None
        if handler is None:
            result = UNSUPPORTED
        else:
            try:
                result = handler(cmd, link, peer)
            except (ValueError, OverflowError) as exc:
                self.server.statustext("warning", f"Command {cmd.command} refused: {exc}")
                result = DENIED
        ack = M.MAVLink_command_ack_message(cmd.command, result, 0, 0, peer.sysid, peer.compid)
        link.send_to(ack, peer.addr)
        if self._after_ack is not None:
            self._after_ack()
            self._after_ack = None
        if self._after:  # messages that follow the ACK (REQUEST_MESSAGE and the like)
            for m in self._after:
                link.send_to(m, peer.addr)

    def _then(self, *messages) -> None:
        self._after = list(messages)

    def _result(self, ok_reason) -> int:
        ok, reason = ok_reason
        if not ok:
            self.server.statustext("warning", f"Denied: {reason}")
        return ACCEPTED if ok else DENIED

    # ---- flight ----------------------------------------------------------------------
    def arm_disarm(self, cmd, link, peer):
        force = abs(cmd.p[1] - FORCE_MAGIC) < 0.5
        c = self.vehicle.commander
        if cmd.p[0] == 1.0:
            ok, reason = c.arm(force=force)
            return ACCEPTED if ok else DENIED  # the reasons went out as "PreArm: ..." already
        if cmd.p[0] == 0.0:
            ok, reason = c.disarm(force=force)
            return ACCEPTED if ok else DENIED
        raise ValueError(f"param1={cmd.p[0]:g}: must be 1 (arm) or 0 (disarm)")

    def takeoff(self, cmd, link, peer):
        alt = cmd.p[6]
        if math.isinf(alt):
            raise ValueError("takeoff altitude is infinite (NaN means: the default)")
        rel = None
        if math.isfinite(alt):
            relative = cmd.is_int and cmd.frame in (
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            )
            rel = alt if relative else alt - self.vehicle.home.alt
        return self._result(self.vehicle.commander.takeoff(rel))

    def land(self, cmd, link, peer):
        return self._result(self.vehicle.commander.land())

    def rtl(self, cmd, link, peer):
        return self._result(self.vehicle.commander.rtl())

    def loiter(self, cmd, link, peer):
        return self._result(self.vehicle.commander.set_mode(Mode.LOITER))

    def set_mode(self, cmd, link, peer):
        base = int(cmd.p[0]) if math.isfinite(cmd.p[0]) else 0
        if not base & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            raise ValueError("only custom (PX4) modes are supported: set MAV_MODE_FLAG_CUSTOM_MODE_ENABLED")
        if not (math.isfinite(cmd.p[1]) and math.isfinite(cmd.p[2])):
            raise ValueError("main and sub mode must be numbers")
        mode = from_main_sub(int(cmd.p[1]), int(cmd.p[2]))
        if mode is None:
            raise ValueError(f"mode main={cmd.p[1]:g} sub={cmd.p[2]:g} is not available")
        return self._result(self.vehicle.commander.set_mode(mode))

    def set_standard_mode(self, cmd, link, peer):
        mode = STANDARD_TO_MODE.get(int(cmd.p[0]) if math.isfinite(cmd.p[0]) else -1)
        if mode is None:
            raise ValueError(f"standard mode {cmd.p[0]:g} is not available")
        return self._result(self.vehicle.commander.set_mode(mode))

    def reposition(self, cmd, link, peer):
        v = self.vehicle
        x, y, z = self._point(cmd, "position", need_latlon=False)
        if math.isfinite(cmd.p[0]) and not -1.0 <= cmd.p[0] <= 50.0:
            raise ValueError(f"speed {cmd.p[0]:g} m/s out of range")
        yaw = frames.yaw_ned_to_enu(cmd.p[3]) if math.isfinite(cmd.p[3]) else None  # rad, as PX4 and MAVSDK
        speed = cmd.p[0] if math.isfinite(cmd.p[0]) and cmd.p[0] > 0 else None
        return self._result(v.commander.reposition((x, y, z), yaw, speed))

    def _optional(self, value: float, what: str):
        """A command parameter where NaN means "keep": None for NaN, else the finite value."""
        if math.isnan(value):
            return None
        if not math.isfinite(value):
            raise ValueError(f"{what} {value!r} is not a number (NaN means: keep)")
        return float(value)

    def _point(self, cmd, what: str, need_latlon: bool, amsl: bool = False):
        """(x, y, z) in the flight-core frame of the command's lat/lon/alt; None where not given.
        ``amsl``: the altitude is above mean sea level whatever the frame says."""
        v = self.vehicle
        if cmd.latlon_given and not (-90 <= cmd.lat <= 90 and -180 <= cmd.lon <= 180):
            raise ValueError(f"{what}: {cmd.lat:g}, {cmd.lon:g} is not a latitude/longitude")
        if need_latlon and not cmd.latlon_given:
            raise ValueError(f"{what} needs a latitude and longitude")
        if math.isinf(cmd.alt) or (math.isfinite(cmd.alt) and abs(cmd.alt) > 1e5):
            raise ValueError(f"{what}: altitude {cmd.alt:g} m is not an altitude")
        frame = cmd.frame if cmd.is_int and not amsl else M.MAV_FRAME_GLOBAL
        return frames.global_to_local(
            cmd.lat if cmd.latlon_given else float("nan"),
            cmd.lon if cmd.latlon_given else float("nan"),
            cmd.alt,
            frame,
            v.home,
        )

    def orbit(self, cmd, link, peer):
        """MAV_CMD_DO_ORBIT: param1 radius (m, > 0 clockwise), param2 velocity (m/s), param3
        ORBIT_YAW_BEHAVIOUR, param4 how far round (rad, 0 = forever), centre lat/lon, altitude;
        NaN keeps the current orbit's value. The altitude is AMSL whatever the frame, as in PX4
        (MAVSDK's do_orbit sends its absolute altitude in COMMAND_INT's default relative frame)."""
        radius = self._optional(cmd.p[0], "radius")
        speed = self._optional(cmd.p[1], "velocity")
        yaw = self._optional(cmd.p[2], "yaw behaviour")
        if yaw is not None and yaw != int(yaw):
            raise ValueError(f"yaw behaviour {yaw:g} is not an ORBIT_YAW_BEHAVIOUR")
        turns = self._optional(cmd.p[3], "orbits")
        x, y, z = self._point(cmd, "orbit centre", need_latlon=False, amsl=True)
        ok, why = self.vehicle.commander.orbit(radius, speed, None if yaw is None else int(yaw), (x, y), z, turns)
        if not ok:
            self.server.statustext("warning", f"Orbit denied: {why}")
        return ACCEPTED if ok else DENIED

    def roi_location(self, cmd, link, peer):
        """MAV_CMD_DO_SET_ROI_LOCATION: face this point in Hold, Mission and Orbit."""
        x, y, z = self._point(cmd, "ROI", need_latlon=True)
        v = self.vehicle
        self.vehicle.commander.set_roi((x, y, v.commander.home[2] if z is None else z))
        self.server.statustext("info", f"ROI set: {cmd.lat:.7f}, {cmd.lon:.7f}")
        return ACCEPTED

    def roi_none(self, cmd, link, peer):
        self.vehicle.commander.set_roi(None)
        self.server.statustext("info", "ROI cleared")
        return ACCEPTED

    def roi_legacy(self, cmd, link, peer):
        """MAV_CMD_DO_SET_ROI (deprecated): param1 MAV_ROI_NONE or MAV_ROI_LOCATION."""
        if cmd.p[0] == M.MAV_ROI_NONE:
            return self.roi_none(cmd, link, peer)
        if cmd.p[0] == M.MAV_ROI_LOCATION:
            return self.roi_location(cmd, link, peer)
        self.server.statustext("warning", f"DO_SET_ROI mode {cmd.p[0]:g}: only NONE (0) and LOCATION (3)")
        return UNSUPPORTED

    def change_speed(self, cmd, link, peer):
        speed = cmd.p[1]
        if not math.isfinite(speed) or speed == -1.0:
            return ACCEPTED  # "no change"
        return self._result(self.vehicle.commander.change_speed(speed))

    def mission_start(self, cmd, link, peer):
        first = int(cmd.p[0]) if math.isfinite(cmd.p[0]) and cmd.p[0] >= 0 else 0
        return self._result(self.vehicle.commander.mission_start(first))

    def set_mission_current(self, cmd, link, peer):
        if not math.isfinite(cmd.p[0]) or cmd.p[0] < 0:
            raise ValueError(f"param1={cmd.p[0]}: mission sequence number")
        return self._result(self.vehicle.commander.set_mission_current(int(cmd.p[0])))

    def set_home(self, cmd, link, peer):
        v = self.vehicle
        if cmd.p[0] == 1.0:
            x = v.core.est
            lat, lon = v.home.to_global(x[X], x[Y])
            v.set_home(lat, lon, v.home.local_z_to_amsl(x[Z]))
            return ACCEPTED
        if not (cmd.latlon_given and math.isfinite(cmd.alt)):
            raise ValueError("DO_SET_HOME needs latitude, longitude and altitude (or param1 = 1)")
        v.set_home(cmd.lat, cmd.lon, cmd.alt)
        return ACCEPTED

    def flight_termination(self, cmd, link, peer):
        if cmd.p[0] >= 0.5:
            v = self.vehicle
            v.commander.disarm(force=True, reason="flight termination")
            v.stop_motor_test("flight termination")  # PX4's lockdown overrides a motor test too
            return ACCEPTED
        return ACCEPTED

    def preflight_storage(self, cmd, link, peer):
        action = cmd.p[0]
        if action == 1.0:
            # As PX4: this command writes at once, not debounced; FAILED if the file was not written.
            return ACCEPTED if self.vehicle.params.flush(force=True) else M.MAV_RESULT_FAILED
        if action == 2.0:
            if self.vehicle.commander.armed:
                raise ValueError("cannot reset parameters while armed")
            self.vehicle.reset_params()
            return ACCEPTED
        if action == 0.0:
            return ACCEPTED
        return UNSUPPORTED

    # ---- vehicle setup: motor test, reboot (QGroundControl's Vehicle Setup) -------------------
    def _deny(self, what: str, reason: str, result: int = DENIED) -> int:
        self.server.statustext("warning", f"{what} denied: {reason}")
        return result

    def motor_test(self, cmd, link, peer):
        """MAV_CMD_DO_MOTOR_TEST as PX4 (Commander::handle_command_motor_test): param1 motor
        (1-based), param2 MOTOR_TEST_THROTTLE_TYPE (PERCENT only), param3 throttle %, param4
        timeout s (0 or over 3 s: 3 s), param5 motor count (0 or 1), param6 order (ignored, as
        PX4). Disarmed and on the ground only; throttle outside 0..100 % is refused, not clamped."""
        v = self.vehicle
        if v.commander.armed:
            return self._deny("Motor test", "vehicle is armed")
        for i, what in enumerate(("motor", "throttle type", "throttle", "timeout")):
            if not math.isfinite(cmd.p[i]):
                return self._deny("Motor test", f"{what} (param{i + 1}) is not a number")
        throttle_type = math.floor(cmd.p[1] + 0.5)
        if throttle_type != M.MOTOR_TEST_THROTTLE_PERCENT:
            return self._deny("Motor test", f"throttle type {throttle_type}: only percent (0)", UNSUPPORTED)
        if math.isfinite(cmd.p[4]) and math.floor(cmd.p[4] + 0.5) > 1:
            return self._deny("Motor test", "one motor per command (param5 motor count 0 or 1)", UNSUPPORTED)
        ok, reason = v.motor_test(math.floor(cmd.p[0] + 0.5), cmd.p[2], cmd.p[3])
        if not ok:
            return self._deny("Motor test", reason)
        self.server.statustext("info", f"Motor test: {reason}")
        return ACCEPTED

    def reboot_shutdown(self, cmd, link, peer):
        """MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, param1 as PX4 reads it (the others, companion,
        camera, gimbal, are ignored as PX4 does): 0 nothing; 1 reboot (the ACK first; then the
        runtime restarts this vehicle's flight stack: :meth:`autopilot.runtime.Runtime.reboot`);
        2 shutdown (the process ends, as PX4's SITL, when it runs this vehicle alone); 3 reboot
        to the bootloader (there is none: a reboot, as PX4's SITL). Disarmed only, as PX4's
        ``shutdown_if_allowed``."""
        if not math.isfinite(cmd.p[0]):
            return self._deny("Reboot", "param1 is not a number")
        action = int(cmd.p[0])  # PX4: const int param1 = cmd.param1
        if action == 0:
            return ACCEPTED
        if action not in (1, 2, 3):
            return self._deny("Reboot", f"param1 {action}: 0 nothing, 1 reboot, 2 shutdown, 3 bootloader")
        what = "Shutdown" if action == 2 else "Reboot"
        if self.vehicle.commander.armed:
            return self._deny(what, "vehicle is armed")
        power = self.server.power
        if power is None:
            return self._deny(what, "not available in this process", UNSUPPORTED)
        kind = "shutdown" if action == 2 else "reboot"
        why = power.refusal(kind)
        if why:
            return self._deny(what, why)
        self.server.statustext("notice", "Shutting down" if action == 2 else "Rebooting")
        self._after_ack = lambda: power.request(kind)
        return ACCEPTED

    # ---- failure injection (PX4's SYS_FAILURE_EN / MAV_CMD_INJECT_FAILURE) -----------------
    def inject_failure(self, cmd, link, peer):
        """param1 FAILURE_UNIT, param2 FAILURE_TYPE, param3 instance (0 = all, 1-based)."""
        v = self.vehicle
        if int(v.params["SYS_FAILURE_EN"]) != 1:
            self.server.statustext("warning", "Failure injection disabled (SYS_FAILURE_EN = 0)")
            return DENIED
        for i, what in ((0, "unit"), (1, "type"), (2, "instance")):
            if not (math.isfinite(cmd.p[i]) and cmd.p[i] == int(cmd.p[i]) and cmd.p[i] >= 0):
                raise ValueError(f"failure {what} {cmd.p[i]!r} is not a whole number")
        unit, ftype, instance = int(cmd.p[0]), int(cmd.p[1]), int(cmd.p[2])
        ok, reason = v.inject_failure(unit, ftype, instance)
        if not ok:
            self.server.statustext("warning", f"Failure injection: {reason}")
            return UNSUPPORTED
        self.server.statustext("warning" if ftype else "info", f"Failure injection: {reason}")
        if unit == FAILURE_UNIT_MAVLINK:  # after this ACK the links obey it
            self._after_ack = lambda: self.server.set_tx_fault(ftype)
        return ACCEPTED

    # ---- messages on request ---------------------------------------------------------------
    def request_message(self, cmd, link, peer):
        if not (math.isfinite(cmd.p[0]) and 0 <= cmd.p[0] <= 16777215):
            raise ValueError("param1 must be a message id")
        msgs = self.server.on_request(int(cmd.p[0]), cmd.p[1], link)
        if msgs is None:
            raise ValueError(f"message {int(cmd.p[0])} cannot be requested")
        self._then(*msgs)
        return ACCEPTED

    def autopilot_capabilities(self, cmd, link, peer):
        self._then(self.server.autopilot_version())
        return ACCEPTED

    def get_home_position(self, cmd, link, peer):
        self._then(*self.server.on_request(M.MAVLINK_MSG_ID_HOME_POSITION, 0.0, link))
        return ACCEPTED

    def protocol_version(self, cmd, link, peer):
        self._then(self.server.protocol_version())
        return ACCEPTED

    def set_message_interval(self, cmd, link, peer):
        mid, us = cmd.p[0], cmd.p[1]
        if not (math.isfinite(mid) and math.isfinite(us) and 0 <= mid <= 16777215):
            raise ValueError("message id and interval must be numbers")
        self.server.set_interval(link, int(mid), us)
        return ACCEPTED

    def get_message_interval(self, cmd, link, peer):
        if not (math.isfinite(cmd.p[0]) and 0 <= cmd.p[0] <= 65535):
            raise ValueError("param1 must be a message id (0..65535)")
        self._then(self.server.message_interval(link, int(cmd.p[0])))
        return ACCEPTED
