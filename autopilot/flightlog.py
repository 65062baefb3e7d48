"""The onboard flight log: one ULog file per flight, from arming to disarming, as PX4's logger.

The control loop never waits on the disk. Once per step :meth:`FlightLog.on_step` notices
arming and disarming; every ``1 / rate`` s of simulation time it puts a snapshot (copies of a
few arrays and numbers) on a queue, and a writer thread turns snapshots into ULog messages
(:mod:`autopilot.ulog`) and writes them, whole messages only, at least every
:data:`FLUSH_S` s of wall time. A write error (a full disk) stops logging for that flight with
a STATUSTEXT; the flight goes on. A full queue drops snapshots (counted, and a ULog dropout).

Topics use PX4's names, fields and frames (local NED, body FRD; :mod:`autopilot.mavlink.frames`
converts) where a PX4 topic fits, and ``quadsim_*`` / ``sim_*`` names for the rest; every
topic and field is in ``docs/logs.md``. Timestamps are simulation time since boot, µs.
"""

from __future__ import annotations

import collections
import math
import numbers
import os
import queue
import threading
import time
from typing import NamedTuple

import numpy as np

from sim_bridge.boundary import (
    S_ACC,
    S_BARO_P,
    S_BARO_TEMP,
    S_GPS_EPH,
    S_GPS_EPV,
    S_GPS_FIX,
    S_GPS_HDOP,
    S_GPS_NEW,
    S_GPS_NSATS,
    S_GPS_POS,
    S_GPS_SACC,
    S_GPS_VDOP,
    S_GPS_VEL,
    S_GYR,
    S_MAG,
)
from sim_bridge.world_layout import C_WIND_DIR, C_WIND_SPD, W_FORCE, W_GUST, W_OMEGA

from . import __version__, ulog
from .controllers.attitude import A_PHI, A_PSI, A_THETA, A_THRUST
from .estimator.layout import E_FLAGS, E_MAG_RATIO, F_POS_HORIZ_ABS, F_POS_VERT_ABS, F_VELOCITY_HORIZ, F_VELOCITY_VERT
from .mavlink import frames

RATE_HZ = 50.0  # snapshots per second of simulation time
FLUSH_S = 0.5  # s (wall) at most between writes to the file
BUFFER_BYTES = 64 * 1024  # ... or when this much is waiting
MAX_QUEUE = 2000  # items waiting for the writer before new ones are dropped (≈ 40 s at 50 Hz)

# PX4's vehicle_status.nav_state for each of our modes (commander.Mode values).
NAV_STATE = {"altitude": 1, "position": 2, "mission": 3, "hold": 4, "return": 5, "offboard": 14,
             "stabilized": 15, "takeoff": 17, "land": 18, "follow me": 19, "orbit": 21}  # fmt: skip

LOCAL_POSITION = ("uint64_t timestamp; float x; float y; float z; float vx; float vy; float vz; float heading; "
                  "bool xy_valid; bool z_valid; bool v_xy_valid; bool v_z_valid; double ref_lat; double ref_lon; "
                  "float ref_alt")  # fmt: skip
TOPICS = {
    "vehicle_local_position": LOCAL_POSITION,
    "vehicle_local_position_groundtruth": LOCAL_POSITION,
    "vehicle_attitude": "uint64_t timestamp; float[4] q",
    "vehicle_attitude_groundtruth": "uint64_t timestamp; float[4] q",
    "vehicle_angular_velocity": "uint64_t timestamp; float[3] xyz",
    "vehicle_global_position": "uint64_t timestamp; double lat; double lon; float alt",
    "trajectory_setpoint": "uint64_t timestamp; float[3] position; float[3] velocity; float[3] acceleration; "
    "float yaw; float yawspeed",
    "vehicle_attitude_setpoint": "uint64_t timestamp; float roll_body; float pitch_body; float yaw_body; "
    "float thrust_n",
    "actuator_motors": "uint64_t timestamp; float[4] control",
    "quadsim_control": "uint64_t timestamp; uint8_t ctl_type; uint8_t level; bool motors_on; uint8_t saturation; "
    "float[4] u; float[4] omega_sq_cmd; float[4] omega",
    "vehicle_status": "uint64_t timestamp; uint8_t nav_state; uint8_t arming_state; bool nav_lost",
    "vehicle_land_detected": "uint64_t timestamp; bool landed",
    "battery_status": "uint64_t timestamp; float voltage_v; float current_a; float discharged_mah; float remaining; "
    "uint8_t cell_count; bool connected",
    "sensor_combined": "uint64_t timestamp; float[3] gyro_rad; float[3] accelerometer_m_s2",
    "sensor_baro": "uint64_t timestamp; float pressure; float temperature",
    "vehicle_magnetometer": "uint64_t timestamp; float[3] magnetometer_ga",
    "vehicle_gps_position": "uint64_t timestamp; uint64_t time_utc_usec; double latitude_deg; double longitude_deg; "
    "double altitude_msl_m; uint8_t fix_type; uint8_t satellites_used; float eph; float epv; float hdop; float vdop; "
    "float vel_n_m_s; float vel_e_m_s; float vel_d_m_s; float s_variance_m_s",
    "estimator_status": "uint64_t timestamp; uint16_t solution_status_flags; float vel_test_ratio; "
    "float pos_test_ratio; float hgt_test_ratio; float mag_test_ratio",
    "sim_wind": "uint64_t timestamp; float[3] force_ned; float[3] ext_force_ned; float[3] wind_ned",
}


class Snapshot(NamedTuple):
    """What one step hands the writer: copies, flight-core frame (ENU, FLU), SI units."""

    t: int  # µs since boot (simulation time)
    truth: np.ndarray  # the world's state (sim_bridge.state layout)
    est: np.ndarray  # the estimate, same layout
    ref: np.ndarray  # the position reference (autopilot.reference layout)
    aref: np.ndarray | None  # the attitude reference, in the attitude modes
    u: np.ndarray  # U1..U4 (N, N·m)
    omega_sq: np.ndarray  # rotor command Ω² (rad²/s²)
    omega: np.ndarray  # rotor speeds the world has (rad/s)
    ctl_type: int
    attitude: bool  # flying the attitude level
    motors_on: bool
    sat: int  # the allocation's saturation mask (autopilot.mixer SAT_*)
    force: np.ndarray  # the SIM_WIND_* disturbance (N, ENU)
    ext_force: np.ndarray  # all external force applied: disturbance and drag (N, ENU)
    gust: np.ndarray  # turbulence velocity (m/s, ENU)
    wind_spd: float  # mean wind, m/s (SIM_WIND_SPD)
    wind_dir: float  # ... from, degrees (SIM_WIND_DIR)
    battery: tuple  # voltage V, current A, drawn mAh, remaining 0..1, cells
    mode: str  # commander.Mode value
    armed: bool
    landed: bool
    nav_lost: bool
    sens: np.ndarray  # the sensor frame (sim_bridge.boundary)
    est_status: np.ndarray  # the estimator's flags and test ratios (E_FLAGS .. E_MAG_RATIO)


def make_topics() -> dict[str, ulog.Topic]:
    """Every logged topic with its ULog id (its place in :data:`TOPICS`)."""
    return {name: ulog.Topic(name, ulog.fields(spec), i) for i, (name, spec) in enumerate(TOPICS.items())}


class FlightLog:
    """One vehicle's onboard log: files in ``directory``, one per flight (``log_NNNN_<UTC>.ulg``)."""

    def __init__(self, vehicle, directory: str, rate_hz: float = RATE_HZ) -> None:
        self.vehicle = vehicle
        self.directory = directory
        self.every = max(1, round(1.0 / (rate_hz * vehicle.core.dt)))  # steps between snapshots
        self.topics = make_topics()
        self.path: str | None = None  # the file being written (set by the writer once open)
        self.dropped = 0  # snapshots dropped because the writer fell behind (all flights)
        self.written = 0  # bytes written (all flights)
        self.error = ""  # why the last flight's log stopped, if it did
        self._armed = False
        self._queue: queue.SimpleQueue | None = None
        self._thread: threading.Thread | None = None
        self._n = 0
        self._params: dict = {}
        self._drop_since: float | None = None
        self._said: str | None = None
        self._lock = threading.Lock()  # one writer at a time picks a file name
        self._recent: collections.deque = collections.deque(maxlen=16)  # texts while not logging

    # ---- the control loop's side (cheap) ------------------------------------------------------
    def on_step(self) -> None:
        """Once per step, after the step: start or end the flight's log, queue a snapshot when due."""
        try:
            armed = self.vehicle.commander.armed
            if armed != self._armed:
                self._armed = armed
                if armed:
                    self._start()
                else:
                    self._stop()
            if self.error and self._said != self.error:
                self._said = self.error
                self._queue = None  # the writer has stopped: nothing more is queued
                self.vehicle.commander.notify("critical", f"Logging stopped: {self.error} (flight continues)")
            if self._queue is None:
                return
            core = self.vehicle.core
            self._n += 1
            if core.sens[S_GPS_NEW]:
                self._put(("gps", self._now_us(), core.sens[S_GPS_FIX : S_GPS_SACC + 1].copy(), self.vehicle.unix_usec))
            if self._n % self.every == 0:
                self._put(self._snapshot())
                values = self.vehicle.params.values
                if values != self._params:
                    changed = {k: v for k, v in values.items() if self._params.get(k) != v}
                    self._params = dict(values)
                    self._put(("params", changed))
        except Exception as exc:  # the log must never take a step down
            self._fail(f"internal error ({type(exc).__name__}: {exc})")
            self._queue = None

    def text(self, severity: str, text: str) -> None:
        """A STATUSTEXT the vehicle sent: logged as a ULog 'L' message while a flight is logged (and
        the last second's before arming, such as "Armed", said before the log starts)."""
        item = ("text", self._now_us(), severity, text)
        if self._queue is not None:
            self._put(item)
        else:
            self._recent.append(item)

    def close(self, timeout: float = 5.0) -> None:
        """End the log being written (the process stops): what is queued is written, the file closed."""
        thread = self._thread
        self._stop()
        if thread is not None:
            thread.join(timeout)

    def _now_us(self) -> int:
        return int(round(self.vehicle.core.t * 1e6))

    def _put(self, item) -> None:
        q = self._queue
        if q.qsize() >= MAX_QUEUE:
            self.dropped += 1
            if self._drop_since is None:
                self._drop_since = self.vehicle.core.t
            return
        if self._drop_since is not None:
            q.put(("dropout", int(1000 * (self.vehicle.core.t - self._drop_since))))
            self._drop_since = None
        q.put(item)

    def _snapshot(self) -> Snapshot:
        v, core = self.vehicle, self.vehicle.core
        c, b, ws, wc = v.commander, v.battery, core.world.ws, core.world.wc
        attitude = core.level == "attitude"
        return Snapshot(
            t=self._now_us(),
            truth=core.truth.copy(),
            est=core.est.copy(),
            ref=core.ref.copy(),
            aref=core.aref.copy() if attitude else None,
            u=core.u.copy(),
            omega_sq=core.omega_sq.copy(),
            omega=ws[W_OMEGA : W_OMEGA + 4].copy(),
            ctl_type=int(core.kind),
            attitude=attitude,
            motors_on=core.motors_on,
            sat=int(core.sat),
            force=core.force.copy(),
            ext_force=ws[W_FORCE : W_FORCE + 3].copy(),
            gust=ws[W_GUST : W_GUST + 3].copy(),
            wind_spd=float(wc[C_WIND_SPD]),
            wind_dir=float(wc[C_WIND_DIR]),
            battery=(b.voltage, b.current, b.consumed_mah, b.remaining, b.cells),
            mode=c.mode.value,
            armed=c.armed,
            landed=c.landed,
            nav_lost=c.nav_lost,
            sens=core.sens.copy(),
            est_status=core.estimator.est[E_FLAGS : E_MAG_RATIO + 1].copy(),
        )

    def _start(self) -> None:
        """Armed: a new queue and writer thread (which opens the file: no disk here)."""
        self._stop()
        v = self.vehicle
        self.error = ""
        self._said = None
        self._n = 0
        self._params = dict(v.params.values)
        self._queue = queue.SimpleQueue()
        first = self._snapshot()
        info = {
            "sys_name": "quadsim",
            "ver_hw": "SITL",
            "ver_sw": __version__,
            "sys_os_name": "Linux" if os.name == "posix" else os.name,
            "sys_uuid": f"quadsim-sys{v.sysid}",
            "time_ref_utc": 0,
            "quadsim_controller": v.core.controller_name,
            "quadsim_frames": "PX4 topics: local NED, body FRD; sim_*/quadsim_*: see docs/logs.md",
        }
        args = (self._queue, self._now_us(), v.unix_usec, info, dict(self._params))
        self._thread = threading.Thread(target=self._write, args=args, name=f"flightlog-sys{v.sysid}", daemon=True)
        self._thread.start()
        self._queue.put(first)
        now = self._now_us()
        for item in self._recent:
            if now - item[1] <= 1_000_000:
                self._queue.put(item)
        self._recent.clear()

    def _stop(self) -> None:
        """Disarmed: the writer writes what is queued and closes the file."""
        if self._queue is not None:
            self._queue.put(None)
        self._queue = None
        self._thread = None

    def _fail(self, why: str) -> None:
        if not self.error:
            self.error = why

    # ---- the writer thread ------------------------------------------------------------------
    def _write(self, q: queue.SimpleQueue, start_us: int, start_unix_us: int, info: dict, params: dict) -> None:
        """Open the flight's file, then serialise and write whatever arrives until None."""
        f = None
        try:
            f = self._open(start_unix_us)
            buf = bytearray(ulog.header(start_us))
            buf += b"".join(t.format() for t in self.topics.values())
            buf += b"".join(ulog.info(k, x) for k, x in info.items())
            buf += b"".join(ulog.parameter(k, x) for k, x in params.items() if isinstance(x, numbers.Real))
            buf += b"".join(t.subscribe() for t in self.topics.values())
            f.write(buf)  # the definitions at once: a file cut later is still readable
            self.written += len(buf)
            buf.clear()
            last = time.monotonic()
            while True:
                try:
                    item = q.get(timeout=FLUSH_S)
                except queue.Empty:
                    item = ()
                if item is None:
                    break
                if item:
                    buf += self._encode(item)
                if buf and (len(buf) >= BUFFER_BYTES or time.monotonic() - last >= FLUSH_S):
                    buf += ulog.sync()
                    f.write(buf)
                    self.written += len(buf)
                    buf.clear()
                    last = time.monotonic()
            if buf:
                f.write(buf)
                self.written += len(buf)
            os.fsync(f.fileno())
        except Exception as exc:  # OSError (ENOSPC, EIO, ...) or a bug: logging stops, the flight goes on
            self._fail(exc.strerror if isinstance(exc, OSError) and exc.strerror else f"{type(exc).__name__}: {exc}")
        finally:
            if f is not None:
                try:
                    f.close()
                except OSError as exc:
                    self._fail(exc.strerror or str(exc))
            if self.path is not None and f is not None and self.path == f.name:
                self.path = None

    def _open(self, unix_us: int):
        """The next file, ``log_NNNN_YYYY-MM-DD_HH-MM-SS.ulg`` (NNNN one above the highest there)."""
        stamp = time.strftime("%Y-%m-%d_%H-%M-%S", time.gmtime(unix_us / 1e6))
        with self._lock:
            os.makedirs(self.directory, exist_ok=True)
            numbers_ = [int(n[4:8]) for n in os.listdir(self.directory) if n.startswith("log_") and n[4:8].isdigit()]
            seq = max(numbers_, default=0) + 1
            while True:
                path = os.path.join(self.directory, f"log_{seq:04d}_{stamp}.ulg")
                try:
                    f = open(path, "xb", buffering=0)  # noqa: SIM115 (closed by the writer)
                    break
                except FileExistsError:
                    seq += 1
            self.path = path
        return f

    def _encode(self, item: tuple) -> bytes:
        """The ULog messages of one queued item."""
        if isinstance(item, Snapshot):
            return self._encode_state(item)
        kind = item[0]
        if kind == "gps":
            return self._encode_gps(*item[1:])
        if kind == "text":
            return ulog.logging(item[2], item[1], item[3])
        if kind == "params":
            return b"".join(ulog.parameter(k, x) for k, x in item[1].items() if isinstance(x, numbers.Real))
        if kind == "dropout":
            return ulog.dropout(item[1])
        return b""

    def _encode_state(self, s: Snapshot) -> bytes:
        """Every topic of one snapshot, in PX4's frames (NED, FRD) where the topic is PX4's."""
        # Plain Python floats from here: arithmetic on numpy scalars would cost several times more.
        s = Snapshot(*(x.tolist() if isinstance(x, np.ndarray) else x for x in s))
        T, t, home, ned = self.topics, s.t, self.vehicle.home, frames.enu_to_ned
        flags = int(s.est_status[0])
        valid = [bool(flags & f) for f in (F_POS_HORIZ_ABS, F_POS_VERT_ABS, F_VELOCITY_HORIZ, F_VELOCITY_VERT)]
        origin = (home.origin_lat, home.origin_lon, home.origin_alt)
        out = []
        for suffix, x, ok in (("", s.est, valid), ("_groundtruth", s.truth, (True,) * 4)):
            att = frames.attitude_to_ned(x[6], x[7], x[8])
            pos_vel = (*ned(*x[0:3]), *ned(*x[3:6]))
            out.append(T["vehicle_local_position" + suffix].data(t, *pos_vel, att[2], *ok, *origin))
            out.append(T["vehicle_attitude" + suffix].data(t, *frames.quaternion_ned(*att)))
        out.append(T["vehicle_angular_velocity"].data(t, *frames.rates_to_frd(*s.est[9:12])))
        lat, lon = home.to_global(float(s.est[0]), float(s.est[1]))
        out.append(T["vehicle_global_position"].data(t, lat, lon, home.local_z_to_amsl(float(s.est[2]))))
        r = s.ref
        pva = (*ned(*r[0:3]), *ned(*r[3:6]), *ned(*r[6:9]))
        out.append(T["trajectory_setpoint"].data(t, *pva, frames.yaw_enu_to_ned(r[9]), -r[10]))
        if s.aref is not None:
            a = s.aref
            thrust = a[A_THRUST] if a[A_THRUST] >= 0 else math.nan  # < 0: the height loop sets the thrust
            rpy = frames.attitude_to_ned(a[A_PHI], a[A_THETA], a[A_PSI])
            out.append(T["vehicle_attitude_setpoint"].data(t, *rpy, thrust))
        omega_max = self.vehicle.core.vehicle.omega_max
        out.append(T["actuator_motors"].data(t, *(math.sqrt(max(0.0, w2)) / omega_max for w2 in s.omega_sq)))
        ctl = (s.ctl_type, int(s.attitude), s.motors_on, s.sat & 0xFF)
        out.append(T["quadsim_control"].data(t, *ctl, *s.u, *s.omega_sq, *s.omega))
        out.append(T["vehicle_status"].data(t, NAV_STATE.get(s.mode, 0), 2 if s.armed else 1, s.nav_lost))
        out.append(T["vehicle_land_detected"].data(t, s.landed))
        out.append(T["battery_status"].data(t, *s.battery, True))
        gyro, acc, mag = s.sens[S_GYR : S_GYR + 3], s.sens[S_ACC : S_ACC + 3], s.sens[S_MAG : S_MAG + 3]
        out.append(T["sensor_combined"].data(t, *frames.rates_to_frd(*gyro), *frames.flu_to_frd(*acc)))
        out.append(T["sensor_baro"].data(t, s.sens[S_BARO_P], s.sens[S_BARO_TEMP] - 273.15))
        out.append(T["vehicle_magnetometer"].data(t, *(m / 100.0 for m in frames.flu_to_frd(*mag))))  # µT → gauss
        out.append(T["estimator_status"].data(t, flags & 0xFFFF, *s.est_status[1:5]))
        d = math.radians(s.wind_dir)  # the mean wind blows from wind_dir; plus the gust (ENU)
        wind = (-s.wind_spd * math.sin(d) + s.gust[0], -s.wind_spd * math.cos(d) + s.gust[1], s.gust[2])
        out.append(T["sim_wind"].data(t, *ned(*s.force), *ned(*s.ext_force), *ned(*wind)))
        return b"".join(out)

    def _encode_gps(self, t: int, g, unix_us: int) -> bytes:
        """vehicle_gps_position from the GPS part of the sensor frame (``g``: S_GPS_FIX .. S_GPS_SACC)."""
        home = self.vehicle.home

        g = g.tolist()

        def at(slot: int, n: int = 1):
            return g[slot - S_GPS_FIX] if n == 1 else g[slot - S_GPS_FIX : slot - S_GPS_FIX + n]

        pos = at(S_GPS_POS, 3)
        lat, lon = home.to_global(float(pos[0]), float(pos[1]))
        fix = (home.local_z_to_amsl(float(pos[2])), int(at(S_GPS_FIX)), int(at(S_GPS_NSATS)))
        quality = (at(S_GPS_EPH), at(S_GPS_EPV), at(S_GPS_HDOP), at(S_GPS_VDOP))
        vel = frames.enu_to_ned(*at(S_GPS_VEL, 3))
        return self.topics["vehicle_gps_position"].data(t, unix_us, lat, lon, *fix, *quality, *vel, at(S_GPS_SACC))


def attach(vehicle, option: str | None, params_file: str | None, per_sysid: bool) -> FlightLog | None:
    """Give ``vehicle`` its flight log from ``--log-dir``: ``none`` for no log; by default ``logs/``
    beside the parameter file; ``sys<N>`` below it when ``per_sysid`` (several vehicles, or the
    default per-system-id parameter file)."""
    if option is not None and option.lower() == "none":
        vehicle.flight_log = None
        return None
    folder = option or os.path.join(os.path.dirname(os.path.abspath(params_file or ".")), "logs")
    if per_sysid:
        folder = os.path.join(folder, f"sys{vehicle.sysid}")
    vehicle.flight_log = FlightLog(vehicle, folder)
    return vehicle.flight_log
