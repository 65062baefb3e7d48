"""Onboard logs, in-process: one ULog per flight read by pyulog, a full disk, a cut file, the log
protocol's answers (autopilot.flightlog, autopilot.ulog, autopilot.mavlink.log_service).

The same over MAVLink against a real vehicle process, with pymavlink and MAVSDK downloads and
kill -9, is in tests/test_logs_vehicle.py."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
from pyulog import ULog

from autopilot import flightlog, ulog
from autopilot.commander import Mode
from autopilot.mavlink.dialect import mavlink as M
from autopilot.mavlink.log_service import CHUNK, LogService
from autopilot.params import ParamStore
from autopilot.vehicle import Vehicle

TOPICS = {"vehicle_local_position", "vehicle_local_position_groundtruth", "vehicle_attitude", "trajectory_setpoint",
          "actuator_motors", "quadsim_control", "vehicle_status", "battery_status", "sensor_combined", "sensor_baro",
          "vehicle_magnetometer", "vehicle_gps_position", "estimator_status", "sim_wind"}  # fmt: skip


def _vehicle(folder: Path) -> tuple[Vehicle, list]:
    v = Vehicle(ParamStore(None))
    flightlog.attach(v, str(folder), None, per_sysid=False)
    said: list = []

    def notify(severity, text):  # what MavlinkServer.statustext does: send, and log while a flight is logged
        said.append((severity, text))
        v.flight_log.text(severity, text)

    v.commander.notify = notify
    return v, said


def _run(v: Vehicle, seconds: float, until=None) -> bool:
    for _ in range(int(round(seconds / v.core.dt))):
        v.step()
        if until is not None and until():
            return True
    return until is None


def _closed(v: Vehicle, timeout: float = 30.0) -> None:
    """Wait (bounded) until the writer has closed the flight's file."""
    end = time.monotonic() + timeout
    while v.flight_log.path is not None and time.monotonic() < end:
        time.sleep(0.02)
    assert v.flight_log.path is None, "the writer did not close the log"


def _fly(v: Vehicle, alt: float = 3.0) -> None:
    """Arm, take off to ``alt``, switch the controller in flight, land, disarm."""
    v.commander.set_mode(Mode.LOITER)  # after a landing the vehicle is in Land, which cannot arm
    assert v.commander.arm()[0]
    v.commander.takeoff(alt)
    assert _run(v, 20.0, lambda: v.commander.mode is Mode.LOITER)
    assert v.set_param("CTL_TYPE", 1) == ""
    _run(v, 2.0)
    v.commander.land()
    assert _run(v, 40.0, lambda: not v.commander.armed)
    _run(v, 0.05)


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """One flight logged in-process: (vehicle, log file, statustexts)."""
    folder = tmp_path_factory.mktemp("flown") / "logs"
    v, said = _vehicle(folder)
    _fly(v)
    _closed(v)
    files = sorted(folder.glob("*.ulg"))
    assert len(files) == 1, files
    return v, files[0], said


def test_one_flight_one_ulog_read_by_pyulog(flown):
    v, path, said = flown
    u = ULog(str(path))
    assert not u.file_corruption
    assert TOPICS <= {d.name for d in u.data_list}
    pos = u.get_dataset("vehicle_local_position").data
    truth = u.get_dataset("vehicle_local_position_groundtruth").data
    # Climbed to the take-off height (NED: z negative up) and came back down.
    assert -pos["z"].min() == pytest.approx(3.0, abs=0.2)
    assert abs(pos["z"][0]) < 0.1 and abs(pos["z"][-1]) < 0.1
    assert abs(truth["z"] - pos["z"]).max() < 0.05  # the paper world flies on the truth
    t = pos["timestamp"]
    assert (t[1:] > t[:-1]).all() and u.start_timestamp <= t[0]
    status = u.get_dataset("vehicle_status").data
    assert status["arming_state"][0] == 2 and 17 in status["nav_state"] and 18 in status["nav_state"]
    # Parameters: all of them at arming, and the change made in flight, as it happened.
    assert u.initial_parameters["CTL_TYPE"] == 2 and len(u.initial_parameters) == len(v.params.values)
    assert [(name, value) for _, name, value in u.changed_parameters] == [("CTL_TYPE", 1)]
    ctl = u.get_dataset("quadsim_control").data["ctl_type"]
    assert ctl[0] == 2 and ctl[-1] == 1
    # The flight's STATUSTEXTs, "Armed" (said before the first step) included.
    texts = [m.message for m in u.logged_messages]
    assert texts[0] == "Armed" and "Takeoff complete" in texts and texts[-1].startswith("Disarmed")
    assert u.msg_info_dict["sys_name"] == "quadsim"


def test_ulog_info_and_ulog2csv_read_it(flown, tmp_path):
    _, path, _ = flown
    bindir = Path(sys.executable).parent
    info = shutil.which("ulog_info", path=str(bindir)) or shutil.which("ulog_info")
    csv = shutil.which("ulog2csv", path=str(bindir)) or shutil.which("ulog2csv")
    assert info and csv, "pyulog's command-line tools are not installed"
    out = subprocess.run([info, str(path)], capture_output=True, text=True, timeout=120, check=True).stdout
    assert "vehicle_local_position" in out and "sys_name: quadsim" in out
    subprocess.run([csv, "-o", str(tmp_path), "-m", "vehicle_status", str(path)], timeout=120, check=True)
    (name,) = [p.name for p in tmp_path.glob("*.csv")]
    head = (tmp_path / name).read_text().splitlines()[0]
    assert head.startswith("timestamp,nav_state,arming_state")


def test_a_cut_log_is_read_up_to_its_last_whole_message(flown, tmp_path):
    """A file cut anywhere (a process killed mid-write) still parses; the data only shrinks."""
    _, path, _ = flown
    raw = path.read_bytes()
    counts = []
    for cut in (len(raw) // 7, len(raw) // 3 + 1, len(raw) // 2 + 3, len(raw) - 5, len(raw)):
        part = tmp_path / f"cut{cut}.ulg"
        part.write_bytes(raw[:cut])
        u = ULog(str(part))
        counts.append(len(u.get_dataset("vehicle_local_position").data["timestamp"]))
    assert counts == sorted(counts) and counts[0] > 0


class _FullDisk:
    """A log file on a disk that fills after ``room`` bytes."""

    def __init__(self, f, room: int) -> None:
        self.f, self.room, self.name = f, room, f.name

    def write(self, data) -> int:
        if len(data) > self.room:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.room -= len(data)
        return self.f.write(data)

    def fileno(self) -> int:
        return self.f.fileno()

    def close(self) -> None:
        self.f.close()


def test_full_disk_stops_logging_with_a_statustext_and_the_flight_goes_on(tmp_path, monkeypatch):
    v, said = _vehicle(tmp_path / "logs")
    real_open = flightlog.FlightLog._open
    monkeypatch.setattr(flightlog.FlightLog, "_open", lambda self, us: _FullDisk(real_open(self, us), 20_000))
    assert v.commander.arm()[0]
    v.commander.takeoff(3.0)
    assert _run(v, 20.0, lambda: any("Logging stopped" in t for _, t in said))
    assert ("critical", "Logging stopped: No space left on device (flight continues)") in said
    assert v.flight_log._queue is None  # nothing more is queued for a writer that stopped
    assert _run(v, 20.0, lambda: v.commander.mode is Mode.LOITER)  # the flight went on
    assert abs(v.core.truth[2] - 3.0) < 0.2 and v.commander.armed
    v.commander.land()
    assert _run(v, 40.0, lambda: not v.commander.armed)
    _closed(v)
    (path,) = (tmp_path / "logs").glob("*.ulg")  # what reached the disk is a readable log
    assert 0 < path.stat().st_size <= 20_000
    assert "vehicle_local_position" in ULog(str(path)).message_formats
    # The next flight logs again (space was freed).
    monkeypatch.setattr(flightlog.FlightLog, "_open", real_open)
    _fly(v)
    _closed(v)
    assert len(list((tmp_path / "logs").glob("*.ulg"))) == 2 and v.flight_log.error == ""


def test_ulog_topic_needs_a_timestamp_first():
    with pytest.raises(ValueError, match="timestamp"):
        ulog.Topic("bad", ulog.fields("float x; uint64_t timestamp"))


# ---- the log protocol, against a folder, without sockets ----------------------------------
class _Link:
    def __init__(self) -> None:
        self.sent: list = []

    def send_to(self, msg, addr) -> None:
        self.sent.append(msg)


def _service(folder: Path, writing: Path | None = None):
    texts: list = []
    server = SimpleNamespace(statustext=lambda sev, text: texts.append(text))
    vehicle = SimpleNamespace(flight_log=SimpleNamespace(directory=str(folder), path=writing and str(writing)))
    return LogService(server, vehicle), _Link(), texts


def _ask(svc: LogService, link: _Link, msg) -> list:
    link.sent.clear()
    svc.handle(link, SimpleNamespace(addr=("127.0.0.1", 1)), msg)
    for _ in range(1000):
        svc.pump()
    return list(link.sent)


def test_log_protocol_answers_as_px4(tmp_path):
    folder = tmp_path / "logs"
    svc, link, texts = _service(folder)
    # No logs (no folder yet): one empty LOG_ENTRY.
    (e,) = _ask(svc, link, M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    assert (e.id, e.num_logs, e.last_log_num, e.size) == (0, 0, 0, 0)
    folder.mkdir()
    blobs = [os.urandom(n) for n in (1000, 2 * CHUNK, 5)]
    names = ["log_0001_2026-12-17_16-06-34.ulg", "log_0002_2026-12-17_16-08-24.ulg", "log_0003_x.ulg"]
    for name, b in zip(names, blobs, strict=True):
        (folder / name).write_bytes(b)
    os.utime(folder / names[2], (1_700_000_000, 1_700_000_000))
    (folder / "notes.txt").write_text("not a log")
    entries = _ask(svc, link, M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    assert [(e.id, e.num_logs, e.last_log_num, e.size) for e in entries] == [
        (0, 3, 2, 1000),
        (1, 3, 2, 180),
        (2, 3, 2, 5),
    ]
    # Dated by the start time in the name (UTC), as PX4 dates a log by its path (a copied file's
    # mtime would be the copy's); the mtime only for a name without a date.
    assert [e.time_utc for e in entries] == [1797523594, 1797523704, 1_700_000_000]
    # One entry asked for; a range past the end is clamped to the last log, as PX4 does.
    assert [e.id for e in _ask(svc, link, M.MAVLink_log_request_list_message(1, 1, 1, 1))] == [1]
    assert [e.id for e in _ask(svc, link, M.MAVLink_log_request_list_message(1, 1, 9, 12))] == [2]
    # The whole of log 0, in 90-byte pieces; the last one short.
    got = _ask(svc, link, M.MAVLink_log_request_data_message(1, 1, 0, 0, 0xFFFFFFFF))
    assert [d.ofs for d in got] == list(range(0, 1000, CHUNK))
    assert b"".join(bytes(d.data[: d.count]) for d in got) == blobs[0]
    # Exactly two pieces of log 1 (no trailing empty one); a part of it from an offset.
    got = _ask(svc, link, M.MAVLink_log_request_data_message(1, 1, 1, 0, 2 * CHUNK))
    assert [(d.id, d.ofs, d.count) for d in got] == [(1, 0, CHUNK), (1, CHUNK, CHUNK)]
    (d,) = _ask(svc, link, M.MAVLink_log_request_data_message(1, 1, 1, 100, 30))
    assert (d.ofs, d.count, bytes(d.data[:30])) == (100, 30, blobs[1][100:130])
    # At or past the end, and an id that does not exist: one empty LOG_DATA.
    (d,) = _ask(svc, link, M.MAVLink_log_request_data_message(1, 1, 2, 5, 90))
    assert (d.id, d.ofs, d.count) == (2, 5, 0)
    (d,) = _ask(svc, link, M.MAVLink_log_request_data_message(1, 1, 7, 0, 90))
    assert (d.id, d.ofs, d.count) == (7, 0, 0)
    # LOG_REQUEST_END stops a download.
    link.sent.clear()
    svc.handle(link, SimpleNamespace(addr=("127.0.0.1", 1)), M.MAVLink_log_request_data_message(1, 1, 0, 0, 1000))
    svc.handle(link, SimpleNamespace(addr=("127.0.0.1", 1)), M.MAVLink_log_request_end_message(1, 1))
    svc.pump()
    assert link.sent == []
    # Erase: all gone, the list is empty again.
    assert _ask(svc, link, M.MAVLink_log_erase_message(1, 1)) == []
    assert texts == ["Logs erased: 3"] and sorted(p.name for p in folder.iterdir()) == ["notes.txt"]
    (e,) = _ask(svc, link, M.MAVLink_log_request_list_message(1, 1, 0, 0xFFFF))
    assert e.num_logs == 0


def test_erase_keeps_the_log_being_written(tmp_path):
    (tmp_path / "log_0001_a.ulg").write_bytes(b"old")
    (tmp_path / "log_0002_b.ulg").write_bytes(b"flying")
    svc, link, texts = _service(tmp_path, writing=tmp_path / "log_0002_b.ulg")
    (e,) = _ask(svc, link, M.MAVLink_log_request_list_message(1, 1, 1, 1))  # the current log is listed
    assert (e.num_logs, e.size) == (2, 6)
    _ask(svc, link, M.MAVLink_log_erase_message(1, 1))
    assert [p.name for p in tmp_path.iterdir()] == ["log_0002_b.ulg"]
    assert texts == ["Logs erased: 1, 1 kept (being written)"]


def test_log_protocol_answers_hostile_requests_briefly(tmp_path):
    """Extreme ids, offsets and counts, a range backwards: each answered by what exists, no more."""
    blob = os.urandom(500)
    (tmp_path / "log_0001_a.ulg").write_bytes(blob)
    svc, link, _ = _service(tmp_path)
    u16, u32 = 0xFFFF, 0xFFFFFFFF
    for start, end in ((u16, 0), (u16, u16), (0, 0), (5, 1)):
        (e,) = _ask(svc, link, M.MAVLink_log_request_list_message(1, 1, start, end))
        assert (e.id, e.num_logs, e.size) == (0, 1, 500)
    for log_id, ofs, count in ((u16, u32, u32), (0, u32, u32), (0, 499, u32), (0, 0, 0)):
        (d,) = _ask(svc, link, M.MAVLink_log_request_data_message(1, 1, log_id, ofs, count))
        assert (d.id, d.ofs, d.count) == (log_id, ofs, 1 if ofs == 499 else 0)
    assert bytes(d.data[:0]) == b"" and (tmp_path / "log_0001_a.ulg").read_bytes() == blob


def test_plot_flight_reads_a_ulg(flown, tmp_path):
    from gcs_scripts import plot_flight

    _, path, _ = flown
    d = plot_flight.read_ulog(str(path))
    assert d["p"].shape == d["ref"].shape == d["wind"].shape == (len(d["t"]), 3)
    assert d["p"][:, 2].max() == pytest.approx(3.0, abs=0.2)  # z up, as the .csv and .tlog readers give it
    assert d["ctl"][0] == 2 and d["ctl"][-1] == 1
    assert plot_flight.main([str(path), "--out", str(tmp_path)]) == 0
    assert len(list(tmp_path.glob("*.png"))) == 4
