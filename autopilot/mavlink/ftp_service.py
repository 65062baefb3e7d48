"""MAVLink FTP (FILE_TRANSFER_PROTOCOL), read-only, over a virtual tree held in memory.

The subset QGroundControl (``FTPManager``) and MAVSDK (``MavlinkFtpClient``) use to fetch
component metadata, answered as PX4's ``mavlink_ftp.cpp`` answers it. The tree is the component
metadata (:mod:`autopilot.mavlink.metadata`): ``/etc/extras/component_general.json`` and
``/etc/extras/parameters.json``, PX4's directory, with or without the leading '/' (QGroundControl
asks for ``/etc/…``, MAVSDK for ``etc/…``). Nothing else is there, nothing can be written.

Payload (251 bytes): seq u16, session u8, opcode u8, size u8, req_opcode u8, burst_complete u8,
padding u8, offset u32, data[239]. A reply has seq = the request's + 1, opcode ACK (128) or NAK
(129), req_opcode = the request's opcode, the request's offset; a NAK's data is the error code
(and errno after FailErrno). As PX4:

* size > 239 → InvalidDataSize, before anything else.
* None (0) → ACK. TerminateSession → ACK, or InvalidSession if the session is not open or is
  another client's. ResetSessions → ACK, every session of every client closed.
* OpenFileRO → ACK with the session and the file's size (u32); NoSessionsAvailable when all
  MAX_SESSIONS are open (checked first, as PX4), FileProtected for a path with a ``..``
  component, FileNotFound for anything not in the tree (``@PARAM/param.pck`` included: MAVProxy
  and ArduPilot-minded clients fall back to PARAM_REQUEST_LIST at once), FailErrno EISDIR for a
  directory.
* ReadFile → ACK with up to ``size`` bytes (0: as many as fit) from ``offset``; EOF at or past
  the end; InvalidSession for a session not open or another client's.
* BurstReadFile → no direct answer: the file from ``offset`` in ACKs of ``size`` bytes (0: 239),
  seq counting on from the request's + 1, sent by :meth:`FtpService.pump` (at most
  BURST_PER_PASS packets and BURST_BUDGET_S of wall time a loop pass, round-robin over the
  sessions bursting), then one NAK EOF with burst_complete 1 at the end of the file.
* ListDirectory → ``F<name>\\t<size>`` and ``D<name>`` entries (NUL-terminated, as many as fit)
  from entry ``offset``; EOF past the last (or in an empty directory); FileNotFound for a path
  that is not a directory. ListDirectoryWithTime (16, newer PX4) adds ``\\t<mtime>`` to each.
* CalcFileCRC32 → ACK with PX4's CRC-32 of the file (u32).
* Every write opcode (CreateFile, WriteFile, RemoveFile, CreateDirectory, RemoveDirectory,
  OpenFileWO, TruncateFile, Rename) → FileProtected, what PX4 answers for a path outside its
  storage directory (and for a write to a read-only ``@PARAM`` session); WriteFile on a
  session that is not open → InvalidSession first, as PX4. Any other opcode → UnknownCommand.
* A request repeated byte for byte (its reply was lost) gets the same reply again and is not
  re-run, so a repeated Open does not take a second session and a repeated Terminate is ACKed.
  PX4 compares the sequence number only; comparing the whole request also keeps a client that
  starts its numbering afresh from being answered with an older request's reply. A
  NoSessionsAvailable NAK is not kept, so that a retry can open once a session is free.

Where this differs from PX4: session ids are the lowest free one (PX4 counts up), so a client
that always sends session 0 after a Terminate or Reset still finds its session; sessions idle
for SESSION_IDLE_S are closed one by one (PX4 closes all after 30 s without any request).
"""

from __future__ import annotations

import errno
import struct
import time
from collections import OrderedDict
from dataclasses import dataclass

from .dialect import mavlink as M
from .metadata import crc32

HEADER = struct.Struct("<HBBBBBBI")  # seq, session, opcode, size, req_opcode, burst_complete, padding, offset
PAYLOAD_LEN = 251
DATA_MAX = PAYLOAD_LEN - HEADER.size  # 239

(
    OP_NONE,
    OP_TERMINATE_SESSION,
    OP_RESET_SESSIONS,
    OP_LIST_DIRECTORY,
    OP_OPEN_FILE_RO,
    OP_READ_FILE,
    OP_CREATE_FILE,
    OP_WRITE_FILE,
    OP_REMOVE_FILE,
    OP_CREATE_DIRECTORY,
    OP_REMOVE_DIRECTORY,
    OP_OPEN_FILE_WO,
    OP_TRUNCATE_FILE,
    OP_RENAME,
    OP_CALC_FILE_CRC32,
    OP_BURST_READ_FILE,
    OP_LIST_DIRECTORY_WITH_TIME,
) = range(17)
RSP_ACK, RSP_NAK = 128, 129
WRITE_OPCODES = frozenset(
    {
        OP_CREATE_FILE,
        OP_WRITE_FILE,
        OP_REMOVE_FILE,
        OP_CREATE_DIRECTORY,
        OP_REMOVE_DIRECTORY,
        OP_OPEN_FILE_WO,
        OP_TRUNCATE_FILE,
        OP_RENAME,
    }
)
(
    ERR_FAIL,
    ERR_FAIL_ERRNO,
    ERR_INVALID_DATA_SIZE,
    ERR_INVALID_SESSION,
    ERR_NO_SESSIONS_AVAILABLE,
    ERR_EOF,
    ERR_UNKNOWN_COMMAND,
    ERR_FILE_EXISTS,
    ERR_FILE_PROTECTED,
    ERR_FILE_NOT_FOUND,
) = range(1, 11)

MAX_SESSIONS = 3  # PX4's kMaxSessions
SESSION_IDLE_S = 30.0  # s (wall) without a request or a burst packet after which a session is closed
BURST_PER_PASS = 16  # burst packets per loop pass (≈ 3.8 kB: ≈ 0.76 MB/s at 200 passes/s)
BURST_BUDGET_S = 0.001  # wall time per loop pass spent sending bursts
CLIENTS_REMEMBERED = 16  # clients whose last reply is kept for a repeated request


class FtpError(Exception):
    """A request refused with ``code`` (and ``err``, the errno of FailErrno)."""

    def __init__(self, code: int, err: int = 0) -> None:
        super().__init__(code, err)
        self.code, self.err = code, err


@dataclass
class Request:
    seq: int
    session: int
    opcode: int
    size: int
    offset: int
    data: bytes  # the first ``size`` bytes of data (all 239 if size is larger)
    raw: bytes  # header and data as far as they mean anything: what a repeat must equal

    @classmethod
    def parse(cls, payload: bytes) -> Request:
        payload = bytes(payload).ljust(PAYLOAD_LEN, b"\0")
        seq, session, opcode, size, _, _, _, offset = HEADER.unpack_from(payload)
        data = payload[HEADER.size : HEADER.size + min(size, DATA_MAX)]
        return cls(seq, session, opcode, size, offset, data, payload[: HEADER.size] + data)

    def path(self) -> str:
        """The data as a path: up to the first NUL (MAVSDK counts it in ``size``, QGroundControl not)."""
        return self.data.split(b"\0", 1)[0].decode("utf-8", errors="replace")


def pack(seq, session, opcode, req_opcode, offset, data=b"", burst_complete=0) -> bytes:
    """One reply payload (zero-padded to 251 bytes; MAVLink 2 drops the trailing zeros)."""
    header = HEADER.pack(seq & 0xFFFF, session, opcode, len(data), req_opcode, burst_complete, 0, offset)
    return (header + data).ljust(PAYLOAD_LEN, b"\0")


def split_path(path: str) -> tuple[str, ...]:
    """A path's components, without empty and ``.`` ones; FileProtected if one is ``..`` (PX4's
    ``_validatePath``: nothing outside the served tree can be named)."""
    parts = tuple(p for p in path.split("/") if p not in ("", "."))
    if ".." in parts:
        raise FtpError(ERR_FILE_PROTECTED)
    return parts


class Tree:
    """Files (path → bytes) and the directories their paths imply, read-only."""

    def __init__(self, files: dict[str, bytes], mtime: int) -> None:
        self.files = {split_path(p): bytes(d) for p, d in files.items()}
        self.dirs: dict[tuple, set] = {(): set()}
        for parts in self.files:
            for i in range(len(parts)):
                self.dirs.setdefault(parts[:i], set()).add(parts[i])
        self.mtime = int(mtime)

    def file(self, path: str) -> bytes:
        parts = split_path(path)
        if parts in self.files:
            return self.files[parts]
        if parts in self.dirs:
            raise FtpError(ERR_FAIL_ERRNO, errno.EISDIR)
        raise FtpError(ERR_FILE_NOT_FOUND)

    def entries(self, path: str, with_time: bool) -> list[str]:
        """The directory's entries, directories first, each sorted by name."""
        parts = split_path(path)
        if parts not in self.dirs:
            raise FtpError(ERR_FILE_NOT_FOUND)
        names = sorted(self.dirs[parts])
        subdirs = [n for n in names if parts + (n,) in self.dirs]
        files = [n for n in names if parts + (n,) in self.files]
        t = f"\t{self.mtime}" if with_time else ""
        return [f"D{n}" + (f"\t0{t}" if with_time else "") for n in subdirs] + [
            f"F{n}\t{len(self.files[parts + (n,)])}{t}" for n in files
        ]


@dataclass
class Burst:
    offset: int
    seq: int
    chunk: int
    link: object
    addr: tuple
    sysid: int
    compid: int


@dataclass
class Session:
    id: int
    owner: tuple  # (system id, component id) of the client that opened it
    data: bytes
    last: float  # time.monotonic() of its last request or burst packet
    burst: Burst | None = None


class FtpService:
    """The FTP server of one vehicle. ``files()`` gives the served tree (path → bytes); it is
    called once, at the first request."""

    def __init__(self, server, files) -> None:
        self.server = server
        self._files = files
        self._tree: Tree | None = None
        self.sessions: dict[int, Session] = {}
        self._last: OrderedDict = OrderedDict()  # client → (request bytes, reply message)
        self._cursor = 0  # session id the next burst packet is taken from first
        self._next_idle_check = 0.0
        self.requests = self.naks = self.repeats = self.burst_packets = 0

    @property
    def tree(self) -> Tree:
        if self._tree is None:
            self._tree = Tree(self._files(), time.time())
        return self._tree

    # ---- requests ----------------------------------------------------------------------------
    def handle(self, link, peer, msg) -> None:
        client = (msg.get_srcSystem(), msg.get_srcComponent())
        req = Request.parse(bytes(msg.payload))
        self.requests += 1
        kept = self._last.get(client)
        if kept is not None and kept[0] == req.raw:  # its reply was lost: the same again
            self.repeats += 1
            link.send_to(kept[1], peer.addr)
            return
        reply = self._reply(req, client, link, peer)
        if reply is None:  # a burst: its packets are the answer
            self._last.pop(client, None)
            return
        out = M.MAVLink_file_transfer_protocol_message(0, client[0], client[1], list(reply))
        link.send_to(out, peer.addr)
        if reply[3] == RSP_NAK:
            self.naks += 1
            if reply[HEADER.size] == ERR_NO_SESSIONS_AVAILABLE:
                self._last.pop(client, None)
                return
        self._last[client] = (req.raw, out)
        self._last.move_to_end(client)
        while len(self._last) > CLIENTS_REMEMBERED:
            self._last.popitem(last=False)

    def _reply(self, req: Request, client, link, peer) -> bytes | None:
        seq = (req.seq + 1) & 0xFFFF
        op = req.opcode
        try:
            if req.size > DATA_MAX:
                raise FtpError(ERR_INVALID_DATA_SIZE)
            if op == OP_NONE:
                return pack(seq, req.session, RSP_ACK, op, req.offset)
            if op == OP_TERMINATE_SESSION:
                self.sessions.pop(self._session(req, client).id)
                return pack(seq, req.session, RSP_ACK, op, req.offset)
            if op == OP_RESET_SESSIONS:
                self.sessions.clear()
                return pack(seq, req.session, RSP_ACK, op, req.offset)
            if op in (OP_LIST_DIRECTORY, OP_LIST_DIRECTORY_WITH_TIME):
                return pack(seq, req.session, RSP_ACK, op, req.offset, self._list(req))
            if op == OP_OPEN_FILE_RO:
                s = self._open(req, client)
                return pack(seq, s.id, RSP_ACK, op, req.offset, struct.pack("<I", len(s.data)))
            if op == OP_READ_FILE:
                s = self._session(req, client)
                if req.offset >= len(s.data):
                    raise FtpError(ERR_EOF)
                data = s.data[req.offset : req.offset + (req.size if 0 < req.size <= DATA_MAX else DATA_MAX)]
                return pack(seq, s.id, RSP_ACK, op, req.offset, data)
            if op == OP_BURST_READ_FILE:
                s = self._session(req, client)
                chunk = req.size if 0 < req.size <= DATA_MAX else DATA_MAX
                s.burst = Burst(req.offset, seq, chunk, link, peer.addr, client[0], client[1])
                return None
            if op == OP_CALC_FILE_CRC32:
                crc = crc32(self.tree.file(req.path()))
                return pack(seq, req.session, RSP_ACK, op, req.offset, struct.pack("<I", crc))
            if op == OP_WRITE_FILE:
                self._session(req, client)
                raise FtpError(ERR_FILE_PROTECTED)
            if op in WRITE_OPCODES:
                raise FtpError(ERR_FILE_PROTECTED)
            raise FtpError(ERR_UNKNOWN_COMMAND)
        except FtpError as exc:
            data = bytes((exc.code, exc.err)) if exc.code == ERR_FAIL_ERRNO else bytes((exc.code,))
            return pack(seq, req.session, RSP_NAK, op, req.offset, data)

    def _session(self, req: Request, client) -> Session:
        s = self.sessions.get(req.session)
        if s is None or s.owner != client:
            raise FtpError(ERR_INVALID_SESSION)
        s.last = time.monotonic()
        return s

    def _open(self, req: Request, client) -> Session:
        if len(self.sessions) >= MAX_SESSIONS:
            raise FtpError(ERR_NO_SESSIONS_AVAILABLE)
        data = self.tree.file(req.path())
        sid = next(i for i in range(256) if i not in self.sessions)
        s = self.sessions[sid] = Session(sid, client, data, time.monotonic())
        return s

    def _list(self, req: Request) -> bytes:
        entries = self.tree.entries(req.path(), req.opcode == OP_LIST_DIRECTORY_WITH_TIME)
        out = b""
        for entry in entries[req.offset :]:
            raw = entry.encode("utf-8") + b"\0"
            if len(out) + len(raw) > DATA_MAX:
                break
            out += raw
        if not out:
            raise FtpError(ERR_EOF)
        return out

    # ---- bursts --------------------------------------------------------------------------------
    def pump(self) -> None:
        """Send the next burst packets (called once per loop pass); close idle sessions."""
        if not self.sessions:
            return
        now = time.monotonic()
        if now >= self._next_idle_check:
            self._next_idle_check = now + 1.0
            for sid in [sid for sid, s in self.sessions.items() if now - s.last > SESSION_IDLE_S]:
                del self.sessions[sid]
        end = now + BURST_BUDGET_S
        for _ in range(BURST_PER_PASS):
            bursting = sorted(sid for sid, s in self.sessions.items() if s.burst is not None)
            if not bursting:
                return
            sid = next((i for i in bursting if i >= self._cursor), bursting[0])
            self._cursor = sid + 1
            self._send_burst(self.sessions[sid], now)
            if time.monotonic() > end:
                return

    def _send_burst(self, s: Session, now: float) -> None:
        b = s.burst
        if b.offset >= len(s.data):  # the end: NAK EOF, burst complete
            payload = pack(b.seq, s.id, RSP_NAK, OP_BURST_READ_FILE, b.offset, bytes((ERR_EOF,)), 1)
            s.burst = None
        else:
            data = s.data[b.offset : b.offset + b.chunk]
            payload = pack(b.seq, s.id, RSP_ACK, OP_BURST_READ_FILE, b.offset, data)
            b.offset += len(data)
        b.seq = (b.seq + 1) & 0xFFFF
        s.last = now
        self.burst_packets += 1
        b.link.send_to(M.MAVLink_file_transfer_protocol_message(0, b.sysid, b.compid, list(payload)), b.addr)
