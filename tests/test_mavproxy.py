"""A real MAVProxy session against the vehicle, driven through MAVProxy's own command line.

MAVProxy is started as a user would start it, ``mavproxy.py --master=udpin:127.0.0.1:PORT``,
with stdin and stdout on pipes: the test types commands at the ``MODE>`` prompt and reads
what MAVProxy prints. Why not ``--daemon`` / ``--non-interactive``: with either of them
MAVProxy's main thread only sleeps and never reads stdin (``mavproxy.py``, end of
``main``), so there would be no prompt to type at. In interactive mode on Linux the prompt
is a plain ``input()`` (``MAVProxy/modules/lib/rline.py``), which reads a pipe fine, and
EOF on stdin ends the session cleanly. No GUI module is loaded (``--default-modules`` lists
only console-free ones, no ``--console`` / ``--map``), and ``terrain`` is left out because it
downloads elevation tiles. ``ftp`` is left out of the main session: the vehicle's MAVLink
FTP serves only the component metadata (read-only, as PX4 serves its ``/etc/extras``), so
MAVProxy's ``@PARAM/param.pck`` is refused (FileNotFound) before it falls back to
PARAM_REQUEST_LIST; :func:`test_mavproxy_px4_services` loads it and checks exactly that (with
GET_HOME_POSITION, the other PX4 service MAVProxy asks for).
Logs, ``mav.parm`` and ``way.txt`` go to ``--state-basedir`` in ``tmp_path``; ``HOME``
points into ``tmp_path`` too, so no ``~/.mavproxy`` of the user is read or written.

The vehicle also sends to a second, silent pymavlink port owned by the test: that is the
vehicle's own telemetry (HEARTBEAT modes, the NAMED_VALUE_FLOAT ``CTL_TYPE`` of the
controller actually flying, GLOBAL_POSITION_INT), used to confirm what MAVProxy showed.

MAVProxy 1.8.75 with pymavlink 2.4.50 cannot change a PX4 mode by name: ``mode LOITER``
looks the name up in ``mavutil.px4_map``, gets the tuple (base_mode, main, sub) and passes
the tuple on as if it were one number, and packing the COMMAND_LONG fails with
``ERROR in command ['LOITER']: required argument is not a float`` (nothing is sent). When
MAVProxy prints that, :func:`set_mode` types the COMMAND_LONG that pymavlink's
``set_mode_px4`` means to send, ``long DO_SET_MODE <base> <main> <sub>`` from the same
``px4_map``; with a MAVProxy that works, the ``mode`` command itself is what is tested.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("MAVProxy")

from pymavlink import mavutil  # noqa: E402
from vehicle_proc import Gcs, VehicleProcess, free_udp_port  # noqa: E402

from autopilot import params as P  # noqa: E402

SPEEDUP = 5.0
SESSION_BUDGET = 180.0  # s of wall time for the main session (a bound on a hang, not a figure)
SERVICES_BUDGET = 90.0  # s for the second, short session
MODULES = "log,wp,rally,fence,param,arm,mode,misc,cmdlong"
EARTH_RADIUS = 6371000.0
MODE_BUG = "required argument is not a float"


def _mavproxy_script() -> str:
    path = os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")])
    script = shutil.which("mavproxy.py", path=path)
    if script is None:
        pytest.fail("mavproxy.py is not installed: install the test extras (pip install -e '.[test]')")
    return script


def _distance_m(lat1, lon1, lat2, lon2) -> float:
    dn = math.radians(lat2 - lat1) * EARTH_RADIUS
    de = math.radians(lon2 - lon1) * EARTH_RADIUS * math.cos(math.radians(lat1))
    return math.hypot(dn, de)


class MavProxy:
    """``mavproxy.py`` as a subprocess: commands go to its stdin, its output lines are collected."""

    def __init__(self, script: str, port: int, workdir: Path, deadline: float, modules: str = MODULES) -> None:
        self.deadline = deadline
        self.lines: list[str] = []  # MAVProxy's output only (what expect() searches)
        self.transcript: list[str] = []  # output and the commands typed, for diagnostics
        self.notes: list[str] = []
        self.eof = False
        self.cv = threading.Condition()
        self.extra_diagnostics = lambda: ""
        home = workdir / "home"
        home.mkdir(exist_ok=True)
        env = dict(os.environ, PYTHONUNBUFFERED="1", HOME=str(home))
        env.pop("DISPLAY", None)
        cmd = [
            sys.executable,
            script,
            f"--master=udpin:127.0.0.1:{port}",
            f"--default-modules={modules}",
            f"--state-basedir={workdir}",
            "--aircraft=quadsim",
            "--source-system=255",
        ]
        self.proc = subprocess.Popen(
            cmd,
            cwd=workdir,
            env=env,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            start_new_session=True,  # its own process group, so teardown can stop all of it
        )
        self.t0 = time.monotonic()
        self.reader = threading.Thread(target=self._read, name="mavproxy-stdout", daemon=True)
        self.reader.start()

    def _read(self) -> None:
        for raw in self.proc.stdout:
            line = raw.rstrip("\n")
            with self.cv:
                self.lines.append(line)
                self.transcript.append(f"[{time.monotonic() - self.t0:6.2f}] {line}")
                self.cv.notify_all()
        with self.cv:
            self.eof = True
            self.cv.notify_all()

    def mark(self) -> int:
        with self.cv:
            return len(self.lines)

    def send(self, command: str) -> int:
        """Type ``command`` at the prompt; returns the output position from which to look for its answer."""
        with self.cv:
            mark = len(self.lines)
            self.transcript.append(f"[{time.monotonic() - self.t0:6.2f}] >>> {command}")
        if self.proc.poll() is not None:
            raise AssertionError(f"MAVProxy exited (rc {self.proc.returncode}) before {command!r}\n{self.tail()}")
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return mark

    def tail(self, n: int = 60) -> str:
        with self.cv:
            text = "\n".join(self.transcript[-n:])
        extra = self.extra_diagnostics()
        return f"--- MAVProxy (last {n} lines) ---\n{text}" + (f"\n{extra}" if extra else "")

    def expect(self, pattern: str, since: int = 0, timeout: float = 10.0, required: bool = True) -> re.Match | None:
        """The first output line from ``since`` on that matches ``pattern``; fails after ``timeout`` s
        (or returns None if not ``required``)."""
        rx = re.compile(pattern)
        end = min(time.monotonic() + timeout, self.deadline)
        i = since
        with self.cv:
            while True:
                while i < len(self.lines):
                    m = rx.search(self.lines[i])
                    i += 1
                    if m:
                        return m
                left = end - time.monotonic()
                if left <= 0 or self.eof:
                    break
                self.cv.wait(left)
        if not required:
            return None
        why = "exited" if self.eof else f"printed nothing matching within {timeout:g} s (or the session budget)"
        raise AssertionError(f"MAVProxy {why}: expected /{pattern}/\n{self.tail()}")

    def printed(self, pattern: str, since: int = 0) -> list[str]:
        rx = re.compile(pattern)
        with self.cv:
            return [s for s in self.lines[since:] if rx.search(s)]

    def command(self, command: str, pattern: str, timeout: float = 10.0) -> re.Match:
        return self.expect(pattern, self.send(command), timeout)

    def close(self) -> int | None:
        if self.proc.poll() is None:
            try:  # EOF at the prompt: MAVProxy's input loop stops, it unloads its modules and exits
                self.proc.stdin.close()
            except OSError:
                pass
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                for sig, wait in ((signal.SIGTERM, 5), (signal.SIGKILL, 5)):
                    try:
                        os.killpg(self.proc.pid, sig)
                    except ProcessLookupError:
                        break
                    try:
                        self.proc.wait(wait)
                        break
                    except subprocess.TimeoutExpired:
                        continue
        self.reader.join(5)
        return self.proc.returncode


class Telemetry:
    """The vehicle's own telemetry on the test's silent port, read in a thread."""

    def __init__(self, gcs: Gcs) -> None:
        self.conn = gcs.m
        self.lock = threading.Lock()
        self.modes: list[str] = []  # mode changes, as pymavlink names PX4 custom modes
        self.armed = None
        self.ctl_type = None  # NAMED_VALUE_FLOAT CTL_TYPE: the controller flying
        self.rel_alt = None
        self.max_rel_alt = -math.inf
        self.heartbeats = 0
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, name="telemetry", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                m = self.conn.recv_match(blocking=True, timeout=0.2)
            except OSError:
                return
            if m is None or m.get_srcSystem() != 1:
                continue
            t = m.get_type()
            with self.lock:
                if t == "HEARTBEAT":
                    self.heartbeats += 1
                    mode = mavutil.interpret_px4_mode(m.base_mode, m.custom_mode)
                    if not self.modes or self.modes[-1] != mode:
                        self.modes.append(mode)
                    self.armed = bool(m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                elif t == "NAMED_VALUE_FLOAT" and m.name == "CTL_TYPE":
                    self.ctl_type = m.value
                elif t == "GLOBAL_POSITION_INT":
                    self.rel_alt = m.relative_alt / 1000.0
                    self.max_rel_alt = max(self.max_rel_alt, self.rel_alt)

    def get(self, name):
        with self.lock:
            return getattr(self, name)

    def reset_max_alt(self) -> None:
        with self.lock:
            self.max_rel_alt = -math.inf

    def summary(self) -> str:
        with self.lock:
            return (
                f"--- vehicle telemetry --- modes {self.modes}, armed {self.armed}, CTL_TYPE {self.ctl_type}, "
                f"rel_alt {self.rel_alt}, max {self.max_rel_alt}, heartbeats {self.heartbeats}"
            )

    def close(self) -> None:
        self._stop.set()
        self.thread.join(2)


def wait_for(what: str, fn, mp: MavProxy, timeout: float, interval: float = 0.25):
    """Poll ``fn`` until it returns something truthy; fail with MAVProxy's transcript otherwise."""
    end = min(time.monotonic() + timeout, mp.deadline)
    last = None
    while time.monotonic() < end:
        last = fn()
        if last:
            return last
        time.sleep(interval)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what} (last: {last!r})\n{mp.tail()}")


# ---- what MAVProxy shows ----------------------------------------------------------------------
def heartbeat(mp: MavProxy) -> tuple[str, bool]:
    """(mode, armed) from the last HEARTBEAT MAVProxy holds (``status HEARTBEAT``)."""
    m = mp.command("status HEARTBEAT", r"HEARTBEAT \{.*base_mode : (\d+), custom_mode : (\d+)", 5)
    base, custom = int(m.group(1)), int(m.group(2))
    return mavutil.interpret_px4_mode(base, custom), bool(base & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def position(mp: MavProxy) -> tuple[float, float, float]:
    """(lat, lon, relative altitude m) from ``status GLOBAL_POSITION_INT``."""
    m = mp.command(
        "status GLOBAL_POSITION_INT",
        r"GLOBAL_POSITION_INT \{.*lat : (-?\d+), lon : (-?\d+), alt : (-?\d+), relative_alt : (-?\d+)",
        5,
    )
    return int(m.group(1)) / 1e7, int(m.group(2)) / 1e7, int(m.group(4)) / 1000.0


def param_value(mp: MavProxy, name: str) -> str:
    """The vehicle's value, fetched afresh: ``param fetch NAME`` prints ``NAME = value``."""
    return mp.command(f"param fetch {name}", rf"\b{name} = (\S+)", 5).group(1)


def set_mode(mp: MavProxy, name: str) -> str:
    """``mode NAME`` at the prompt; the COMMAND_ACK result MAVProxy prints for it."""
    ack = r"Got COMMAND_ACK: DO_SET_MODE: (\w+)"
    m = mp.command(f"mode {name}", rf"{ack}|ERROR in command \['{name}'\]: (.*)", 5)
    if m.group(1):
        return m.group(1)
    assert MODE_BUG in m.group(2), f"mode {name}: unexpected MAVProxy error {m.group(2)!r}\n{mp.tail()}"
    mp.notes.append(f"mode {name}: MAVProxy px4_map bug ({MODE_BUG}); sent long DO_SET_MODE instead")
    base, main, sub = mavutil.px4_map[name]
    return mp.command(f"long DO_SET_MODE {base} {main} {sub}", ack, 5).group(1)


def took_off(mp: MavProxy, rel_alt: float) -> bool:
    """Hold (PX4's mode after a takeoff), armed, within 0.3 m of ``rel_alt`` above home."""
    mode, armed = heartbeat(mp)
    return mode == "LOITER" and armed and abs(position(mp)[2] - rel_alt) < 0.3


def wait_mode(mp: MavProxy, name: str, timeout: float = 10.0) -> None:
    wait_for(f"MAVProxy to show mode {name}", lambda: heartbeat(mp)[0] == name, mp, timeout)


MISSION_FILE = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t{lat:.7f}\t{lon:.7f}\t{alt:.3f}\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t5.000\t1
2\t0\t3\t16\t0\t0\t0\t0\t{lat_n:.7f}\t{lon:.7f}\t5.000\t1
3\t0\t3\t20\t0\t0\t0\t0\t0\t0\t0\t1
"""


@contextlib.contextmanager
def _session(tmp_path: Path, budget: float, modules: str = MODULES, setup: tuple[tuple[str, str], ...] = ()):
    """MAVProxy listening, a silent telemetry port, the vehicle sending to both; all stopped afterwards."""
    script = _mavproxy_script()
    deadline = time.monotonic() + budget
    port = free_udp_port()
    gcs = Gcs()
    mp = veh = tel = None
    try:
        mp = MavProxy(script, port, tmp_path, deadline, modules)
        mp.expect(r"Waiting for heartbeat", timeout=20)
        for cmd, answer in setup:  # typed and answered before the vehicle exists
            mp.command(cmd, answer, timeout=20)
        veh = VehicleProcess(tmp_path, [port, gcs.port], speedup=SPEEDUP)
        tel = Telemetry(gcs)
        mp.extra_diagnostics = lambda: tel.summary() + "\n--- vehicle log (tail) ---\n" + veh.output()[-3000:]
        yield mp, veh, tel
    finally:
        if mp is not None:
            mp.close()
        if tel is not None:
            tel.close()
        if veh is not None:
            veh.stop()
        gcs.close()
        if mp is not None:
            (tmp_path / "mavproxy-transcript.txt").write_text("\n".join(mp.transcript) + "\n")
            for note in mp.notes:
                print("NOTE:", note)
    assert mp.proc.poll() is not None, "MAVProxy still running"
    assert veh.proc.poll() is not None, "vehicle still running"


@pytest.fixture
def session(tmp_path):
    with _session(tmp_path, SESSION_BUDGET) as s:
        yield s


@pytest.fixture
def ftp_session(tmp_path):
    with _session(
        tmp_path, SERVICES_BUDGET, MODULES + ",ftp", setup=(("ftp set debug 1; ftp set debug", r"debug\s+1"),)
    ) as s:
        yield s


def test_mavproxy_session(session, tmp_path):
    mp, veh, tel = session

    # ---- link: MAVProxy sees a PX4 quadrotor and downloads every parameter ------------------------
    mp.expect(r"Detected vehicle 1:1|online system 1", timeout=40)
    n = int(mp.expect(r"Received (\d+) parameters", timeout=20).group(1))
    assert n == len(P.TABLE)
    mode, armed = heartbeat(mp)
    assert (mode, armed) == ("LOITER", False)  # PX4 boots in Hold
    m = mp.command("status HEARTBEAT", r"HEARTBEAT \{type : (\d+), autopilot : (\d+)", 5)
    assert (int(m.group(1)), int(m.group(2))) == (mavutil.mavlink.MAV_TYPE_QUADROTOR, mavutil.mavlink.MAV_AUTOPILOT_PX4)
    home = mp.command(
        "status HOME_POSITION", r"HOME_POSITION \{latitude : (-?\d+), longitude : (-?\d+), altitude : (-?\d+)", 5
    )
    home_lat, home_lon, home_alt = int(home.group(1)) / 1e7, int(home.group(2)) / 1e7, int(home.group(3)) / 1000.0

    # ---- parameters: fetch, show, set (int byte-wise, float), a refused set --------------------------
    mark = mp.send("param fetch")
    mp.expect(r"Requested parameter list", mark, 5)
    assert int(mp.expect(r"Received (\d+) parameters", mark, 15).group(1)) == len(P.TABLE)
    # An int shown as "2": MAVProxy decodes PX4's byte-wise INT32 (a plain 2.0 float would show as 1073741824).
    assert mp.command("param show CTL_TYPE", r"^(?:\S+> )*CTL_TYPE\s+(\S+)$").group(1) == str(
        int(P.BY_NAME["CTL_TYPE"].default)
    )
    assert float(mp.command("param show MIS_TAKEOFF_ALT", r"MIS_TAKEOFF_ALT\s+(\S+)$").group(1)) == pytest.approx(
        P.BY_NAME["MIS_TAKEOFF_ALT"].default
    )
    wait_for("the vehicle's CTL_TYPE telemetry", lambda: tel.get("ctl_type") is not None, mp, 10)
    assert tel.get("ctl_type") == P.BY_NAME["CTL_TYPE"].default

    mark_set = mp.send("param set CTL_TYPE 1")
    wait_for("MAVProxy to hold CTL_TYPE 1", lambda: param_value(mp, "CTL_TYPE") == "1", mp, 6, 0.5)
    assert mp.command("param show CTL_TYPE", r"^(?:\S+> )*CTL_TYPE\s+(\S+)$").group(1) == "1"
    wait_for("the vehicle to fly LQR (NAMED_VALUE_FLOAT CTL_TYPE 1)", lambda: tel.get("ctl_type") == 1.0, mp, 5)

    mark_bad = mp.send("param set CTL_TYPE 7")  # out of range 0..2: refused, the unchanged value is echoed
    mp.expect(r"AP: Param set refused", mark_bad, 5)

    # ---- modes ---------------------------------------------------------------------------------------
    modes = mp.command("mode", r"Available modes:\s+(.*)$", 5).group(1)
    for name in ("POSCTL", "LOITER", "OFFBOARD", "TAKEOFF", "MISSION", "RTL", "LAND"):
        assert name in modes
    assert set_mode(mp, "LOITER") == "ACCEPTED"
    wait_mode(mp, "LOITER")
    mark = mp.mark()
    assert set_mode(mp, "MISSION") == "DENIED"  # no mission on board
    mp.expect(r"AP: Mission: no mission uploaded", mark, 5)
    assert set_mode(mp, "POSCTL") == "ACCEPTED"  # any mode while disarmed, as PX4
    wait_mode(mp, "POSCTL")
    mark = mp.send("arm throttle")  # but Position needs sticks to arm, and MAVProxy sends none
    assert mp.expect(r"Got COMMAND_ACK: COMPONENT_ARM_DISARM: (\w+)", mark, 5).group(1) == "DENIED"
    mp.expect(r"AP: PreArm: Position mode needs manual control input", mark, 5)
    assert set_mode(mp, "LOITER") == "ACCEPTED"
    wait_mode(mp, "LOITER")

    # ---- missions: the empty download, an upload and its download, clear ---------------------------
    assert mp.command("wp list", r"Requesting (\d+) waypoints", 5).group(1) == "0"
    lat_n = home_lat + math.degrees(10.0 / EARTH_RADIUS)
    wp_file = tmp_path / "mission.txt"
    wp_file.write_text(MISSION_FILE.format(lat=home_lat, lon=home_lon, alt=home_alt, lat_n=lat_n))
    mark = mp.send(f"wp load {wp_file}")
    mp.expect(r"Sent all 4 waypoints", mark, 10)
    mp.expect(r"Got MISSION_ACK: TYPE_MISSION: ACCEPTED", mark, 5)
    assert mp.command("wp set 2", r"Got COMMAND_ACK: DO_SET_MISSION_CURRENT: (\w+)", 5).group(1) == "ACCEPTED"
    current = mp.command("status MISSION_CURRENT", r"MISSION_CURRENT \{seq : (\d+), total : (\d+)", 5)
    assert current.groups() == ("2", "4")
    mark = mp.send("wp list")
    assert mp.expect(r"Requesting (\d+) waypoints", mark, 5).group(1) == "4"
    mp.expect(r"Saved 4 waypoints to ", mark, 10)
    items = [line.split() for line in mp.printed(r"^\d+ \d+ -?[\d.]+ -?[\d.]+ -?[\d.]+ p1=", mark)]
    assert [int(i[0]) for i in items] == [16, 22, 16, 20]
    assert float(items[2][2]) == pytest.approx(lat_n, abs=1e-7) and float(items[2][4]) == pytest.approx(5.0)
    assert mp.command("fence list", r"Requesting (\d+) fence items", 5).group(1) == "0"
    assert mp.command("rally list", r"Requesting (\d+) rally items", 5).group(1) == "0"
    mp.send("wp clear")
    wait_for(
        "the mission to be cleared",
        lambda: mp.command("wp list", r"Requesting (\d+) waypoints", 5).group(1) == "0",
        mp,
        5,
        0.5,
    )

    # ---- flight 1: takeoff (PX4: param7 is AMSL), fly-to, LAND, auto-disarm --------------------------
    mark = mp.send("takeoff 5")  # ArduPilot habit; to PX4 5 m is an AMSL altitude far below home
    assert mp.expect(r"Got COMMAND_ACK: NAV_TAKEOFF: (\w+)", mark, 5).group(1) == "DENIED"
    mp.expect(r"AP: Denied: takeoff altitude", mark, 5)
    assert heartbeat(mp)[1] is False

    mark_arm = mp.send("arm throttle")
    assert mp.expect(r"Got COMMAND_ACK: COMPONENT_ARM_DISARM: (\w+)", mark_arm, 5).group(1) == "ACCEPTED"
    mark = mp.send(f"takeoff {home_alt + 5.0:.2f}")  # at once: COM_DISARM_PRFLT disarms an idle vehicle
    assert mp.expect(r"Got COMMAND_ACK: NAV_TAKEOFF: (\w+)", mark, 5).group(1) == "ACCEPTED"
    mp.expect(r"\bARMED\b", mark_arm, 5)
    # In flight the state is judged from what repeats (HEARTBEAT, GLOBAL_POSITION_INT), not from a
    # one-shot STATUSTEXT: on a loaded machine MAVProxy falls behind and loopback UDP drops datagrams.
    wait_for("the takeoff to end in Hold at 5 m", lambda: took_off(mp, 5.0), mp, 20)
    assert 4.8 <= tel.get("max_rel_alt") <= 6.0

    mark = mp.send(f"guided {lat_n:.7f} {home_lon:.7f} 5")  # DO_REPOSITION (COMMAND_INT, relative alt)
    assert mp.expect(r"Got COMMAND_ACK: DO_REPOSITION: (\w+)", mark, 5).group(1) == "ACCEPTED"
    wait_for(
        "the vehicle to reach the fly-to point",
        lambda: _distance_m(*position(mp)[:2], lat_n, home_lon) < 0.5,
        mp,
        20,
    )

    mark = mp.mark()
    assert set_mode(mp, "LAND") == "ACCEPTED"
    mp.expect(r"\bDISARMED\b", mark, 45)  # landed and auto-disarmed (MAVProxy prints it from HEARTBEAT)
    lat, lon, rel = position(mp)
    assert _distance_m(lat, lon, lat_n, home_lon) < 1.0 and abs(rel) < 0.2
    assert heartbeat(mp)[1] is False

    # ---- flight 2: MIS_TAKEOFF_ALT (float param) used by TAKEOFF mode, then RTL ----------------------
    mp.send("param set MIS_TAKEOFF_ALT 3")
    wait_for("MIS_TAKEOFF_ALT 3", lambda: float(param_value(mp, "MIS_TAKEOFF_ALT")) == 3.0, mp, 6, 0.5)
    assert set_mode(mp, "LOITER") == "ACCEPTED"
    wait_mode(mp, "LOITER")
    tel.reset_max_alt()
    mark = mp.send("arm throttle")
    assert mp.expect(r"Got COMMAND_ACK: COMPONENT_ARM_DISARM: (\w+)", mark, 5).group(1) == "ACCEPTED"
    assert set_mode(mp, "TAKEOFF") == "ACCEPTED"
    wait_for("the takeoff to end in Hold at 3 m", lambda: took_off(mp, 3.0), mp, 20)

    mark = mp.mark()
    assert set_mode(mp, "RTL") == "ACCEPTED"
    mp.expect(r"\bDISARMED\b", mark, 55)
    lat, lon, rel = position(mp)
    assert _distance_m(lat, lon, home_lat, home_lon) < 1.0 and abs(rel) < 0.2
    assert tel.get("max_rel_alt") >= float(P.BY_NAME["RTL_RETURN_ALT"].default) - 0.3  # climbed to the return altitude

    # ---- what stayed true throughout -------------------------------------------------------------
    # The refused CTL_TYPE 7: MAVProxy gave up after its retries and names the value the vehicle echoed.
    mp.expect(r"Failed to set CTL_TYPE to 7 \(invalid returned value 1\)", mark_bad, 10)
    assert param_value(mp, "CTL_TYPE") == "1" and tel.get("ctl_type") == 1.0
    assert not mp.printed(r"Failed to set CTL_TYPE to 1\b", mark_set)
    assert not mp.printed(r"Failed to set MIS_TAKEOFF_ALT")
    seen = tel.get("modes")
    for name in ("POSCTL", "LOITER", "TAKEOFF", "LAND", "RTL"):
        assert name in seen, f"the vehicle never reported {name}: {seen}"
    assert tel.get("armed") is False
    assert "Traceback" not in "\n".join(mp.lines), mp.tail()
    assert "not handled" not in veh.output()  # no packet from MAVProxy made a vehicle handler raise


def test_mavproxy_px4_services(ftp_session):
    """Two things MAVProxy asks of a PX4 and PX4 answers; both checked, both reported together.

    1. With MAVProxy's default ``ftp`` module loaded, the parameter download starts with a
       MAVLink-FTP OpenFileRO of ``@PARAM/param.pck``; PX4 answers it (a NAK for that path), so
       MAVProxy falls back to PARAM_REQUEST_LIST at once. A vehicle that never answers makes
       MAVProxy wait for its FTP timeouts (``FTP: request timed out``, ~10 s) first.
    2. ``gethome`` (misc module; the wp module sends it too when it has no HOME_POSITION) is
       MAV_CMD_GET_HOME_POSITION, which PX4 handles as REQUEST_MESSAGE(HOME_POSITION): ACCEPTED,
       then HOME_POSITION. MAVProxy hides this command's ACK (``should_show_command_ack``), so
       the result is read from ``status COMMAND_ACK``.
    """
    mp, veh, tel = ftp_session
    problems = []
    mp.expect(r"Detected vehicle 1:1|online system 1", timeout=15)
    # With ftp debug on (set before the vehicle started), MAVProxy prints "ftp open failed" when the
    # OpenFileRO is NAKed; a vehicle that stays silent makes it retry until its own timeout instead.
    if mp.expect(r"ftp open failed", 0, 30, required=False) is None:
        problems.append("MAVProxy's FTP OpenFileRO of @PARAM/param.pck got no NAK from the vehicle")
    if mp.expect(r"Received (\d+) parameters", 0, 30, required=False) is None:
        problems.append("no full parameter list after MAVProxy's FTP fallback")

    mp.send("gethome")
    get_home = mavutil.mavlink.MAV_CMD_GET_HOME_POSITION

    def ack():  # ``status COMMAND_ACK`` prints nothing until a first COMMAND_ACK has arrived
        m = mp.expect(r"COMMAND_ACK \{command : (\d+), result : (\d+)", mp.send("status COMMAND_ACK"), 0.5, False)
        return (int(m.group(2)),) if m and int(m.group(1)) == get_home else None

    (result,) = wait_for("a COMMAND_ACK for MAV_CMD_GET_HOME_POSITION", ack, mp, 5)
    if result != mavutil.mavlink.MAV_RESULT_ACCEPTED:
        problems.append(f"MAV_CMD_GET_HOME_POSITION answered {mavutil.mavlink.enums['MAV_RESULT'][result].name}")
    assert not problems, "; ".join(problems) + "\n" + mp.tail(30)
