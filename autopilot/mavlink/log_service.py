"""The log microservice: LOG_REQUEST_LIST → LOG_ENTRY, LOG_REQUEST_DATA → LOG_DATA,
LOG_REQUEST_END, LOG_ERASE, as PX4's ``mavlink_log_handler.cpp`` answers them.

The logs are the ``.ulg`` files of the vehicle's log folder (:mod:`autopilot.flightlog`),
sorted by name (oldest first), with ids 0 … n−1 as PX4's; the one being written is listed too,
with its size when listed. What PX4 does and this service copies:

* A list request with ``start`` 0 (or none running) rescans the folder; the range is clamped to
  the logs there. With no logs, one LOG_ENTRY with ``num_logs`` 0 (id 0, size 0) answers.
* A data request sends ``min(count, size − ofs)`` bytes in LOG_DATA of 90 bytes from ``ofs``;
  an offset at or past the end gets one LOG_DATA with ``count`` 0.
* LOG_REQUEST_END stops sending; LOG_ERASE deletes every log.

Where this differs from PX4: a data request for an id that does not exist gets one LOG_DATA
with ``count`` 0 (PX4 sends nothing, leaving the client to time out); LOG_ERASE keeps the log
being written (PX4 unlinks it under its writer) and says what it did in a STATUSTEXT.
Answers go to the client that asked, at most :data:`BATCH` messages (and :data:`BUDGET_S` s)
per loop pass, so that a download never delays a control step.
"""

from __future__ import annotations

import calendar
import os
import re
import time

from .dialect import mavlink as M

BATCH = 32  # LOG_ENTRY / LOG_DATA messages per loop pass (≈ 2.9 kB: ≈ 0.6 MB/s at 200 passes/s)
BUDGET_S = 0.001  # wall time per loop pass spent sending
CHUNK = 90  # LOG_DATA payload
_STAMP = re.compile(r"_(\d{4}-\d\d-\d\d_\d\d-\d\d-\d\d)\.ulg$")
IDLE, LISTING, SENDING = "idle", "listing", "sending"


class LogService:
    def __init__(self, server, vehicle) -> None:
        self.server = server
        self.vehicle = vehicle
        self.state: str | None = None  # None: inactive (PX4's Inactive); else IDLE, LISTING, SENDING
        self.entries: list[tuple[str, int, int]] = []  # (path, size, time_utc) of each id
        self.dest = None  # (link, addr) answers go to
        self.next_entry = self.last_entry = 0
        self.index = -1  # id being sent
        self.offset = self.remaining = 0
        self.file = None

    @property
    def directory(self) -> str | None:
        log = getattr(self.vehicle, "flight_log", None)
        return None if log is None else log.directory

    def scan(self) -> list[tuple[str, int, int]]:
        """The logs in the folder, oldest first: (path, size, time_utc). time_utc is the start
        time in the name (``log_NNNN_YYYY-MM-DD_HH-MM-SS.ulg``, UTC), as PX4 dates a log by its
        path; the file's mtime (when it was last written) for a name without one."""
        folder = self.directory
        out = []
        try:
            names = sorted(n for n in os.listdir(folder) if n.endswith(".ulg")) if folder else []
        except OSError:
            names = []
        for name in names:
            path = os.path.join(folder, name)
            try:
                st = os.stat(path)
            except OSError:
                continue
            out.append((path, min(st.st_size, 0xFFFFFFFF), _start_time(name, st.st_mtime)))
        return out

    def handle(self, link, peer, msg) -> None:
        t = msg.get_type()
        self.dest = (link, peer.addr)
        if t == "LOG_REQUEST_LIST":
            self._request_list(int(msg.start), int(msg.end))
        elif t == "LOG_REQUEST_DATA":
            self._request_data(int(msg.id), int(msg.ofs), int(msg.count))
        elif t == "LOG_REQUEST_END":
            self._close()
            self.state = None
        elif t == "LOG_ERASE":
            self._erase()

    def _request_list(self, start: int, end: int) -> None:
        if self.state is None or start == 0:
            self._close()
            self.entries = self.scan()
        n = len(self.entries)
        self.next_entry, self.last_entry = (min(start, n - 1), min(end, n - 1)) if n else (0, 0)
        self.state = LISTING

    def _request_data(self, log_id: int, ofs: int, count: int) -> None:
        if self.state is None:  # PX4 needs a list first; here the folder is scanned instead
            self.entries = self.scan()
            self.state = IDLE
        if log_id >= len(self.entries):
            self._send(M.MAVLink_log_data_message(log_id, ofs, 0, bytes(CHUNK)))  # unknown id: empty
            return
        if log_id != self.index:
            self._close()
            try:
                self.file = open(self.entries[log_id][0], "rb")  # noqa: SIM115 (closed by _close)
            except OSError:
                self._send(M.MAVLink_log_data_message(log_id, ofs, 0, bytes(CHUNK)))  # erased meanwhile
                return
            self.index = log_id
        size = self.entries[log_id][1]
        self.offset = ofs
        self.remaining = min(count, max(0, size - ofs))
        self.state = SENDING

    def _erase(self) -> None:
        self._close()
        self.state = None
        log = getattr(self.vehicle, "flight_log", None)
        writing = None if log is None else log.path
        gone = kept = 0
        for path, _, _ in self.scan():
            if writing is not None and os.path.abspath(path) == os.path.abspath(writing):
                kept += 1
                continue
            try:
                os.remove(path)
                gone += 1
            except OSError:
                kept += 1
        self.server.statustext("info", f"Logs erased: {gone}" + (f", {kept} kept (being written)" if kept else ""))

    def _close(self) -> None:
        if self.file is not None:
            self.file.close()
        self.file = None
        self.index = -1
        if self.state == SENDING:
            self.state = IDLE

    def _send(self, msg) -> None:
        if self.dest is not None:
            link, addr = self.dest
            link.send_to(msg, addr)

    def pump(self) -> None:
        """Send the next batch of a running list or download (called once per loop pass)."""
        if self.state not in (LISTING, SENDING):
            return
        end = time.monotonic() + BUDGET_S
        for _ in range(BATCH):
            if self.state == LISTING:
                self._send_entry()
            elif self.state == SENDING:
                self._send_data()
            else:
                return
            if time.monotonic() > end:
                return

    def _send_entry(self) -> None:
        i, n = self.next_entry, len(self.entries)
        _, size, date = self.entries[i] if i < n else ("", 0, 0)
        self._send(M.MAVLink_log_entry_message(i, n, self.last_entry, date, size))
        if i >= self.last_entry:
            self.state = IDLE
        else:
            self.next_entry += 1

    def _send_data(self) -> None:
        data = b""
        want = min(CHUNK, self.remaining)
        if want and self.file is not None:
            try:
                self.file.seek(self.offset)
                data = self.file.read(want)
            except OSError:
                data = b""
        self._send(M.MAVLink_log_data_message(self.index, self.offset, len(data), data.ljust(CHUNK, b"\0")))
        self.offset += len(data)
        self.remaining -= len(data)
        if len(data) < CHUNK or self.remaining == 0:
            self.state = IDLE


def _start_time(name: str, mtime: float) -> int:
    m = _STAMP.search(name)
    if m:
        try:
            return calendar.timegm(time.strptime(m.group(1), "%Y-%m-%d_%H-%M-%S"))
        except ValueError:
            pass
    return int(mtime)
