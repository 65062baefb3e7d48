"""The parameter microservice: PARAM_REQUEST_LIST / _READ / PARAM_SET → PARAM_VALUE.

Integers travel byte-wise in PARAM_VALUE's float field (MAV_PARAM_TYPE_INT32, PX4's
encoding, which QGroundControl and MAVSDK use for MAV_AUTOPILOT_PX4). A set that is
refused changes nothing: the answer is PARAM_VALUE with the unchanged value (the echo
clients wait for) and a STATUSTEXT that says why; an unknown name gets PARAM_ERROR.
"""

from __future__ import annotations

import math
import struct

from .. import params as P
from .dialect import mavlink as M

INT_TYPES = {
    M.MAV_PARAM_TYPE_UINT8,
    M.MAV_PARAM_TYPE_INT8,
    M.MAV_PARAM_TYPE_UINT16,
    M.MAV_PARAM_TYPE_INT16,
    M.MAV_PARAM_TYPE_UINT32,
    M.MAV_PARAM_TYPE_INT32,
}
LIST_BATCH = 40  # PARAM_VALUEs sent per loop iteration while a list download runs


def encode(p: P.Param, value) -> tuple[float, int]:
    if p.type == "int":
        return struct.unpack("<f", struct.pack("<i", int(value)))[0], M.MAV_PARAM_TYPE_INT32
    return float(value), M.MAV_PARAM_TYPE_REAL32


def decode(p: P.Param, wire_value: float, wire_type: int):
    """The value a PARAM_SET means: byte-wise for integer wire types, a plain float otherwise."""
    if p.type == "int" and wire_type in INT_TYPES:
        raw = struct.pack("<f", wire_value)
        fmt = {
            M.MAV_PARAM_TYPE_UINT8: "<B3x",
            M.MAV_PARAM_TYPE_INT8: "<b3x",
            M.MAV_PARAM_TYPE_UINT16: "<H2x",
            M.MAV_PARAM_TYPE_INT16: "<h2x",
            M.MAV_PARAM_TYPE_UINT32: "<I",
            M.MAV_PARAM_TYPE_INT32: "<i",
        }[wire_type]
        return struct.unpack(fmt, raw)[0]
    return wire_value


def _name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0]


class ParamService:
    def __init__(self, server, vehicle) -> None:
        self.server = server
        self.vehicle = vehicle
        self.queue: list = []  # (link, addr, index) still to send for list requests

    def value_message(self, index: int):
        p = P.TABLE[index]
        value, ptype = encode(p, self.vehicle.params[p.name])
        return M.MAVLink_param_value_message(p.name.encode(), value, ptype, len(P.TABLE), index)

    def handle(self, link, peer, msg) -> None:
        t = msg.get_type()
        if t == "PARAM_REQUEST_LIST":
            self.queue = [q for q in self.queue if q[1] != peer.addr]  # a new request restarts the list
            self.queue.extend((link, peer.addr, i) for i in range(len(P.TABLE)))
        elif t == "PARAM_REQUEST_READ":
            index = int(msg.param_index)
            if index < 0:
                name = _name(msg.param_id)
                if name not in P.INDEX:
                    self._error(link, peer, name, -1, M.MAV_PARAM_ERROR_DOES_NOT_EXIST)
                    return
                index = P.INDEX[name]
            if index >= len(P.TABLE):
                self._error(link, peer, _name(msg.param_id), index, M.MAV_PARAM_ERROR_DOES_NOT_EXIST)
                return
            link.send_to(self.value_message(index), peer.addr)
        elif t == "PARAM_SET":
            self._set(link, peer, msg)

    def _set(self, link, peer, msg) -> None:
        name = _name(msg.param_id)
        p = P.BY_NAME.get(name)
        if p is None:
            self.server.statustext("warning", f"Param set refused: unknown parameter {name!r}")
            self._error(link, peer, name, -1, M.MAV_PARAM_ERROR_DOES_NOT_EXIST)
            return
        wire = float(msg.param_value)
        value = decode(p, wire, int(msg.param_type)) if math.isfinite(wire) or p.type == "int" else wire
        error = self.vehicle.set_param(name, value)
        # Echo the (new or unchanged) value to every link, as PX4 does; then say why if refused.
        self.server.broadcast(self.value_message(P.INDEX[name]))
        for other in self.vehicle.also_changed:  # SIM_WORLD sets a whole world's figures
            self.server.broadcast(self.value_message(P.INDEX[other]))
        if error:
            self.server.statustext("warning", f"Param set refused: {error}")

    def _error(self, link, peer, name: str, index: int, code: int) -> None:
        msg = M.MAVLink_param_error_message(peer.sysid, peer.compid, name.encode()[:16], index, code)
        link.send_to(msg, peer.addr)

    def pump(self) -> None:
        """Send the next batch of a running list download (keeps the loop responsive)."""
        n = min(LIST_BATCH, len(self.queue))
        for link, addr, index in self.queue[:n]:
            link.send_to(self.value_message(index), addr)
        del self.queue[:n]
