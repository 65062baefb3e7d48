"""The mission microservice for mission types MISSION, FENCE and RALLY: upload, download,
clear, set current; MISSION_CURRENT and MISSION_ITEM_REACHED while flying.

Items are kept as they were uploaded (so a download returns them unchanged); the
flight logic gets them converted to the flight-core frame by :mod:`.frames`. Transfer
timeouts are in wall time: they wait for a client over the network, which does not speed
up with the simulation (PX4's: 250 ms per request, 5 tries).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from ..navigator import Nav, NavItem
from . import frames
from .dialect import mavlink as M

RETRY_S = 0.25
RETRIES = 5

TYPES = (M.MAV_MISSION_TYPE_MISSION, M.MAV_MISSION_TYPE_FENCE, M.MAV_MISSION_TYPE_RALLY)
MISSION_COMMANDS = {
    M.MAV_CMD_NAV_WAYPOINT: Nav.WAYPOINT,
    M.MAV_CMD_NAV_TAKEOFF: Nav.TAKEOFF,
    M.MAV_CMD_NAV_LAND: Nav.LAND,
    M.MAV_CMD_NAV_RETURN_TO_LAUNCH: Nav.RTL,
    M.MAV_CMD_NAV_LOITER_TIME: Nav.LOITER_TIME,
    M.MAV_CMD_NAV_DELAY: Nav.LOITER_TIME,  # MAVSDK's loiter_time_s: hold where it is for param1 s
    M.MAV_CMD_DO_CHANGE_SPEED: Nav.CHANGE_SPEED,
    M.MAV_CMD_DO_SET_ROI_LOCATION: Nav.ROI,
    M.MAV_CMD_DO_SET_ROI_NONE: Nav.ROI_NONE,
    M.MAV_CMD_DO_SET_ROI: Nav.ROI,  # the deprecated form: param1 MAV_ROI_NONE (0) or MAV_ROI_LOCATION (3)
}
FENCE_COMMANDS = {
    M.MAV_CMD_NAV_FENCE_RETURN_POINT,
    M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
    M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
}
RALLY_COMMANDS = {M.MAV_CMD_NAV_RALLY_POINT}
ALLOWED = {
    M.MAV_MISSION_TYPE_MISSION: set(MISSION_COMMANDS),
    M.MAV_MISSION_TYPE_FENCE: FENCE_COMMANDS,
    M.MAV_MISSION_TYPE_RALLY: RALLY_COMMANDS,
}
GLOBAL_FRAMES = {
    M.MAV_FRAME_GLOBAL,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    M.MAV_FRAME_GLOBAL_INT,
    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
}
FRAMES = GLOBAL_FRAMES | {M.MAV_FRAME_LOCAL_NED, M.MAV_FRAME_MISSION}
POSITIONAL = {M.MAV_CMD_NAV_WAYPOINT, M.MAV_CMD_NAV_LOITER_TIME} | FENCE_COMMANDS | RALLY_COMMANDS


@dataclass
class Item:
    """One stored item; ``x``/``y`` in degrees (global frames) or metres (local)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: float
    y: float
    z: float
    mission_type: int

    def as_int_message(self, target_sys: int, target_comp: int):
        scale = 1e7 if self.frame in GLOBAL_FRAMES else 1e4
        x = int(round(self.x * scale)) if math.isfinite(self.x) else 0
        y = int(round(self.y * scale)) if math.isfinite(self.y) else 0
        return M.MAVLink_mission_item_int_message(
            target_sys,
            target_comp,
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            x,
            y,
            self.z,
            self.mission_type,
        )

    def as_float_message(self, target_sys: int, target_comp: int):
        return M.MAVLink_mission_item_message(
            target_sys,
            target_comp,
            self.seq,
            self.frame,
            self.command,
            self.current,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
            self.mission_type,
        )


def item_from_message(msg) -> Item:
    is_int = msg.get_type() == "MISSION_ITEM_INT"
    frame = int(msg.frame)
    if is_int:
        scale = 1e7 if frame in GLOBAL_FRAMES else 1e4
        x, y = msg.x / scale, msg.y / scale
    else:
        x, y = float(msg.x), float(msg.y)
    return Item(
        int(msg.seq),
        frame,
        int(msg.command),
        int(msg.current),
        int(msg.autocontinue),
        float(msg.param1),
        float(msg.param2),
        float(msg.param3),
        float(msg.param4),
        x,
        y,
        float(msg.z),
        int(getattr(msg, "mission_type", 0)),
    )


def validate(item: Item, mission_type: int) -> int:
    """MAV_MISSION_ACCEPTED or the MAV_MISSION_RESULT saying what is wrong with the item."""
    if item.command not in ALLOWED[mission_type]:
        return M.MAV_MISSION_UNSUPPORTED
    if item.frame not in FRAMES:
        return M.MAV_MISSION_UNSUPPORTED_FRAME
    if item.command in POSITIONAL and item.frame == M.MAV_FRAME_MISSION:
        return M.MAV_MISSION_UNSUPPORTED_FRAME
    for k, v in enumerate((item.param1, item.param2, item.param3), start=1):
        if math.isinf(v) or abs(v) > 1e7:
            return getattr(M, f"MAV_MISSION_INVALID_PARAM{k}")
    if math.isinf(item.param4):
        return M.MAV_MISSION_INVALID_PARAM4
    if item.frame in GLOBAL_FRAMES:
        if not (math.isnan(item.x) or -90 <= item.x <= 90):
            return M.MAV_MISSION_INVALID_PARAM5_X
        if not (math.isnan(item.y) or -180 <= item.y <= 180):
            return M.MAV_MISSION_INVALID_PARAM6_Y
    elif not (math.isnan(item.x) or abs(item.x) <= 1e5):
        return M.MAV_MISSION_INVALID_PARAM5_X
    elif not (math.isnan(item.y) or abs(item.y) <= 1e5):
        return M.MAV_MISSION_INVALID_PARAM6_Y
    if not (math.isnan(item.z) or abs(item.z) <= 1e5):
        return M.MAV_MISSION_INVALID_PARAM7
    if item.command == M.MAV_CMD_NAV_WAYPOINT and (math.isnan(item.x) or math.isnan(item.y)):
        return M.MAV_MISSION_INVALID_PARAM5_X if math.isnan(item.x) else M.MAV_MISSION_INVALID_PARAM6_Y
    if item.command in (M.MAV_CMD_NAV_LOITER_TIME, M.MAV_CMD_NAV_DELAY) and not (0 <= item.param1 <= 1e5):
        return M.MAV_MISSION_INVALID_PARAM1
    if item.command == M.MAV_CMD_DO_SET_ROI and item.param1 not in (M.MAV_ROI_NONE, M.MAV_ROI_LOCATION):
        return M.MAV_MISSION_INVALID_PARAM1  # ROI on a waypoint or a target: not supported
    roi_at = item.command == M.MAV_CMD_DO_SET_ROI_LOCATION or (
        item.command == M.MAV_CMD_DO_SET_ROI and item.param1 == M.MAV_ROI_LOCATION
    )
    if roi_at and (item.frame == M.MAV_FRAME_MISSION or math.isnan(item.x) or math.isnan(item.y)):
        return M.MAV_MISSION_INVALID_PARAM5_X if math.isnan(item.x) else M.MAV_MISSION_INVALID_PARAM6_Y
    return M.MAV_MISSION_ACCEPTED


def to_nav(item: Item, home) -> NavItem:
    target = frames.mission_target(
        item.frame, item.x, item.y, item.z, home, allow_zero_latlon=item.command == M.MAV_CMD_NAV_WAYPOINT
    )
    kind = MISSION_COMMANDS[item.command]
    if item.command == M.MAV_CMD_DO_SET_ROI and item.param1 == M.MAV_ROI_NONE:
        kind = Nav.ROI_NONE
    yaw = None
    if kind in (Nav.WAYPOINT,) and math.isfinite(item.param4):
        yaw = frames.yaw_ned_to_enu(math.radians(item.param4))
    if kind is Nav.WAYPOINT:
        return NavItem(item.seq, kind, target, hold_s=max(0.0, item.param1), radius=max(0.0, item.param2), yaw=yaw)
    if kind is Nav.LOITER_TIME:
        return NavItem(item.seq, kind, target, hold_s=max(0.0, item.param1))
    if kind is Nav.CHANGE_SPEED:
        return NavItem(item.seq, kind, speed=item.param2 if item.param2 > 0 else None)
    if kind is Nav.TAKEOFF:
        return NavItem(item.seq, kind, (None, None, target[2]))
    return NavItem(item.seq, kind, target)


def fence_regions(items: list[Item], home) -> list:
    """FENCE items → the failsafe's regions in the flight-core frame (polygons: runs of
    vertices whose param1 is the vertex count; circles: param1 is the radius)."""
    regions = []
    i = 0
    while i < len(items):
        it = items[i]
        inclusion = it.command in (M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION)
        x, y, _ = frames.mission_target(it.frame, it.x, it.y, 0.0, home, allow_zero_latlon=True)
        if it.command in (M.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, M.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            if x is not None and it.param1 > 0:
                regions.append(("circle", inclusion, (x, y, it.param1)))
            i += 1
        elif it.command in (M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            n = max(1, int(it.param1))
            pts = []
            for v in items[i : i + n]:
                px, py, _ = frames.mission_target(v.frame, v.x, v.y, 0.0, home, allow_zero_latlon=True)
                if px is not None:
                    pts.append((px, py))
            if len(pts) >= 3:
                regions.append(("polygon", inclusion, pts))
            i += n
        else:
            i += 1  # return point: not a region
    return regions


class Upload:
    def __init__(self, link, peer, mission_type: int, count: int) -> None:
        self.link, self.peer, self.mission_type, self.count = link, peer, mission_type, count
        self.items: list[Item] = []
        self.deadline = 0.0
        self.tries = 0


class MissionService:
    def __init__(self, server, vehicle) -> None:
        self.server = server
        self.vehicle = vehicle
        self.stores: dict[int, list[Item]] = {t: [] for t in TYPES}
        self.upload: Upload | None = None
        self.current_seq = 0
        vehicle.commander.on_item_reached = self._reached
        vehicle.commander.on_mission_current = self._current

    # ---- telemetry -------------------------------------------------------------------
    def current_message(self):
        c = self.vehicle.commander
        total = len(self.stores[M.MAV_MISSION_TYPE_MISSION])
        if total == 0:
            state = M.MISSION_STATE_NO_MISSION
        elif c.mission_finished:
            state = M.MISSION_STATE_COMPLETE
        elif c.mode.name == "MISSION" and c.armed:
            state = M.MISSION_STATE_ACTIVE
        elif self.current_seq > 0:
            state = M.MISSION_STATE_PAUSED
        else:
            state = M.MISSION_STATE_NOT_STARTED
        return M.MAVLink_mission_current_message(self.current_seq, total, state, 0)

    def _reached(self, seq: int) -> None:
        self.server.broadcast(M.MAVLink_mission_item_reached_message(seq))

    def _current(self, seq: int) -> None:
        self.current_seq = seq
        self.server.broadcast(self.current_message())

    def reload(self) -> None:
        """Hand the mission to the flight logic again (after an upload or a home change)."""
        items = self.stores[M.MAV_MISSION_TYPE_MISSION]
        self.vehicle.commander.load_mission([to_nav(i, self.vehicle.home) for i in items])
        self.current_seq = 0

    # ---- protocol ----------------------------------------------------------------------
    def _ack(self, link, peer, result: int, mission_type: int) -> None:
        link.send_to(M.MAVLink_mission_ack_message(peer.sysid, peer.compid, result, mission_type), peer.addr)

    def handle(self, link, peer, msg) -> None:
        t = msg.get_type()
        mtype = int(getattr(msg, "mission_type", 0))
        clear_all = t == "MISSION_CLEAR_ALL" and mtype == M.MAV_MISSION_TYPE_ALL
        if t not in ("MISSION_ACK", "MISSION_SET_CURRENT") and mtype not in TYPES and not clear_all:
            self._ack(link, peer, M.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if t == "MISSION_REQUEST_LIST":
            count = len(self.stores[mtype])
            link.send_to(M.MAVLink_mission_count_message(peer.sysid, peer.compid, count, mtype), peer.addr)
        elif t in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            store = self.stores[mtype]
            seq = int(msg.seq)
            if self.upload is not None and self.upload.peer is peer:
                return  # a request from the uploader during its upload makes no sense; ignore
            if not (0 <= seq < len(store)):
                self._ack(link, peer, M.MAV_MISSION_INVALID_SEQUENCE, mtype)
                return
            item = store[seq]
            m = (
                item.as_int_message(peer.sysid, peer.compid)
                if t == "MISSION_REQUEST_INT"
                else item.as_float_message(peer.sysid, peer.compid)
            )
            link.send_to(m, peer.addr)
        elif t == "MISSION_COUNT":
            count = int(msg.count)
            if count > 1000:
                self._ack(link, peer, M.MAV_MISSION_NO_SPACE, mtype)
                return
            if count == 0:
                self._replace(mtype, [])
                self._ack(link, peer, M.MAV_MISSION_ACCEPTED, mtype)
                return
            self.upload = Upload(link, peer, mtype, count)
            self._request_next()
        elif t in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            self._item(link, peer, msg, mtype)
        elif t == "MISSION_CLEAR_ALL":
            if mtype == M.MAV_MISSION_TYPE_ALL:
                for mt in TYPES:
                    self._replace(mt, [])
            else:
                self._replace(mtype, [])
            self._ack(link, peer, M.MAV_MISSION_ACCEPTED, mtype)
        elif t == "MISSION_SET_CURRENT":
            ok, why = self.vehicle.commander.set_mission_current(int(msg.seq))
            if not ok:
                self.server.statustext("warning", f"Mission: set current refused: {why}")
                self.server.broadcast(self.current_message())
        # MISSION_ACK from a client ends a download: nothing to do.

    def _item(self, link, peer, msg, mtype) -> None:
        up = self.upload
        if up is None or up.peer is not peer:
            return  # not uploading: a stray item
        if mtype != up.mission_type:
            self._ack(link, peer, M.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        seq = int(msg.seq)
        expected = len(up.items)
        if seq < expected:
            return  # a duplicate of an item already taken
        if seq > expected:
            self._request_next()
            return
        item = item_from_message(msg)
        result = validate(item, mtype)
        if result != M.MAV_MISSION_ACCEPTED:
            self.upload = None
            self.server.statustext("warning", f"Mission upload refused: item {seq} (command {item.command})")
            self._ack(link, peer, result, mtype)
            return
        up.items.append(item)
        if len(up.items) == up.count:
            self.upload = None
            self._replace(mtype, up.items)
            self._ack(link, peer, M.MAV_MISSION_ACCEPTED, mtype)
        else:
            up.tries = 0
            self._request_next()

    def _request_next(self) -> None:
        up = self.upload
        seq = len(up.items)
        m = M.MAVLink_mission_request_int_message(up.peer.sysid, up.peer.compid, seq, up.mission_type)
        up.link.send_to(m, up.peer.addr)
        up.deadline = time.monotonic() + RETRY_S

    def _replace(self, mtype: int, items: list[Item]) -> None:
        self.stores[mtype] = list(items)
        if mtype == M.MAV_MISSION_TYPE_MISSION:
            self.reload()
            self.server.broadcast(self.current_message())
        elif mtype == M.MAV_MISSION_TYPE_FENCE:
            self.vehicle.failsafes.fence = fence_regions(items, self.vehicle.home)

    def pump(self) -> None:
        up = self.upload
        if up is not None and time.monotonic() > up.deadline:
            up.tries += 1
            if up.tries > RETRIES:
                self.upload = None
                self.server.statustext("warning", "Mission upload timed out")
                self._ack(up.link, up.peer, M.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)
            else:
                self._request_next()
