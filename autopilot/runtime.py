"""The real-time vehicle: the fixed-step loop paced to real time × SIM_SPEEDUP, and its
command-line options.

The loop never waits on a socket while a step is due: it runs the steps that are due, then
polls every socket without blocking, sends the telemetry that is due, and sleeps in
``select`` until the next step (waking early when a packet arrives).
"""

from __future__ import annotations

import json
import logging
import os
import select
import signal
import time

import numpy as np

from sim_bridge.figures import WORLDS

from . import params as P
from .fleet import Fleet
from .geo import Home
from .mavlink.links import UdpLink, parse_hostport, profile_for_port
from .mavlink.server import MavlinkServer
from .vehicle import Vehicle

log = logging.getLogger("quadsim")

MAX_BATCH_WALL = 0.004  # s of stepping before the loop services the sockets again
MAX_BEHIND = 0.25  # s (wall) behind schedule after which the clock re-anchors (the loop could not keep up)
# s (wall) a rebooting vehicle is silent, as a PX4 SITL re-executing itself (0.4 s of shutdown
# delay, then start-up): no heartbeat, nothing answered; then it boots with time_boot_ms from 0.
REBOOT_SILENCE_S = 1.5
REBOOT_RETRY_S = 60.0  # s (wall) before a reboot that failed to build the vehicle is tried again


class LoopStats:
    """Lateness of each step against its wall-clock deadline, and how far the loop kept up.

    Memory stays bounded however long it runs and however many vehicles: a histogram of 10 µs
    bins (percentiles are exact to a bin) and, per window of 1000 steps of each vehicle (5 s
    of simulation time), its p99 and max. An early step (negative lateness) counts as 0.
    """

    BIN = 1e-5  # s
    NBINS = 100_000  # to 1 s; later steps go to the last bin (the max is kept exactly)

    def __init__(self, vehicles: int = 1) -> None:
        self.hist = np.zeros(self.NBINS + 1, dtype=np.int64)
        self.window = np.zeros(1000 * vehicles)
        self.in_window = 0
        self.windows: list[dict] = []
        self.n = 0
        self.max = 0.0
        self.slips = 0
        self.busy = 0.0
        self.t_wall0 = time.monotonic()
        self.sim0 = 0.0

    def add(self, lateness: float) -> None:
        self.window[self.in_window] = lateness
        self.in_window += 1
        if self.in_window == len(self.window):
            self._close_window()

    def _close_window(self) -> None:
        late = np.maximum(self.window, 0.0)
        self.windows.append(
            {
                "t0_s": self.sim0 + len(self.windows) * 5.0,
                "p99_ms": float(np.percentile(late, 99)) * 1e3,
                "max_ms": float(late.max()) * 1e3,
            }
        )
        self.hist += self._bins(late)
        self.n += len(late)
        self.max = max(self.max, float(late.max()))
        self.in_window = 0

    def _bins(self, late: np.ndarray) -> np.ndarray:
        idx = np.minimum((late / self.BIN).astype(np.int64), self.NBINS)
        return np.bincount(idx, minlength=self.NBINS + 1)

    def summary(self, sim_t: float, histogram: bool = False) -> dict:
        """Figures so far (the steps of the window still open included); changes nothing.
        ``histogram``: also the lateness histogram (``[[bin, count], ...]``), for merging."""
        part = np.maximum(self.window[: self.in_window], 0.0)
        hist = self.hist + self._bins(part)
        top = max(self.max, float(part.max()) if len(part) else 0.0)
        wall = time.monotonic() - self.t_wall0
        out = {
            "steps": int(hist.sum()),
            "wall_s": wall,
            "sim_s": sim_t - self.sim0,
            "achieved_speedup": (sim_t - self.sim0) / wall if wall > 0 else None,
            "lateness_ms": _percentiles(hist, top),
            "slips": self.slips,
            "busy_fraction": self.busy / wall if wall > 0 else None,
            # Per 1000 steps of each vehicle (5 s of simulation time): when did the loop run late?
            "windows": list(self.windows),
        }
        if histogram:
            nz = np.flatnonzero(hist)
            out["histogram"] = [[int(k), int(hist[k])] for k in nz]
        return out


def _percentiles(hist: np.ndarray, top: float) -> dict:
    """p50/p90/p99/max (ms) of a lateness histogram of LoopStats.BIN bins (upper bin edges)."""
    n = int(hist.sum())
    cum = np.cumsum(hist)

    def pct(q: float) -> float | None:
        if n == 0:
            return None
        k = int(np.searchsorted(cum, np.ceil(q / 100.0 * n)))
        return min((k + 1) * LoopStats.BIN, top) * 1e3

    return {"p50": pct(50), "p90": pct(90), "p99": pct(99), "max": top * 1e3 if n else None}


def merge_stats(parts: list[dict]) -> dict:
    """One summary for the vehicles of several worker processes (``--workers``): lateness over
    every step of every vehicle; the slowest worker's speed; each worker's figures kept."""
    hist = np.zeros(LoopStats.NBINS + 1, dtype=np.int64)
    for p in parts:
        for k, c in p.get("histogram", []):
            hist[k] += c
    top = max((p["lateness_ms"]["max"] or 0.0) for p in parts) / 1e3
    speeds = [p["achieved_speedup"] for p in parts if p["achieved_speedup"] is not None]
    busy = [p["busy_fraction"] for p in parts if p["busy_fraction"] is not None]
    return {
        "steps": int(hist.sum()),
        "wall_s": max(p["wall_s"] for p in parts),
        "sim_s": min(p["sim_s"] for p in parts),
        "achieved_speedup": min(speeds) if speeds else None,
        "lateness_ms": _percentiles(hist, top),
        "slips": sum(p["slips"] for p in parts),
        "busy_fraction": max(busy) if busy else None,
        "windows": parts[0]["windows"],
        "workers": [{k: v for k, v in p.items() if k not in ("histogram", "windows")} for p in parts],
    }


class Pacer:
    """One vehicle's clock: steps are due at wall0 + (t − sim0) / speed-up."""

    def __init__(self, vehicle: Vehicle, server: MavlinkServer) -> None:
        self.vehicle = vehicle
        self.server = server
        vehicle.on_speedup = self._speedup_changed
        self.anchor()

    def anchor(self, now: float | None = None) -> None:
        self.wall0 = time.monotonic() if now is None else now
        self.sim0 = self.vehicle.core.t
        self.speedup = self.vehicle.speedup

    def _speedup_changed(self, value: float) -> None:
        self.anchor()
        self.server.retune(value)

    def deadline(self, sim_t: float) -> float:
        return self.wall0 + (sim_t - self.sim0) / self.speedup


class Power:
    """Reboot and shutdown of vehicle ``index`` of a :class:`Runtime`, for its MAVLink server
    (``MavlinkServer.power``, MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN): asked whether it may, then
    told to after the ACK went out; the runtime does it between two passes of its loop."""

    def __init__(self, runtime: Runtime, index: int) -> None:
        self.runtime, self.index = runtime, index

    def refusal(self, kind: str) -> str:
        """'' if ``kind`` ('reboot' or 'shutdown') can be done, else why not."""
        rt = self.runtime
        if kind == "reboot":
            return "" if rt.rebuild is not None else "this runtime cannot rebuild its vehicles"
        if rt.alone:
            return ""
        return f"{len(rt.pacers)} vehicles share this process (stop the process instead)"

    def request(self, kind: str) -> None:
        self.runtime.requests.append((self.index, kind))


def close_vehicle(vehicle: Vehicle) -> None:
    """A vehicle that stops (the process ends, or it reboots): its parameters on disk now (a pending
    debounced save included), the writer thread stopped, its flight log written out and closed."""
    vehicle.params.flush(force=True)
    vehicle.params.close()
    if vehicle.flight_log is not None:
        vehicle.flight_log.close()


class Runtime:
    """The loop for one vehicle, or several in one process (``--count``), each on its own clock.

    Each pass steps every vehicle that is due in one batched call (:class:`autopilot.fleet.Fleet`,
    one compiled call for all of them), repeated while steps are due (for at most
    MAX_BATCH_WALL), then serves every vehicle's MAVLink, then sleeps in ``select`` until the
    next step is due or a packet arrives. Vehicles with the same speed-up share one schedule,
    so they are due together.

    A reboot (:meth:`reboot`, asked over MAVLink) replaces one vehicle by ``rebuild(index)`` (a
    fresh one from the same options and parameter file) after REBOOT_SILENCE_S of silence; its
    links stay, the other vehicles fly on. ``alone``: this process runs the only vehicle, so a
    shutdown may end it.
    """

    WARN_AFTER = 10.0  # s (wall) of running after which the loop says once if it is not keeping up

    def __init__(
        self, vehicle: Vehicle, server: MavlinkServer, more=(), coalesce: bool = False, rebuild=None, alone=False
    ) -> None:
        self.pacers = [Pacer(vehicle, server)] + [Pacer(v, s) for v, s in more]
        self.rebuild, self.alone = rebuild, alone
        self.requests: list[tuple[int, str]] = []  # (vehicle index, 'reboot' or 'shutdown') asked for
        self.off: dict[int, float] = {}  # rebooting vehicles: index → wall time it boots again
        self.reboots = 0
        for i, p in enumerate(self.pacers):
            p.server.power = Power(self, i)
        self.vehicle, self.server = vehicle, server
        self.fleet = Fleet([p.vehicle for p in self.pacers])
        for p in self.pacers:
            for link in p.server.links:
                link.coalesce = coalesce  # --coalesce: each pass's frames leave together (_serve flushes)
        self.stop = False
        self.stats = LoopStats(len(self.pacers))
        self.warned = False

    def deadline(self, sim_t: float) -> float:
        return self.pacers[0].deadline(sim_t)

    def run(self, duration: float | None = None) -> None:
        dt = self.vehicle.core.dt
        socks = [link.sock for p in self.pacers for link in p.server.links]
        now = time.monotonic()
        for p in self.pacers:  # one schedule for all: due together, stepped together
            p.anchor(now)
        self.stats.sim0 = self.vehicle.core.t
        self.stats.t_wall0 = now
        t_end = None if duration is None else self.vehicle.core.t + duration
        owner = {link.sock: i for i, p in enumerate(self.pacers) for link in p.server.links}
        readable = set(range(len(self.pacers)))  # the first pass looks at every socket
        busy_since = time.monotonic()
        while not self.stop:
            stepped = self._step_due(dt)
            self._serve(stepped, readable)
            if self.requests or self.off:
                self._power()
                if self.stop:
                    break
            if t_end is not None and self.vehicle.core.t >= t_end:
                break
            now = time.monotonic()
            self.stats.busy += now - busy_since
            due = [p.deadline(p.vehicle.core.t + dt) for i, p in enumerate(self.pacers) if i not in self.off]
            wait = min(due + list(self.off.values())) - now  # a rebooting vehicle wakes the loop to boot
            try:  # until the next step is due (or not at all if it is): which vehicles have packets?
                ready = select.select(socks, [], [], max(wait, 0.0))[0]
            except InterruptedError:
                ready = socks
            readable = {owner[sk] for sk in ready}
            busy_since = time.monotonic()
            wall = busy_since - self.stats.t_wall0
            load = self.stats.busy / wall if wall > 0 else 0.0
            for p in self.pacers:
                p.vehicle.loop_load = load
            if not self.warned and wall > self.WARN_AFTER:
                self._say_if_behind()

    def _step_due(self, dt: float) -> list[bool]:
        """Step every vehicle that is due, together, until none is (or MAX_BATCH_WALL passed)."""
        pacers = self.pacers
        stepped = [False] * len(pacers)
        now = time.monotonic()
        batch_end = now + MAX_BATCH_WALL
        while True:
            due, deadlines = [], []
            slipped = False
            for i, p in enumerate(pacers):
                if i in self.off:
                    continue
                d = p.deadline(p.vehicle.core.t + dt)
                if now >= d:
                    if now - d > MAX_BEHIND:
                        slipped = True
                    due.append(i)
                    deadlines.append(d)
            if not due:
                break
            if slipped:  # behind by more than MAX_BEHIND: every clock re-anchors, at one instant
                self.stats.slips += 1
                for p in pacers:
                    p.anchor(now)
                deadlines = [pacers[i].deadline(pacers[i].vehicle.core.t + dt) for i in due]
            started = self.fleet.step(due)
            for i, t0, d in zip(due, started, deadlines, strict=True):
                self.stats.add(t0 - d)
                stepped[i] = True
            now = time.monotonic()
            if now > batch_end:
                break
        return stepped

    def _serve(self, stepped: list[bool], readable: set[int]) -> None:
        """Every vehicle's MAVLink: telemetry that is due, what has arrived (only vehicles whose
        sockets ``select`` found readable are read), pending transfers."""
        for i, (p, s) in enumerate(zip(self.pacers, stepped, strict=True)):
            server = p.server
            if i in self.off:  # rebooting: what arrives is lost, nothing is sent
                if i in readable:
                    _discard(server.links)
                continue
            try:
                if s:
                    server.send_due()
                if i in readable:
                    server.poll()
                server.pump()
            except Exception as exc:  # the loop outlives any one packet or stream
                server.errors += 1
                log.exception("MAVLink service error: %s", exc)
            finally:
                server.flush()

    # ---- reboot and shutdown (MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, through Power) -------------------
    def _power(self) -> None:
        """Carry out the reboots and shutdowns asked for (their ACKs have gone out), and boot the
        vehicles whose silence is over."""
        requests, self.requests = self.requests, []
        now = time.monotonic()
        for i, kind in requests:
            if kind == "shutdown":
                log.info("sysid %d: shutdown asked over MAVLink: stopping", self.pacers[i].vehicle.sysid)
                self.stop = True
            elif i not in self.off:
                self.reboot(i, now)
        for i, at in list(self.off.items()):
            if now >= at:
                self._boot(i)

    def reboot(self, i: int, now: float | None = None) -> None:
        """Reboot vehicle ``i``: it stops now (parameters on disk, flight log closed) and stays
        silent for REBOOT_SILENCE_S; then :meth:`_boot` builds it afresh."""
        p = self.pacers[i]
        log.info("sysid %d: rebooting (silent for %.1f s)", p.vehicle.sysid, REBOOT_SILENCE_S)
        close_vehicle(p.vehicle)
        self.off[i] = (time.monotonic() if now is None else now) + REBOOT_SILENCE_S

    def _boot(self, i: int) -> None:
        """Vehicle ``i`` comes back: a new one from ``rebuild`` (parameters from the file, on the
        ground at the configured home, time 0), served on the same links, stepped in the same
        batch, due with the vehicles already running."""
        p = self.pacers[i]
        old = p.vehicle
        try:
            new = self.rebuild(i)
        except Exception:  # a vehicle that cannot boot stays silent; the others fly on
            log.exception("sysid %d: reboot failed; trying again in %g s", old.sysid, REBOOT_RETRY_S)
            self.off[i] = time.monotonic() + REBOOT_RETRY_S
            return
        p.vehicle = new
        new.on_speedup = p._speedup_changed
        p.server.rebind(new)
        self.fleet.vehicles[i] = new
        self.fleet.bind(i)
        if i == 0:
            self.vehicle = new
            self.stats.sim0 -= old.core.t  # the loop's figures count simulation time across reboots
        del self.off[i]
        now = time.monotonic()
        running = [q for j, q in enumerate(self.pacers) if j != i and j not in self.off]
        if running and running[0].speedup == new.speedup:  # on the others' schedule: stepped with them
            q = running[0]
            p.wall0, p.sim0, p.speedup = q.deadline(q.vehicle.core.t), new.core.t, new.speedup
        else:
            p.anchor(now)
        new.boot_unix = time.time()
        self.reboots += 1
        if "not used" in new.params.load_message:
            p.server.statustext("warning", new.params.load_message[:150])
        log.info("sysid %d: booted (%s)", new.sysid, new.params.load_message)

    def close(self) -> None:
        """The process stops: every vehicle closed (a rebooting one already is), sockets closed."""
        for i, p in enumerate(self.pacers):
            if i not in self.off:
                close_vehicle(p.vehicle)
            for link in p.server.links:
                link.close()

    def _say_if_behind(self) -> None:
        """Once, after WARN_AFTER s: say if this many vehicles do not keep real time here."""
        self.warned = True
        s = self.stats.summary(self.vehicle.core.t)
        p99 = s["lateness_ms"]["p99"]
        speed = s["achieved_speedup"] or 0.0
        target = self.vehicle.speedup
        if s["slips"] == 0 and speed >= 0.97 * target:  # kept up (a late step now and then is not falling behind)
            return
        text = (
            f"{len(self.pacers)} vehicle(s) do not keep real time here: step lateness p99 {p99:.1f} ms, "
            f"{s['slips']} slip(s), {speed:.2f}x of {target:g}x"
        )
        log.warning("%s; run fewer vehicles or a lower SIM_SPEEDUP", text)
        for p in self.pacers:
            p.server.statustext("warning", text[:150])


def _discard(links, most: int = 1024) -> None:
    """Read and drop what has arrived on ``links`` (a rebooting vehicle hears nothing)."""
    for link in links:
        for _ in range(most):
            try:
                link.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                continue


def build_links(args, sysid: int, index: int = 0) -> list[UdpLink]:
    """The links of vehicle ``index`` of this process (PX4's convention: GCS port 14550 for all,
    API port 14540 + instance)."""
    links = []
    outs = args.out or []
    if not outs:
        base = 14540 + (args.instance or 0) + index
        outs = ["127.0.0.1:14550", f"127.0.0.1:{base}"]
    for text in outs:
        host, port = parse_hostport(text, "--out")
        links.append(UdpLink(f"out {host}:{port}", profile_for_port(port), sysid, 1, target=(host, port)))
    for text in args.listen or []:
        host, port = parse_hostport(text if ":" in text else f"0.0.0.0:{text}", "--listen")
        port += index  # one port per vehicle
        links.append(UdpLink(f"listen {host}:{port}", profile_for_port(port), sysid, 1, bind=(host, port)))
    return links


def default_params_path(sysid: int) -> str:
    base = os.environ.get("XDG_STATE_HOME") or os.path.expanduser("~/.local/state")
    return os.path.join(base, "quadsim", f"params-sys{sysid}.json")


def params_path(args, sysid: int, count: int) -> str:
    if not args.params:
        return default_params_path(sysid)
    if count == 1:
        return args.params
    stem, ext = os.path.splitext(args.params)
    return f"{stem}-sys{sysid}{ext or '.json'}"


def build_vehicle(args, sysid: int, count: int, home: Home, warm_up: bool = True) -> Vehicle:
    """One vehicle from the options: its parameters loaded from its file (``load_message`` says
    how), on the ground at the configured home, its flight log attached. Also what a reboot
    builds (``warm_up`` False: this process has its kernels compiled already)."""
    store = P.ParamStore(params_path(args, sysid, count))
    msg = store.load()
    (log.warning if "not used" in msg else log.info)(msg)
    if args.speedup is not None:
        store.set("SIM_SPEEDUP", args.speedup)
    try:
        vehicle = Vehicle(store, Home(home.lat, home.lon, home.alt), sysid)
    except ValueError as exc:  # the loaded values are in range but give a failing design
        msg = store.reject(str(exc))
        log.warning(msg)
        vehicle = Vehicle(store, Home(home.lat, home.lon, home.alt), sysid)
    if args.world is not None:  # as a PARAM_SET of SIM_WORLD: the world's figures and EKF_TYPE
        why = vehicle.set_param("SIM_WORLD", WORLDS.index(args.world))
        if why:
            raise SystemExit(f"--world {args.world}: {why}")
    if warm_up:
        vehicle.core.warm_up()
    from .flightlog import attach  # the onboard ULog, one file per flight (autopilot.flightlog)

    attach(vehicle, getattr(args, "log_dir", None), store.path, per_sysid=count > 1 or not args.params)
    return vehicle


def make_vehicle(args, sysid: int, index: int, count: int, home: Home):
    """One vehicle with its own parameters and links."""
    vehicle = build_vehicle(args, sysid, count, home)
    store, msg = vehicle.params, vehicle.params.load_message
    links = build_links(args, sysid, index)
    server = MavlinkServer(vehicle, links)
    if args.signing_key:
        from .mavlink.signing import read_key_file

        server.set_signing_key(read_key_file(args.signing_key))
        log.info("MAVLink 2 signing on (key from %s)", args.signing_key)
    for link in links:
        log.info("sysid %d: link %s (%s profile) on local port %d", sysid, link.name, link.profile, link.local_port)
    log.info(
        "vehicle sysid %d, controller %s, world %s, estimator %s, speed-up %g, parameters %s",
        sysid,
        vehicle.core.controller_name,
        WORLDS[int(vehicle.params["SIM_WORLD"])],
        "EKF" if int(vehicle.params["EKF_TYPE"]) else "truth",
        vehicle.speedup,
        store.path,
    )
    if "not used" in msg:
        server.statustext("warning", msg[:150])
    return vehicle, server


WORKER_SHARE = 25  # vehicles per worker process with --workers auto (one core keeps ~25 in real time)


def worker_plan(args, count: int) -> tuple[int, int]:
    """(number of worker processes, which one this is). ``--workers auto``: one per
    WORKER_SHARE vehicles, at most one per core; the first worker is the process started."""
    if getattr(args, "worker", None):
        j, n = (int(x) for x in args.worker.split("/"))
        return n, j
    want = getattr(args, "workers", "auto") or "auto"
    if want == "auto":
        n = min(os.cpu_count() or 1, -(-count // WORKER_SHARE))
    else:
        try:
            n = int(want)
        except ValueError:
            raise ValueError(f"--workers {want!r}: a number or 'auto'") from None
        if not 1 <= n <= count:
            raise ValueError(f"--workers {n}: must be 1..--count ({count})")
    return max(1, n), 0


def spawn_workers(args, n: int) -> list:
    """Start workers 2..n as processes of their own (the same command with ``--worker j/n``);
    each flies its share of the vehicles on its own links and clock."""
    import subprocess
    import sys

    procs = []
    for j in range(1, n):
        cmd = [sys.executable, "-m", "autopilot", *args.argv, "--worker", f"{j}/{n}"]
        if args.stats:
            cmd += ["--stats", f"{args.stats}.worker{j}"]
        procs.append(subprocess.Popen(cmd, preexec_fn=_die_with_parent))
    return procs


def _die_with_parent() -> None:
    """In a worker: SIGTERM when the first process dies, even by kill -9 (Linux prctl)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def stop_workers(procs: list) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    for p in procs:
        try:
            p.wait(60)
        except Exception:
            p.kill()
            p.wait(10)


def _read_json(path: str) -> dict | None:
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, ValueError) as exc:
        log.warning("worker statistics %s not read: %s", path, exc)
        return None


def run_vehicle(args) -> int:
    logging.basicConfig(
        level=getattr(logging, args.log_level.upper(), logging.INFO),
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
    )
    count = args.count
    if not 1 <= count <= 250:
        raise ValueError(f"--count {count}: must be 1..250")
    sysid0 = args.sysid if args.sysid is not None else 1 + (args.instance or 0)
    if not (1 <= sysid0 and sysid0 + count - 1 <= 255):
        raise ValueError(f"--sysid {sysid0} with --count {count}: system ids must stay within 1..255")
    home = Home.parse(args.home) if args.home else Home()
    n_workers, worker = worker_plan(args, count)
    lo, hi = worker * count // n_workers, (worker + 1) * count // n_workers
    children = spawn_workers(args, n_workers) if worker == 0 else []
    pairs = [make_vehicle(args, sysid0 + i, i, count, home) for i in range(lo, hi)]

    def rebuild(i: int) -> Vehicle:  # vehicle i of this process, rebooted: as started, parameters from its file
        return build_vehicle(args, sysid0 + lo + i, count, home, warm_up=False)

    coalesce = bool(getattr(args, "coalesce", False))
    runtime = Runtime(*pairs[0], more=pairs[1:], coalesce=coalesce, rebuild=rebuild, alone=count == 1)

    def _stop(signum, frame):
        runtime.stop = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    if worker == 0:
        log.info("%d vehicle(s), home %.6f,%.6f,%.1f", count, home.lat, home.lon, home.alt)
    if n_workers > 1:
        log.info("worker %d of %d: system ids %d..%d", worker + 1, n_workers, sysid0 + lo, sysid0 + hi - 1)
    try:
        runtime.run(duration=args.duration)
    finally:
        # The vehicles flying now (a rebooted one is not the one started): parameters on disk now (a
        # pending debounced save included), writers stopped, flight logs written out; sockets closed.
        runtime.close()
        first = runtime.vehicle
        stop_workers(children)
        if args.stats:
            solver = {str(k): c.solve_time_percentiles() for k, c in first.core.controllers.items()
                      if hasattr(c, "solve_time_percentiles")}  # fmt: skip
            out = {**runtime.stats.summary(first.core.t, histogram=n_workers > 1), "vehicles": hi - lo}
            if worker == 0 and n_workers > 1:
                parts = [_read_json(f"{args.stats}.worker{j}") for j in range(1, n_workers)]
                out = merge_stats([out] + [q for q in parts if q is not None])
                out["vehicles"] = count
            with open(args.stats, "w", encoding="utf-8") as f:
                json.dump({**out, "solvers": solver}, f, indent=1)
        log.info("stopped at t = %.2f s; parameters saved", first.core.t)
    return 0
