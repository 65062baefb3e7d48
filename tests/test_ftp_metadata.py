"""Component metadata over MAVLink FTP, as QGroundControl's parameter editor and MAVSDK fetch it.

1. Offline: the two files (``autopilot.mavlink.metadata``) against MAVLink's own schemas
   (``tests/data/component_metadata``, vendored; checked by a small draft-07 subset validator
   here, ``jsonschema`` not being a dependency), every parameter of the table in them, CTL_TYPE's
   values those of the controller registry, CRCs as PX4 computes them (its ``generate_crc.py``
   table, written out again here independently of the vehicle's zlib-based one).
2. One vehicle subprocess and a raw pymavlink FTP client: COMPONENT_METADATA and
   COMPONENT_INFORMATION answered to REQUEST_MESSAGE, the general file downloaded by open/read
   and by burst, its URI followed to the parameter file, byte for byte what this process builds,
   CRCs as announced, every parameter PARAM_VALUE names listed; directory listings and the CRC
   opcode; then every refusal (bad session, offset past the end, paths outside the tree, each
   write opcode, unknown opcodes, a size past 239, too many sessions, another client's session),
   a repeated request answered again without being run twice, and the vehicle alive and its
   parameters unchanged afterwards. The download times (read against burst) are printed.
3. One vehicle subprocess and MAVSDK 4 (in-process): its ftp plugin downloads both files with and
   without burst (compared byte for byte), lists the directory, compares CRCs
   (``are_files_identical``: MAVSDK's own CRC of the local file against CalcFileCRC32), and its
   component_metadata plugin runs the whole chain QGroundControl runs and yields our parameter file.

No wall-clock asserts: every wait is a bounded timeout on a reply.
"""

from __future__ import annotations

import asyncio
import json
import re
import struct
import time
from pathlib import Path

import pytest

from autopilot import params as P
from autopilot.controllers import registry
from autopilot.mavlink import ftp_service as F
from autopilot.mavlink import metadata as MD
from autopilot.mavlink.dialect import MAVLINK_MSG_ID_COMPONENT_INFORMATION, MAVLINK_MSG_ID_COMPONENT_METADATA
from tests.mav_helpers import M, command, wait
from tests.vehicle_proc import Gcs, VehicleProcess, free_udp_port

SPEEDUP = 2.0
SCHEMAS = Path(__file__).parent / "data" / "component_metadata"
TIMINGS: dict[str, float] = {}  # s of wall time per download, printed


# ---- a draft-07 subset validator (what MAVLink's two schemas use) ------------------------------
_TYPES = {
    "object": dict,
    "array": list,
    "string": str,
    "boolean": bool,
    "integer": int,
    "number": (int, float),
}


def schema_errors(value, schema: dict, where: str = "$") -> list[str]:
    """Every way ``value`` breaks ``schema`` (type, enum, pattern, minimum, required,
    properties, additionalProperties false, items): a list of readable complaints."""
    out = []
    t = schema.get("type")
    if t is not None:
        ok = isinstance(value, _TYPES[t]) and not (t in ("integer", "number") and isinstance(value, bool))
        if t == "integer" and isinstance(value, float):
            ok = False
        if not ok:
            return [f"{where}: {value!r} is not of type {t}"]
    if "enum" in schema and value not in schema["enum"]:
        out.append(f"{where}: {value!r} not one of {schema['enum']}")
    if "pattern" in schema and isinstance(value, str) and not re.search(schema["pattern"], value):
        out.append(f"{where}: {value!r} does not match {schema['pattern']}")
    if "minimum" in schema and isinstance(value, (int, float)) and value < schema["minimum"]:
        out.append(f"{where}: {value!r} < minimum {schema['minimum']}")
    if isinstance(value, dict):
        props = schema.get("properties", {})
        for key in schema.get("required", []):
            if key not in value:
                out.append(f"{where}: required {key!r} missing")
        for key, v in value.items():
            if key in props:
                out += schema_errors(v, props[key], f"{where}.{key}")
            elif schema.get("additionalProperties", True) is False:
                out.append(f"{where}: {key!r} is not allowed")
    if isinstance(value, list) and "items" in schema:
        for i, v in enumerate(value):
            out += schema_errors(v, schema["items"], f"{where}[{i}]")
    return out


def load_schema(name: str) -> dict:
    schema = json.loads((SCHEMAS / name).read_text())
    if name == "parameter.schema.json":
        # QGroundControl refuses any version but 1 (CompInfoParam::setJson), PX4 writes 1; the
        # schema's "minimum 2" is the one thing not checked (tests/data/component_metadata/README.md).
        assert schema["properties"]["version"]["minimum"] == 2
        schema["properties"]["version"] = {"type": "integer", "enum": [1]}
    return schema


def px4_crc32(data: bytes) -> int:
    """PX4's generate_crc.py ("MAVLink's CRC32"), as it is written there: a table of the
    reflected polynomial, started at 0, no final inversion."""
    table = []
    for i in range(256):
        k = i
        for _ in range(8):
            k = (k ^ 0x1DB710640) >> 1 if k & 1 else k >> 1
        table.append(k)
    crc = 0
    for b in data:
        crc = (crc >> 8) ^ table[(crc & 0xFF) ^ b]
    return crc


# ---- 1. the files, offline ----------------------------------------------------------------------
def test_metadata_files_follow_the_schemas_and_the_table():
    md = MD.build()
    assert MD.build() == md  # nothing in them changes between builds: the CRC is a cache key
    general, params = json.loads(md.general), json.loads(md.parameters)
    assert schema_errors(general, load_schema("general.schema.json")) == []
    assert schema_errors(params, load_schema("parameter.schema.json")) == []
    assert general["version"] == 1 and params["version"] == 1

    (ptype,) = general["metadataTypes"]
    assert ptype == {"type": 1, "uri": "mftp://etc/extras/parameters.json", "fileCrc": px4_crc32(md.parameters)}
    assert md.general_crc == px4_crc32(md.general) == MD.crc32(md.general)
    for probe in (b"", b"123456789", bytes(range(256)) * 3):
        assert MD.crc32(probe) == px4_crc32(probe)

    entries = {e["name"]: e for e in params["parameters"]}
    assert list(entries) == [p.name for p in P.TABLE]  # every parameter, in the table's order
    for p in P.TABLE:
        e = entries[p.name]
        assert e["type"] == ("Int32" if p.type == "int" else "Float")
        assert (e["min"], e["max"], e["default"]) == (p.min, p.max, p.default)
        assert e["group"] and e["shortDesc"] and len(e["shortDesc"]) <= MD.SHORT_DESC_MAX
        assert e.get("longDesc", e["shortDesc"] + ".").rstrip(".") == p.description.rstrip(".")
        assert e.get("units", "").isascii() and e["decimalPlaces"] >= 0
        assert e["rebootRequired"] is False  # every change applies at once
        assert [(v["value"], v["description"]) for v in e.get("values", [])] == list(p.values)
        assert [(b["index"], b["description"]) for b in e.get("bitmask", [])] == list(p.bits)
    ctl = sorted(registry.specs().values(), key=lambda s: s.kind)
    assert [(v["value"], v["description"]) for v in entries["CTL_TYPE"]["values"]] == [(s.kind, s.label) for s in ctl]
    for s in ctl:
        for p in s.params:
            assert entries[p.name]["group"] == f"Controller {s.label}"
    assert entries["COM_RCL_EXCEPT"]["bitmask"][2] == {"index": 2, "description": "offboard"}
    assert entries["EKF_ACC_NOISE"]["units"] == "m/s^2/sqrt(Hz)" and entries["EKF_ACC_NOISE"]["decimalPlaces"] == 5
    assert entries["MIS_TAKEOFF_ALT"]["increment"] == 0.5 and entries["BAT_N_CELLS"]["increment"] == 1
    assert entries["SIM_WORLD"]["group"] == "Simulated world" and entries["MPC_XY_CRUISE"]["group"].startswith("Multi")


def test_ftp_paths_and_listing_offline():
    assert F.split_path("/etc//extras/./parameters.json") == ("etc", "extras", "parameters.json")
    for bad in ("../etc", "/etc/extras/../extras/parameters.json", "etc/.."):
        with pytest.raises(F.FtpError) as exc:
            F.split_path(bad)
        assert exc.value.code == F.ERR_FILE_PROTECTED
    tree = F.Tree({"a/b.txt": b"xyz", "a/c/d": b""}, 7)
    assert tree.entries("/a", False) == ["Dc", "Fb.txt\t3"]
    assert tree.entries("a", True) == ["Dc\t0\t7", "Fb.txt\t3\t7"]
    assert tree.file("/a/b.txt") == b"xyz"


def test_ftp_service_survives_hostile_payloads_offline():
    """20 000 random payloads (opcodes, sessions, sizes, offsets, paths) from 4 clients straight
    into the service: every request is answered once (or starts a burst), nothing raises, the
    sessions stay bounded, and afterwards the files still download whole."""
    import random

    class Link:
        def __init__(self) -> None:
            self.sent = []

        def send_to(self, msg, addr) -> None:
            self.sent.append(Reply(msg))

    class Msg:
        def __init__(self, payload, src) -> None:
            self.payload, self._src = payload, src

        def get_srcSystem(self):  # pymavlink's names
            return self._src[0]

        def get_srcComponent(self):
            return self._src[1]

    class Peer:
        addr = ("127.0.0.1", 9)

    md = MD.build()
    svc = F.FtpService(None, lambda: md.files)
    link, rng = Link(), random.Random(20261217)
    paths = [b"/etc/extras/parameters.json", b"etc/extras/component_general.json", b"/", b"/etc", b"../x", b"@PARAM"]
    for i in range(20_000):
        op = rng.choice([*range(18), 128, 129, 255])
        data = rng.choice(paths + [rng.randbytes(rng.randint(0, 239))])
        size = rng.choice([len(data), 0, 239, 240, 255])
        payload = F.HEADER.pack(i & 0xFFFF, rng.randint(0, 4), op, size, rng.randint(0, 255), 1, 7, 0) + data
        payload = bytearray(payload.ljust(F.PAYLOAD_LEN, b"\0"))
        struct.pack_into("<I", payload, 8, rng.choice([0, 239, 5000, 48_000, 2**32 - 1]))
        before = len(link.sent)
        svc.handle(link, Peer, Msg(list(payload), (255, rng.randint(190, 193))))
        n = len(link.sent) - before  # a burst that starts is answered by its packets, in pump()
        assert n == 1 or (n == 0 and op == F.OP_BURST_READ_FILE and size <= F.DATA_MAX), (op, n)
        assert len(svc.sessions) <= F.MAX_SESSIONS
        if i % 7 == 0:
            svc.pump()
    assert all(r.opcode in (F.RSP_ACK, F.RSP_NAK) and r.size <= F.DATA_MAX for r in link.sent)

    def call(op, session=0, offset=0, data=b"", size=None):
        size = len(data) if size is None else size
        payload = F.HEADER.pack(0, session, op, size, 0, 0, 0, offset) + data
        svc.handle(link, Peer, Msg(list(payload.ljust(F.PAYLOAD_LEN, b"\0")), (255, 190)))
        return link.sent[-1]

    assert call(F.OP_RESET_SESSIONS).nak is None
    sid = call(F.OP_OPEN_FILE_RO, data=b"/etc/extras/parameters.json").session
    got = b""
    while (r := call(F.OP_READ_FILE, sid, len(got), size=239)).nak is None:
        got += r.data
    assert got == md.parameters


# ---- a raw FTP client over pymavlink ------------------------------------------------------------
class Reply:
    def __init__(self, msg) -> None:
        raw = bytes(msg.payload)
        self.seq, self.session, self.opcode, self.size, self.req_opcode, self.burst_complete, _, self.offset = (
            F.HEADER.unpack_from(raw)
        )
        self.data = raw[F.HEADER.size : F.HEADER.size + self.size]
        self.target = (msg.target_system, msg.target_component)

    @property
    def nak(self):
        """(error, errno) of a NAK; None for an ACK."""
        if self.opcode != F.RSP_NAK:
            return None
        return (self.data[0], self.data[1]) if self.data[0] == F.ERR_FAIL_ERRNO else (self.data[0],)

    def __repr__(self) -> str:
        return f"Reply(seq={self.seq} op={self.opcode} req={self.req_opcode} size={self.size} nak={self.nak})"


class FtpClient:
    """Just enough MAVLink FTP to drive the vehicle's server request by request."""

    def __init__(self, m) -> None:
        self.m = m
        self.seq = 100

    def send(self, opcode, session=0, offset=0, data=b"", size=None, seq=None) -> int:
        if seq is None:
            self.seq = (self.seq + 2) & 0xFFFF
            seq = self.seq
        size = len(data) if size is None else size
        payload = F.HEADER.pack(seq, session, opcode, size, 0, 0, 0, offset) + data
        self.m.mav.file_transfer_protocol_send(0, 1, 1, list(payload.ljust(F.PAYLOAD_LEN, b"\0")))
        return seq

    def recv(self, cond, timeout=3.0) -> Reply | None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            msg = wait(self.m, "FILE_TRANSFER_PROTOCOL", max(0.05, end - time.monotonic()))
            if msg is not None and cond(r := Reply(msg)):
                return r
        return None

    def request(self, opcode, session=0, offset=0, data=b"", size=None, seq=None, timeout=3.0) -> Reply:
        seq = self.send(opcode, session, offset, data, size, seq)
        r = self.recv(lambda r: r.seq == (seq + 1) & 0xFFFF and r.req_opcode == opcode, timeout)
        assert r is not None, f"no reply to opcode {opcode} seq {seq}"
        assert r.target == (255, self.m.mav.srcComponent)
        return r

    def open(self, path: str) -> tuple[int, int]:
        r = self.request(F.OP_OPEN_FILE_RO, data=path.encode())
        assert r.nak is None and r.size == 4, r
        return r.session, struct.unpack("<I", r.data)[0]

    def read_all(self, path: str) -> bytes:
        """Open, ReadFile from 0 until EOF, Terminate: MAVSDK's download without burst."""
        session, size = self.open(path)
        out = b""
        while True:
            r = self.request(F.OP_READ_FILE, session, len(out), size=F.DATA_MAX)
            if r.nak == (F.ERR_EOF,):
                break
            assert r.nak is None and r.offset == len(out) and r.session == session, r
            out += r.data
        assert self.request(F.OP_TERMINATE_SESSION, session).nak is None
        assert len(out) == size
        return out

    def burst_all(self, path: str) -> bytes:
        """Open, BurstReadFile until the NAK EOF that completes it (holes filled with ReadFile),
        ResetSessions: QGroundControl's FTPManager::download."""
        session, size = self.open(path)
        buf, got, offset = bytearray(size), set(), 0
        while True:
            seq = self.send(F.OP_BURST_READ_FILE, session, offset, size=F.DATA_MAX)
            expect = (seq + 1) & 0xFFFF
            last = None
            while True:
                r = self.recv(lambda r: r.req_opcode == F.OP_BURST_READ_FILE and r.session == session, 3.0)
                assert r is not None, "burst stalled"
                assert r.seq >= expect, r  # counted on from the request's + 1
                expect = r.seq + 1
                if r.nak is None:
                    buf[r.offset : r.offset + r.size] = r.data
                    got.update(range(r.offset, r.offset + r.size))
                    last = r.offset + r.size
                else:
                    assert r.nak == (F.ERR_EOF,) and r.burst_complete == 1 and r.offset == size, r
                if r.burst_complete:
                    break
            if r.nak is not None or last is None:
                break
            offset = last
        for hole in sorted(set(range(size)) - got):  # on loopback there are none, but a client must cope
            r = self.request(F.OP_READ_FILE, session, hole, size=1)
            buf[hole] = r.data[0]
        assert self.request(F.OP_RESET_SESSIONS).nak is None
        return bytes(buf)

    def listing(self, path: str, opcode=F.OP_LIST_DIRECTORY) -> list[str]:
        entries: list[str] = []
        while True:
            r = self.request(opcode, offset=len(entries), data=path.encode())
            if r.nak == (F.ERR_EOF,):
                return entries
            assert r.nak is None, r
            entries += [e.decode() for e in r.data.split(b"\0") if e]


def _param_names(m, timeout=20.0) -> set[str]:
    m.mav.param_request_list_send(1, 1)
    names: set[str] = set()
    count = None
    end = time.monotonic() + timeout
    while time.monotonic() < end and (count is None or len(names) < count):
        pv = wait(m, "PARAM_VALUE", 1.0)
        if pv is not None:
            names.add(pv.param_id)
            count = pv.param_count
    return names


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    """One vehicle for every test here, sending to a pymavlink ground station and to a second
    port, where MAVSDK listens in the last test (until then nobody does, and what is sent there
    is dropped): one start-up instead of two."""
    gcs = Gcs()
    mavsdk_port = free_udp_port()
    veh = VehicleProcess(tmp_path_factory.mktemp("ftp"), [gcs.port, mavsdk_port], speedup=SPEEDUP)
    try:
        assert gcs.m.wait_heartbeat(timeout=60) is not None, veh.output()
        yield gcs.m, veh, mavsdk_port
    finally:
        code = veh.stop()
        gcs.close()
    out = veh.output()
    assert code == 0, out[-3000:]
    assert "Traceback" not in out and "not handled" not in out, out[-3000:]
    if TIMINGS:
        print("\nFTP download times (s, wall):", {k: round(v, 3) for k, v in TIMINGS.items()})


# ---- 2. the chain QGroundControl runs, with pymavlink --------------------------------------------
def test_component_metadata_over_ftp(vehicle):
    m, _, _ = vehicle
    ftp = FtpClient(m)
    local = MD.build()

    ack = command(m, M.MAV_CMD_REQUEST_MESSAGE, [MAVLINK_MSG_ID_COMPONENT_METADATA])
    assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED
    cm = wait(m, "COMPONENT_METADATA", 3)
    assert cm is not None and cm.uri == "mftp://etc/extras/component_general.json"
    assert command(m, M.MAV_CMD_REQUEST_MESSAGE, [MAVLINK_MSG_ID_COMPONENT_INFORMATION]).result == 0
    ci = wait(m, "COMPONENT_INFORMATION", 3)
    assert (ci.general_metadata_uri, ci.general_metadata_file_crc) == (cm.uri, cm.file_crc)
    assert ci.peripherals_metadata_uri == "" and ci.peripherals_metadata_file_crc == 0

    # The URI as QGroundControl (leading '/') and MAVSDK (none) make a path of it.
    path = "/" + cm.uri.removeprefix("mftp://")
    general = ftp.read_all(path)
    assert ftp.burst_all(path[1:]) == general == local.general
    assert px4_crc32(general) == cm.file_crc
    g = json.loads(general)
    assert schema_errors(g, load_schema("general.schema.json")) == []

    (ptype,) = g["metadataTypes"]
    assert ptype["type"] == 1 and ptype["uri"].startswith("mftp://")
    ppath = "/" + ptype["uri"].removeprefix("mftp://")
    t0 = time.perf_counter()
    by_burst = ftp.burst_all(ppath)
    TIMINGS["parameters.json burst"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    by_read = ftp.read_all(ppath)
    TIMINGS["parameters.json read"] = time.perf_counter() - t0
    assert by_burst == by_read == local.parameters
    assert px4_crc32(by_read) == ptype["fileCrc"]
    params = json.loads(by_read)
    assert schema_errors(params, load_schema("parameter.schema.json")) == []

    described = {e["name"]: e for e in params["parameters"]}
    sent = _param_names(m)
    assert sent == set(described) and len(sent) == len(P.TABLE)
    kinds = sorted((s.kind, s.label) for s in registry.specs().values())
    assert [(v["value"], v["description"]) for v in described["CTL_TYPE"]["values"]] == kinds

    size_g, size_p = len(local.general), len(local.parameters)
    assert ftp.listing("/") == ["Detc"]
    assert ftp.listing("etc") == ["Dextras"]
    files = [f"Fcomponent_general.json\t{size_g}", f"Fparameters.json\t{size_p}"]
    assert ftp.listing("/etc/extras/") == files
    timed = ftp.listing("/etc/extras", F.OP_LIST_DIRECTORY_WITH_TIME)
    assert [e.rsplit("\t", 1)[0] for e in timed] == files
    r = ftp.request(F.OP_CALC_FILE_CRC32, data=ppath.encode())
    assert r.nak is None and struct.unpack("<I", r.data)[0] == ptype["fileCrc"]


def test_ftp_refusals_change_nothing(vehicle):
    m, veh, _ = vehicle
    ftp = FtpClient(m)
    ctl_before = wait_param(m, "CTL_TYPE")
    assert ftp.request(F.OP_RESET_SESSIONS).nak is None
    ppath = "/etc/extras/parameters.json"

    def nak(opcode, **kw):
        r = ftp.request(opcode, **kw)
        assert r.opcode == F.RSP_NAK and r.req_opcode == opcode, r
        return r.nak

    # Sessions that are not open, or another client's.
    assert nak(F.OP_READ_FILE, session=9) == (F.ERR_INVALID_SESSION,)
    assert nak(F.OP_BURST_READ_FILE, session=9) == (F.ERR_INVALID_SESSION,)
    assert nak(F.OP_TERMINATE_SESSION, session=9) == (F.ERR_INVALID_SESSION,)
    assert nak(F.OP_WRITE_FILE, session=9, data=b"x") == (F.ERR_INVALID_SESSION,)
    session, size = ftp.open(ppath)
    m.mav.srcComponent = 191  # another client on the same link
    try:
        assert nak(F.OP_READ_FILE, session=session) == (F.ERR_INVALID_SESSION,)
    finally:
        m.mav.srcComponent = 190
    # Past the end of the file; sizes.
    assert nak(F.OP_READ_FILE, session=session, offset=size) == (F.ERR_EOF,)
    assert nak(F.OP_READ_FILE, session=session, offset=size + 10_000) == (F.ERR_EOF,)
    r = ftp.request(F.OP_READ_FILE, session, size - 5, size=0)  # 0: as much as there is
    assert r.nak is None and r.size == 5
    assert nak(F.OP_READ_FILE, session=session, size=F.DATA_MAX + 1) == (F.ERR_INVALID_DATA_SIZE,)
    seq = ftp.send(F.OP_BURST_READ_FILE, session, size + 1, size=F.DATA_MAX)
    r = ftp.recv(lambda r: r.req_opcode == F.OP_BURST_READ_FILE and r.seq == seq + 1)
    assert r.nak == (F.ERR_EOF,) and r.burst_complete == 1
    # Writes: the tree is read-only.
    assert nak(F.OP_WRITE_FILE, session=session, data=b"x") == (F.ERR_FILE_PROTECTED,)
    for opcode, data in (
        (F.OP_CREATE_FILE, b"/etc/extras/new.json"),
        (F.OP_OPEN_FILE_WO, ppath.encode()),
        (F.OP_REMOVE_FILE, ppath.encode()),
        (F.OP_TRUNCATE_FILE, ppath.encode()),
        (F.OP_CREATE_DIRECTORY, b"/etc/new"),
        (F.OP_REMOVE_DIRECTORY, b"/etc/extras"),
        (F.OP_RENAME, ppath.encode() + b"\0/etc/extras/x.json\0"),
    ):
        assert nak(opcode, data=data) == (F.ERR_FILE_PROTECTED,), opcode
    # Paths outside the tree.
    for path, why in (
        ("../../etc/passwd", (F.ERR_FILE_PROTECTED,)),
        ("/etc/extras/../extras/parameters.json", (F.ERR_FILE_PROTECTED,)),
        ("/etc/passwd", (F.ERR_FILE_NOT_FOUND,)),
        ("/proc/self/environ", (F.ERR_FILE_NOT_FOUND,)),
        ("@PARAM/param.pck?withdefaults=1", (F.ERR_FILE_NOT_FOUND,)),
        ("/etc/extras", (F.ERR_FAIL_ERRNO, 21)),  # EISDIR
    ):
        assert nak(F.OP_OPEN_FILE_RO, data=path.encode()) == why, path
    assert nak(F.OP_CALC_FILE_CRC32, data=b"/etc/passwd") == (F.ERR_FILE_NOT_FOUND,)
    assert nak(F.OP_LIST_DIRECTORY, data=b"/nowhere") == (F.ERR_FILE_NOT_FOUND,)
    assert nak(F.OP_LIST_DIRECTORY, data=ppath.encode()) == (F.ERR_FILE_NOT_FOUND,)
    assert nak(F.OP_LIST_DIRECTORY, data=b"/..") == (F.ERR_FILE_PROTECTED,)
    assert nak(F.OP_LIST_DIRECTORY, data=b"/etc/extras", offset=2) == (F.ERR_EOF,)
    # Opcodes there are none of.
    for opcode in (17, 99, F.RSP_ACK, F.RSP_NAK, 255):
        assert nak(opcode) == (F.ERR_UNKNOWN_COMMAND,), opcode
    assert ftp.request(F.OP_NONE).nak is None

    # Sessions: MAX_SESSIONS (the one above included), then none; a repeated Open takes none.
    opened = [session]
    seq = ftp.send(F.OP_OPEN_FILE_RO, data=ppath.encode())
    first = ftp.recv(lambda r: r.seq == seq + 1)
    ftp.send(F.OP_OPEN_FILE_RO, data=ppath.encode(), seq=seq)  # its reply was "lost": sent again
    again = ftp.recv(lambda r: r.seq == seq + 1)
    assert first.nak is None and (again.session, again.data) == (first.session, first.data)
    opened.append(first.session)
    while len(opened) < F.MAX_SESSIONS:
        opened.append(ftp.open(ppath)[0])
    assert len(set(opened)) == F.MAX_SESSIONS
    assert nak(F.OP_OPEN_FILE_RO, data=ppath.encode()) == (F.ERR_NO_SESSIONS_AVAILABLE,)
    assert nak(F.OP_OPEN_FILE_RO, data=b"@PARAM/param.pck") == (F.ERR_NO_SESSIONS_AVAILABLE,)  # PX4's order
    # A repeated Terminate is ACKed again, not refused as a closed session.
    seq = ftp.send(F.OP_TERMINATE_SESSION, opened[-1])
    assert ftp.recv(lambda r: r.seq == seq + 1).nak is None
    ftp.send(F.OP_TERMINATE_SESSION, opened[-1], seq=seq)
    assert ftp.recv(lambda r: r.seq == seq + 1).nak is None
    assert ftp.open(ppath)[0] == opened[-1]  # the lowest free id again
    assert ftp.request(F.OP_RESET_SESSIONS).nak is None
    assert nak(F.OP_READ_FILE, session=opened[0]) == (F.ERR_INVALID_SESSION,)
    # The reply's seq is the request's + 1, across the wrap.
    r = ftp.request(F.OP_NONE, seq=0xFFFF)
    assert r.seq == 0 and r.nak is None

    # Still alive, still the same.
    assert wait(m, "HEARTBEAT", 3) is not None
    assert wait_param(m, "CTL_TYPE") == ctl_before
    assert ftp.read_all(ppath) == MD.build().parameters
    assert veh.proc.poll() is None


def wait_param(m, name: str):
    m.mav.param_request_read_send(1, 1, name.encode(), -1)
    pv = wait(m, "PARAM_VALUE", 3, lambda p: p.param_id == name)
    assert pv is not None, name
    return pv.param_value


# ---- 3. MAVSDK's ftp and component_metadata plugins ---------------------------------------------
def test_mavsdk_ftp_and_component_metadata(vehicle, tmp_path, monkeypatch):
    import mavsdk  # the test extras install mavsdk>=4: a missing or older one fails here, it does not skip

    assert int(mavsdk.__version__.split(".")[0]) >= 4, f"MAVSDK 4 (the test extras) needed, found {mavsdk.__version__}"
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.component_metadata import ComponentMetadataAsync
    from mavsdk.asyncio.plugins.ftp import FtpAsync
    from mavsdk.plugins.component_metadata import MetadataType
    from mavsdk.plugins.ftp import FilesystemEntry

    # MAVSDK caches metadata by CRC there (the vehicle, already running, keeps its kernel cache).
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    _, veh, port = vehicle
    local = MD.build()

    async def main():
        sdk = None
        try:
            sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
            await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = await asyncio.wait_for(sdk.first_autopilot(timeout_s=30.0), 35.0)
            assert system is not None, "MAVSDK found no autopilot"
            ftp = FtpAsync(system)
            for remote, want in (
                ("etc/extras/component_general.json", local.general),
                ("/etc/extras/parameters.json", local.parameters),
            ):
                for burst in (True, False):
                    folder = tmp_path / f"dl-{int(burst)}"
                    folder.mkdir(exist_ok=True)  # MAVSDK's burst download does not make it
                    t0 = time.perf_counter()
                    last = None
                    async for _, progress in ftp.download(remote, str(folder), burst):
                        last = progress
                    TIMINGS[f"MAVSDK {Path(remote).name} {'burst' if burst else 'read'}"] = time.perf_counter() - t0
                    got = (folder / Path(remote).name).read_bytes()
                    assert got == want, (remote, burst, len(got), len(want))
                    assert last is not None
                    assert await asyncio.wait_for(ftp.are_files_identical(str(folder / Path(remote).name), remote), 10)
            listing = await asyncio.wait_for(ftp.list_directory("/etc/extras"), 10)
            files = {e.name: e.size_bytes for e in listing.entries if e.entry_type == FilesystemEntry.EntryType.FILE}
            assert files == {"component_general.json": len(local.general), "parameters.json": len(local.parameters)}

            # The whole chain: COMPONENT_METADATA, the general file, the parameter file.
            cm = ComponentMetadataAsync(system)
            await cm.request_autopilot_component()

            async def parameter_metadata():
                async for update in cm.subscribe_metadata_available():
                    if update.type == MetadataType.PARAMETER:
                        return update.json_metadata
                    assert update.type != MetadataType.ALL_COMPLETED, "all metadata done, no parameters"

            text = await asyncio.wait_for(parameter_metadata(), 30)
            assert text.encode("utf-8") == local.parameters
            got = await cm.get_metadata(1, MetadataType.PARAMETER)
            assert got.json_metadata.encode("utf-8") == local.parameters
            ftp.destroy()
            cm.destroy()
        finally:
            if sdk is not None:
                sdk.destroy()

    asyncio.run(asyncio.wait_for(main(), 120))
    assert veh.proc.poll() is None
