"""The MAVLink side of the vehicle: links, streams and the microservices, and the dispatch
of what arrives. It knows messages; the flight logic it drives knows physics. A packet
can never take the process down: every handler runs inside one guard that counts and
reports what went wrong."""

from __future__ import annotations

import logging
import math
import time
import traceback

from .. import __version__
from ..commander import Mode
from ..follow import TargetFix
from . import frames, metadata, signing
from .commands import CommandService
from .dialect import (
    MAVLINK_MSG_ID_COMPONENT_INFORMATION,
    MAVLINK_MSG_ID_COMPONENT_METADATA,
    MAVLink_component_information_message,
    MAVLink_component_metadata_message,
    MAVLink_protocol_version_message,
)
from .dialect import mavlink as M
from .ftp_service import FtpService
from .log_service import LogService
from .mission_service import MissionService
from .modes import NOT_USER_SELECTABLE, ORDER, TABLE, custom_mode, from_custom_mode
from .param_service import ParamService
from .streams import BY_ID, DATA_STREAM_GROUPS, STREAMS, Scheduler

log = logging.getLogger("quadsim.mavlink")

SEVERITY = {
    "info": M.MAV_SEVERITY_INFO,
    "notice": M.MAV_SEVERITY_NOTICE,
    "warning": M.MAV_SEVERITY_WARNING,
    "critical": M.MAV_SEVERITY_CRITICAL,
    "error": M.MAV_SEVERITY_ERROR,
}
POLL_BUDGET_S = 0.002  # wall time a loop pass may spend on received messages
POLL_CHUNK = 32  # datagrams taken from one link before the next link's turn
STATUSTEXT_PER_S = 20  # wall-time cap, so that hostile input cannot turn into a STATUSTEXT flood
CAPABILITIES = (
    M.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | M.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | M.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | M.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
MISSION_MESSAGES = (
    "MISSION_REQUEST_LIST",
    "MISSION_REQUEST_INT",
    "MISSION_REQUEST",
    "MISSION_COUNT",
    "MISSION_ITEM_INT",
    "MISSION_ITEM",
    "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT",
    "MISSION_ACK",
)


def _version_number() -> int:
    major, minor, patch = (int(p) for p in __version__.split(".")[:3])
    return (major << 24) | (minor << 16) | (patch << 8) | M.FIRMWARE_VERSION_TYPE_DEV


class MavlinkServer:
    def __init__(self, vehicle, links) -> None:
        self.vehicle = vehicle
        self.links = list(links)
        phase = (0.618034 * vehicle.sysid) % 1.0  # s; the same on each of its links: a message is built once
        self.sched = {link: Scheduler(link.profile, phase) for link in self.links}
        self.params = ParamService(self, vehicle)
        self.missions = MissionService(self, vehicle)
        self.commands = CommandService(self, vehicle)
        self.logs = LogService(self, vehicle)
        self._metadata: metadata.ComponentMetadata | None = None  # built when first asked for
        self.ftp = FtpService(self, lambda: self.component_metadata.files)
        vehicle.missions = self.missions
        vehicle.commander.notify = self.statustext
        self.errors = 0  # handler exceptions caught
        self.ignored = 0  # messages for another system or not handled
        self.gcs_heartbeat_t = None  # simulation time of the last ground-station heartbeat
        self.signing_active = False
        self._st_window = (0.0, 0)
        self._st_ident = 0  # the last chunked STATUSTEXT's id (1..65535)
        self._refusal_said: dict[str, float] = {}  # what kind of input was last refused aloud, when
        self._dispatch = {
            "HEARTBEAT": self._heartbeat,
            "PARAM_REQUEST_LIST": self.params.handle,
            "PARAM_REQUEST_READ": self.params.handle,
            "PARAM_SET": self.params.handle,
            "COMMAND_LONG": self.commands.handle,
            "COMMAND_INT": self.commands.handle,
            "SET_MODE": self._set_mode,
            "SET_POSITION_TARGET_LOCAL_NED": self._setpoint_local,
            "SET_POSITION_TARGET_GLOBAL_INT": self._setpoint_global,
            "SET_ATTITUDE_TARGET": self._attitude_target,
            "MANUAL_CONTROL": self._manual_control,
            "FOLLOW_TARGET": self._follow_target,
            "REQUEST_DATA_STREAM": self._request_data_stream,
            "TIMESYNC": self._timesync,
            "FILE_TRANSFER_PROTOCOL": self.ftp.handle,
            "SETUP_SIGNING": self._setup_signing,
        }
        for name in MISSION_MESSAGES:
            self._dispatch[name] = self.missions.handle
        for name in ("LOG_REQUEST_LIST", "LOG_REQUEST_DATA", "LOG_REQUEST_END", "LOG_ERASE"):
            self._dispatch[name] = self.logs.handle
        self.retune(vehicle.speedup)

    # Who can reboot or shut this vehicle down (MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN): the runtime
    # that owns it (autopilot.runtime.Power: ``refusal(kind)`` → '' or why not, ``request(kind)``
    # after the ACK). None: UNSUPPORTED. Set on the instance; __init__ leaves it alone.
    power = None

    def rebind(self, vehicle) -> None:
        """Serve ``vehicle`` (a rebooted one) on the same links: sockets, peers heard, signing
        and ``power`` stay; the services, stream schedules (boot time 0, default rates: a reboot
        forgets SET_MESSAGE_INTERVAL) and counters start afresh; the stored mission, fence and
        rally points are kept, as a restarted PX4's. Everything
        bound to a vehicle is made in ``__init__``, so this is ``__init__`` again on the links
        (a service added there is rebound with no change here)."""
        signing = self.signing_active
        stores = self.missions.stores  # missions, fence and rally survive, as in PX4's dataman
        self.__init__(vehicle, self.links)
        self.signing_active = signing
        for mtype, items in stores.items():
            if items:
                self.missions._replace(mtype, items)
        for link in self.links:
            link.tx_fault = 0  # an injected MAVLink failure is gone after a reboot, as every failure

    @property
    def handled_messages(self) -> list[str]:
        """Every message type this vehicle acts on (the fuzz test sends all of them)."""
        return sorted(self._dispatch)

    # ---- receive -------------------------------------------------------------------------
    def poll(self, budget: float = POLL_BUDGET_S) -> int:
        """Receive and handle what has arrived, round-robin over the links in chunks, for at
        most ``budget`` s of wall time: a flood waits in the socket buffers (and overflows
        there) instead of delaying the next control step."""
        n = 0
        end = time.monotonic() + budget
        active = list(self.links)
        while active:
            for link in list(active):
                got = link.receive(POLL_CHUNK)
                if not got:
                    active.remove(link)
                    continue
                n += len(got)
                for peer, msg in got:
                    self.dispatch(link, peer, msg)
            if time.monotonic() > end:
                break
        return n

    def dispatch(self, link, peer, msg) -> None:
        sysid = self.vehicle.sysid
        tgt = getattr(msg, "target_system", 0)
        if tgt not in (0, sysid):
            self.ignored += 1
            return
        if getattr(msg, "target_component", 0) not in (0, M.MAV_COMP_ID_AUTOPILOT1) and msg.get_type() not in (
            "SET_POSITION_TARGET_LOCAL_NED",
            "SET_POSITION_TARGET_GLOBAL_INT",
            "SET_ATTITUDE_TARGET",
        ):
            self.ignored += 1
            return
        handler = self._dispatch.get(msg.get_type())
        if handler is None:
            self.ignored += 1
            return
        try:
            handler(link, peer, msg)
        except Exception as exc:  # the vehicle never dies of a packet
            self.errors += 1
            log.warning("error handling %s: %s\n%s", msg.get_type(), exc, traceback.format_exc(limit=3))
            self.statustext("error", f"{msg.get_type()} not handled: {type(exc).__name__}")

    def _heartbeat(self, link, peer, msg) -> None:
        if msg.type == M.MAV_TYPE_GCS:
            self.gcs_heartbeat_t = self.vehicle.core.t
            self.vehicle.failsafes.gcs_heartbeat_t = self.vehicle.core.t

    def _set_mode(self, link, peer, msg) -> None:
        if not msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.statustext("warning", "SET_MODE: only custom (PX4) modes are supported")
            return
        mode = from_custom_mode(msg.custom_mode)
        if mode is None:
            self.statustext("warning", f"SET_MODE: custom mode {msg.custom_mode:#x} is not available")
            return
        ok, reason = self.vehicle.commander.set_mode(mode)
        if not ok:
            self.statustext("warning", f"Mode change denied: {reason}")

    def _setpoint_time(self, msg) -> float:
        """When the setpoint is meant for: its time_boot_ms if the sender stamped it with the
        vehicle's clock (within COM_OF_LOSS_T of now), else its arrival. A stamped stream is
        then extrapolated exactly, whatever the network latency."""
        now = self.vehicle.core.t
        stamp = msg.time_boot_ms / 1000.0
        if stamp > 0 and abs(stamp - now) <= float(self.vehicle.params["COM_OF_LOSS_T"]):
            return stamp  # a little ahead is fine too: the reference is extrapolated back to now
        return now

    def refuse_input(self, what: str, reason: str) -> None:
        """A setpoint or stick input that cannot be flown: counted, the last valid one is held,
        and said in a STATUSTEXT (at most once a second per kind, so a bad stream cannot flood)."""
        self.vehicle.inputs_refused += 1
        now = time.monotonic()
        if now - self._refusal_said.get(what, -1e9) >= 1.0:
            self._refusal_said[what] = now
            self.statustext("warning", f"{what} rejected: {reason}")

    def _setpoint_local(self, link, peer, msg) -> None:
        try:
            sp = frames.setpoint_from_local_ned(msg, self._setpoint_time(msg), self.vehicle.core.est)
        except ValueError as exc:
            self.refuse_input("Offboard setpoint", str(exc))
            return
        self.vehicle.commander.offboard_setpoint(sp)

    def _setpoint_global(self, link, peer, msg) -> None:
        try:
            sp = frames.setpoint_from_global_int(msg, self._setpoint_time(msg), self.vehicle.home)
        except ValueError as exc:
            self.refuse_input("Offboard setpoint", str(exc))
            return
        self.vehicle.commander.offboard_setpoint(sp)

    def _attitude_target(self, link, peer, msg) -> None:
        try:
            sp = frames.attitude_setpoint_from_msg(msg, self._setpoint_time(msg))
        except ValueError as exc:
            self.refuse_input("Attitude setpoint", str(exc))
            return
        self.vehicle.commander.offboard_attitude(sp)

    def _manual_control(self, link, peer, msg) -> None:
        if int(msg.target) not in (0, self.vehicle.sysid):
            self.ignored += 1
            return
        try:
            sticks = frames.sticks_from_manual_control(msg)
        except ValueError as exc:
            self.refuse_input("Manual control", str(exc))
            return
        if not self.vehicle.commander.manual_input(*sticks):
            self.ignored += 1  # COM_RC_IN_MODE takes no MAVLink sticks (as PX4: silently)

    def _follow_target(self, link, peer, msg) -> None:
        """FOLLOW_TARGET (a ground station's position, for Follow Me): put in the flight-core
        frame and handed to the commander; one that cannot be a position, or is older than the
        last one taken, is ignored, counted (IN_REJECT) and said (once a second)."""
        lat, lon, alt = msg.lat / 1e7, msg.lon / 1e7, float(msg.alt)
        if not (-90 <= lat <= 90 and -180 <= lon <= 180) or (msg.lat == 0 and msg.lon == 0):
            self.refuse_input("FOLLOW_TARGET", f"{lat:g}, {lon:g} is not a target position")
            return
        if not math.isfinite(alt) or abs(alt) > 1e5:
            self.refuse_input("FOLLOW_TARGET", f"altitude {alt!r} m is not an altitude")
            return
        v = self.vehicle
        x, y = v.home.to_local(lat, lon)
        z = v.home.amsl_to_local_z(alt)
        vel = None
        if int(msg.est_capabilities) & 2:  # velocity given (NED)
            n, e, d = (float(c) for c in msg.vel)
            if all(math.isfinite(c) for c in (n, e, d)):
                vel = frames.ned_to_enu(n, e, d)
        why = v.commander.follow_target(TargetFix(v.core.t, int(msg.timestamp), (x, y, z), vel))
        if why:
            self.refuse_input("FOLLOW_TARGET", why)

    def _request_data_stream(self, link, peer, msg) -> None:
        sid, rate, start = int(msg.req_stream_id), float(msg.req_message_rate), int(msg.start_stop)
        if not math.isfinite(rate) or rate > 1000.0:
            self.statustext("warning", f"REQUEST_DATA_STREAM: rate {rate} Hz refused")
            return
        names = (
            [s.name for s in STREAMS if s.name != "HEARTBEAT"]
            if sid == M.MAV_DATA_STREAM_ALL
            else DATA_STREAM_GROUPS.get(sid, [])
        )
        sched = self.sched[link]
        for s in STREAMS:
            if s.name in names:
                sched.set_interval(s.msg_id, 0.0 if not start else (None if rate <= 0 else 1.0 / rate))

    def _timesync(self, link, peer, msg) -> None:
        if msg.tc1 == 0:
            now_ns = int(self.vehicle.core.t * 1e9)
            link.send_to(M.MAVLink_timesync_message(now_ns, msg.ts1), peer.addr)

    def set_signing_key(self, key: bytes | None, initial_timestamp: int = 0) -> None:
        """Sign and check with ``key`` on every link (None or all zeros: no signing)."""
        state = None if key is None or not any(key) else signing.new_state(key, initial_timestamp)
        for link in self.links:
            link.set_signing(state)
        self.signing_active = state is not None

    _said_param_error = ""

    def _setup_signing(self, link, peer, msg) -> None:
        # With a key set, this message only arrives here if it was signed with that key.
        if self.vehicle.commander.armed:
            self.statustext("warning", "Signing: key change refused while armed")
            return
        key = bytes(msg.secret_key)
        self.set_signing_key(key, int(msg.initial_timestamp))
        self.statustext("info", "Signing: key set" if self.signing_active else "Signing: disabled")

    @property
    def component_metadata(self) -> metadata.ComponentMetadata:
        """The general and parameter metadata files (autopilot.mavlink.metadata), built from the
        parameter table at the first request and kept: served over MAVLink FTP (``self.ftp``)."""
        if self._metadata is None:
            self._metadata = metadata.build()
        return self._metadata

    # ---- send ------------------------------------------------------------------------------
    def send_due(self) -> None:
        t = self.vehicle.core.t
        built: dict = {}  # a message due on several links at this instant is built once
        for link in self.links:
            for mid in self.sched[link].due(t):
                try:
                    msgs = built.get(mid)
                    if msgs is None:
                        msgs = built[mid] = list(BY_ID[mid].messages(self.vehicle))
                    for m in msgs:
                        link.send(m)
                except Exception as exc:  # a stream that cannot be built must not stop the loop
                    self.errors += 1
                    if self.errors <= 10:
                        log.warning("stream %s failed: %s\n%s", BY_ID[mid].name, exc, traceback.format_exc(limit=3))

    def flush(self) -> None:
        """Send what the links hold (the real-time loop calls this once per pass)."""
        for link in self.links:
            link.flush()

    def set_tx_fault(self, ftype: int) -> None:
        """An injected MAVLink-signal failure: every link stops sending (OFF), loses half of what
        it sends (INTERMITTENT) or is well again (OK). Receiving goes on, so it can be undone."""
        for link in self.links:
            link.tx_fault = ftype

    def broadcast(self, msg) -> None:
        for link in self.links:
            link.send(msg)

    def statustext(self, severity: str, text: str) -> None:
        now = time.monotonic()
        start, count = self._st_window
        if now - start > 1.0:
            start, count = now, 0
        if count >= STATUSTEXT_PER_S:
            return
        self._st_window = (start, count + 1)
        log.info("STATUSTEXT %s: %s", severity, text)
        if getattr(self.vehicle, "flight_log", None) is not None:  # a ULog 'L' message in the flight's log
            self.vehicle.flight_log.text(severity, text)
        data = text.encode("utf-8", "replace")
        sev = SEVERITY.get(severity, M.MAV_SEVERITY_INFO)
        if len(data) <= 50:
            self.broadcast(M.MAVLink_statustext_message(sev, data, 0, 0))
            return
        self._st_ident = self._st_ident % 65535 + 1
        # A receiver knows the last chunk by its NUL padding; a text that fills its last chunk
        # exactly gets an empty one after it.
        for i in range(0, len(data) + (len(data) % 50 == 0), 50):
            self.broadcast(M.MAVLink_statustext_message(sev, data[i : i + 50], self._st_ident, i // 50))

    def pump(self) -> None:
        self.params.pump()
        self.missions.pump()
        self.logs.pump()
        self.ftp.pump()
        err = self.vehicle.params.error  # set by the parameter file's writer thread
        if err != self._said_param_error:
            self._said_param_error = err
            if err:
                self.statustext("critical", err[:150])

    def retune(self, speedup: float) -> None:
        for s in self.sched.values():
            s.retune(speedup)

    # ---- message requests -----------------------------------------------------------------
    def autopilot_version(self):
        sysid = self.vehicle.sysid
        return M.MAVLink_autopilot_version_message(
            CAPABILITIES,
            _version_number(),
            0,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0x1209,
            0x5153,
            0x5153000 + sysid,
            [0] * 18,
        )

    def protocol_version(self):
        return MAVLink_protocol_version_message(200, 100, 200, [0] * 8, [0] * 8)

    def component_metadata_message(self, msg_id: int = MAVLINK_MSG_ID_COMPONENT_METADATA):
        """COMPONENT_METADATA, or the older COMPONENT_INFORMATION QGroundControl asks for when that
        is refused: the MAVLink-FTP URI and CRC of the general metadata file, as PX4 answers."""
        md = self.component_metadata
        t = self.vehicle.time_boot_ms
        if msg_id == MAVLINK_MSG_ID_COMPONENT_INFORMATION:
            return MAVLink_component_information_message(t, md.general_crc, metadata.GENERAL_URI, 0, "")
        return MAVLink_component_metadata_message(t, md.general_crc, metadata.GENERAL_URI)

    def available_modes(self, index: int = 0) -> list:
        n = len(ORDER)
        out = []
        for i, mode in enumerate(ORDER, start=1):
            if index and i != index:
                continue
            main, sub, name, std = TABLE[mode]
            props = M.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE if mode in NOT_USER_SELECTABLE else 0
            out.append(M.MAVLink_available_modes_message(n, i, std, custom_mode(mode), props, name.encode()))
        return out

    def on_request(self, msg_id: int, param2: float, link):
        """Messages answering REQUEST_MESSAGE for ``msg_id``, or None if it cannot be requested."""
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return [self.autopilot_version()]
        if msg_id == 300:
            return [self.protocol_version()]
        if msg_id == M.MAVLINK_MSG_ID_AVAILABLE_MODES:
            idx = int(param2) if math.isfinite(param2) and param2 > 0 else 0
            msgs = self.available_modes(idx)
            return msgs or None
        if msg_id == M.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            return None
        if msg_id in (MAVLINK_MSG_ID_COMPONENT_METADATA, MAVLINK_MSG_ID_COMPONENT_INFORMATION):
            return [self.component_metadata_message(msg_id)]
        stream = BY_ID.get(msg_id)
        if stream is None:
            return None
        return stream.messages(self.vehicle)

    def set_interval(self, link, msg_id: int, interval_us: float) -> None:
        if msg_id not in BY_ID:
            raise ValueError(f"message {msg_id} is not a stream this vehicle sends")
        if interval_us == 0:
            iv = None
        elif interval_us < 0:
            iv = 0.0
        else:
            iv = interval_us / 1e6
        self.sched[link].set_interval(msg_id, iv)

    def message_interval(self, link, msg_id: int):
        rate = self.sched[link].effective_rate(msg_id) if msg_id in BY_ID else 0.0
        us = min(int(round(1e6 / rate)), 2**31 - 1) if rate > 0 else -1
        return M.MAVLink_message_interval_message(msg_id, us)


__all__ = ["MavlinkServer", "Mode"]
