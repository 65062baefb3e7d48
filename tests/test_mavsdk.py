"""End to end with MAVSDK: the vehicle as a subprocess, driven the way a MAVSDK user drives PX4.

MAVSDK 4 (``pip install mavsdk`` >= 4) is the native binding: the MAVSDK C++ library is loaded
in-process through ctypes, there is no separate ``mavsdk_server`` process and no gRPC port, and
the entry point is ``Mavsdk(Configuration)`` + ``add_any_connection`` + ``first_autopilot``
instead of the 3.x ``System(port=...)`` + ``connect(system_address=...)``. The asyncio flavour
(``mavsdk.asyncio``) keeps the familiar plugin API (``telemetry.subscribe_position()`` is the
3.x ``telemetry.position()`` stream, the plain ``telemetry.position()`` is the latest value).

Each test starts one vehicle (sped up, so a flight takes seconds of wall time), connects one
MAVSDK instance to it over loopback UDP (``udpin://127.0.0.1:<port>``, the vehicle sending to
that port) and tears both down in ``finally``. Every wait is bounded by ``asyncio.wait_for``.
pytest-asyncio is not a dependency: each test runs its coroutine with ``asyncio.run``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

# The test extras install mavsdk>=4; a missing or older one is an error here, not a skip.
import mavsdk  # noqa: E402
import pytest

if int(mavsdk.__version__.split(".")[0]) < 4:  # the 3.x gRPC wrapper has another API (System(port=...))
    raise ImportError(f"these tests need MAVSDK 4 (mavsdk>=4, the test extras), found {mavsdk.__version__}")

from mavsdk import LogLevel, log_subscribe  # noqa: E402
from mavsdk.asyncio import Autopilot, ComponentType, Configuration, Mavsdk, Vehicle  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.mission import MissionAsync, MissionError, MissionItem, MissionPlan  # noqa: E402
from mavsdk.asyncio.plugins.offboard import OffboardAsync, OffboardError, OffboardResult, PositionNedYaw  # noqa: E402
from mavsdk.asyncio.plugins.param import ParamAsync, ParamError, ParamResult  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import FlightMode, LandedState, TelemetryAsync  # noqa: E402

from autopilot import params as PARAMS  # noqa: E402
from tests.vehicle_proc import VehicleProcess, free_udp_port  # noqa: E402

SPEEDUP = 5.0  # simulation speed-up of every vehicle here
CONNECT_TIMEOUT = 30.0  # s wall: first start of the vehicle includes numba's cache load
HOME_LAT, HOME_LON, HOME_ALT = 47.397742, 8.545594, 488.0  # the vehicle's default home
M_PER_DEG_LAT = 111_195.0  # m per degree of latitude (spherical earth, R = 6371 km)


def _m_per_deg_lon(lat_deg: float) -> float:
    return M_PER_DEG_LAT * math.cos(math.radians(lat_deg))


def _offset(lat: float, lon: float, north_m: float, east_m: float) -> tuple[float, float]:
    """The point ``north_m``, ``east_m`` from (lat, lon), degrees (small distances)."""
    return lat + north_m / M_PER_DEG_LAT, lon + east_m / _m_per_deg_lon(lat)


def _distance_m(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    dn = (lat2 - lat1) * M_PER_DEG_LAT
    de = (lon2 - lon1) * _m_per_deg_lon(lat1)
    return math.hypot(dn, de)


def _angle_diff(a: float, b: float) -> float:
    """|a - b| in degrees, wrapped to [0, 180]."""
    return abs((a - b + 180.0) % 360.0 - 180.0)


# ---- MAVSDK's own log: kept for the failure report instead of flooding stdout --------------
MAVSDK_LOG: list[str] = []


def _keep_log(level, message, file, line) -> bool:
    MAVSDK_LOG.append(f"[{level.name}] {message}")
    return level < LogLevel.WARN  # warnings and errors still go to MAVSDK's console output


log_subscribe(_keep_log)


# ---- processes ---------------------------------------------------------------------------
def _children() -> list[tuple[int, str]]:
    """(pid, command line) of this process's live child processes (Linux /proc)."""
    out = []
    me = os.getpid()
    if not Path("/proc/self/stat").exists():
        return out
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid != me or stat.rsplit(")", 1)[1].split()[0] == "Z":
                continue
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
        except (OSError, ValueError, IndexError):
            continue
        out.append((int(d.name), cmd))
    return out


def _mavsdk_server_processes() -> list[tuple[int, str]]:
    """Processes named mavsdk_server that belong to this test run (children of this process)."""
    return [(pid, cmd) for pid, cmd in _children() if "mavsdk_server" in cmd]


@dataclass
class Drone:
    """One vehicle and the MAVSDK plugins talking to it."""

    vehicle: VehicleProcess
    mavsdk: Mavsdk
    system: object
    telemetry: TelemetryAsync
    action: ActionAsync
    param: ParamAsync
    offboard: OffboardAsync
    mission: MissionAsync
    failures: list = field(default_factory=list)

    def expect(self, ok: bool, what: str) -> None:
        """A check that does not stop the flight: the test fails at its end if any did not hold.

        Used where a known vehicle problem would otherwise hide everything the test checks after it."""
        if not ok:
            self.failures.append(what)


def run(coro_fn, tmp_path: Path, timeout: float, speedup: float = SPEEDUP):
    """Start a vehicle, connect MAVSDK, run ``coro_fn(drone)`` within ``timeout`` s, tear down."""

    async def main():
        port = free_udp_port()
        veh = VehicleProcess(tmp_path, [port], speedup=speedup)
        sdk = drone = None
        ok = False
        log_from = len(MAVSDK_LOG)
        try:
            sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
            await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = await asyncio.wait_for(sdk.first_autopilot(timeout_s=CONNECT_TIMEOUT), CONNECT_TIMEOUT + 5)
            assert system is not None, f"MAVSDK found no autopilot within {CONNECT_TIMEOUT} s"
            drone = Drone(
                veh,
                sdk,
                system,
                TelemetryAsync(system),
                ActionAsync(system),
                ParamAsync(system),
                OffboardAsync(system),
                MissionAsync(system),
            )
            await wait_connected(system)
            await asyncio.wait_for(coro_fn(drone), timeout)
            assert not drone.failures, "checks that did not hold:\n  " + "\n  ".join(drone.failures)
            ok = True
        finally:
            try:
                if sdk is not None:
                    sdk.destroy()
            finally:
                code = veh.stop()
            if not ok:
                if drone is not None and drone.failures:
                    print("---- checks that did not hold before the failure ----")
                    print("\n".join(drone.failures))
                print("---- vehicle log (tail) ----")
                print(veh.log_path.read_text()[-6000:])
                print("---- MAVSDK log (tail) ----")
                print("\n".join(MAVSDK_LOG[log_from:][-80:]))
        log = veh.log_path.read_text()
        assert code == 0, f"the vehicle exited with {code}:\n{log[-4000:]}"
        assert "Traceback" not in log, log[-4000:]

    try:
        asyncio.run(main())
    finally:
        stray = _mavsdk_server_processes()
        for pid, _ in stray:  # none expected: MAVSDK 4 runs in this process
            with contextlib.suppress(OSError):
                os.kill(pid, 9)
    assert not stray, f"mavsdk_server processes left behind: {stray}"
    assert not [c for c in _children() if "-m autopilot" in c[1]], "a vehicle process is still running"


async def wait_connected(system, timeout: float = 10.0) -> None:
    """The MAVSDK 4 form of ``async for state in drone.core.connection_state(): if state.is_connected``."""

    async def _wait():
        async with contextlib.aclosing(system.is_connected_state()) as states:
            if await system.is_connected():
                return
            async for connected in states:
                if connected:
                    return

    await asyncio.wait_for(_wait(), timeout)


async def wait_until(stream, predicate, timeout: float, what: str):
    """The first value of the async generator ``stream`` for which ``predicate`` holds."""
    last = []

    async def _wait():
        async with contextlib.aclosing(stream) as values:
            async for v in values:
                last[:] = [v]
                if predicate(v):
                    return v
        raise AssertionError(f"{what}: stream ended")

    try:
        return await asyncio.wait_for(_wait(), timeout)
    except asyncio.TimeoutError:
        raise AssertionError(f"{what}: not within {timeout} s (last value: {last[0] if last else 'none'})") from None


async def wait_health(drone: Drone, timeout: float = 10.0):
    """As MAVSDK's examples do before arming: global position, home position and armable ok."""
    return await wait_until(
        drone.telemetry.subscribe_health(),
        lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable,
        timeout,
        "health: global position, home position and armable all ok",
    )


async def take_off(drone: Drone, altitude: float) -> None:
    await drone.action.set_takeoff_altitude(altitude)
    await wait_health(drone)
    await drone.action.arm()
    await drone.action.takeoff()
    await wait_until(
        drone.telemetry.subscribe_position(),
        lambda p: p.relative_altitude_m > altitude - 0.3,
        30,
        f"climb to {altitude} m",
    )


async def land_and_disarm(drone: Drone, timeout: float = 30.0) -> None:
    await drone.action.land()
    await wait_until(
        drone.telemetry.subscribe_landed_state(), lambda s: s == LandedState.ON_GROUND, timeout, "on the ground"
    )
    await wait_until(drone.telemetry.subscribe_armed(), lambda a: not a, 15, "auto-disarm after landing")


# ---- the tests ----------------------------------------------------------------------------
def test_connect_telemetry_params(tmp_path):
    """Connection, every telemetry topic a MAVSDK user starts with, and the param plugin."""
    speedup = SPEEDUP

    async def body(d: Drone):
        s = d.system
        assert await s.get_system_id() == 1
        assert await s.has_autopilot()
        assert await s.autopilot_type() == Autopilot.PX4
        assert await s.vehicle_type() == Vehicle.MULTICOPTER
        assert 1 in await s.component_ids()

        h = await wait_health(d)
        assert h.is_local_position_ok and h.is_gyrometer_calibration_ok and h.is_accelerometer_calibration_ok

        pos = await wait_until(d.telemetry.subscribe_position(), lambda p: p.latitude_deg != 0, 10, "position")
        assert _distance_m(pos.latitude_deg, pos.longitude_deg, HOME_LAT, HOME_LON) < 0.5
        assert abs(pos.absolute_altitude_m - HOME_ALT) < 0.5
        assert abs(pos.relative_altitude_m) < 0.2
        home = await wait_until(d.telemetry.subscribe_home(), lambda p: p.latitude_deg != 0, 10, "home position")
        assert _distance_m(home.latitude_deg, home.longitude_deg, HOME_LAT, HOME_LON) < 0.1
        assert abs(home.absolute_altitude_m - HOME_ALT) < 0.1
        pv = await wait_until(d.telemetry.subscribe_position_velocity_ned(), lambda v: True, 10, "local position")
        assert math.dist((pv.position.north_m, pv.position.east_m, pv.position.down_m), (0, 0, 0)) < 0.2

        att = await wait_until(d.telemetry.subscribe_attitude_euler(), lambda a: True, 10, "attitude")
        assert abs(att.roll_deg) < 2 and abs(att.pitch_deg) < 2
        hdg = await wait_until(d.telemetry.subscribe_heading(), lambda a: True, 10, "heading")
        assert 0 <= hdg.heading_deg < 360
        assert _angle_diff(hdg.heading_deg, att.yaw_deg) < 2  # GLOBAL_POSITION_INT.hdg agrees with ATTITUDE.yaw
        q = await wait_until(d.telemetry.subscribe_attitude_quaternion(), lambda a: True, 10, "quaternion")
        assert abs(q.w**2 + q.x**2 + q.y**2 + q.z**2 - 1) < 1e-3
        yaw_q = math.degrees(math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y**2 + q.z**2)))
        assert _angle_diff(yaw_q, att.yaw_deg) < 2

        bat = await wait_until(d.telemetry.subscribe_battery(), lambda b: b.voltage_v > 0, 10, "battery")
        assert 3 * 3.5 < bat.voltage_v < 3 * 4.25  # BAT_N_CELLS = 3
        assert 90 <= bat.remaining_percent <= 100  # MAVSDK 4 reports percent, not a fraction

        mode = await wait_until(d.telemetry.subscribe_flight_mode(), lambda m: True, 10, "flight mode")
        assert mode == FlightMode.HOLD  # the vehicle boots in Hold, as PX4
        assert await wait_until(d.telemetry.subscribe_armed(), lambda a: True, 10, "armed") is False
        landed = await wait_until(d.telemetry.subscribe_landed_state(), lambda s: True, 10, "landed state")
        assert landed == LandedState.ON_GROUND
        assert await wait_until(d.telemetry.subscribe_in_air(), lambda a: True, 10, "in air") is False
        origin = await d.telemetry.get_gps_global_origin()  # REQUEST_MESSAGE GPS_GLOBAL_ORIGIN
        assert _distance_m(origin.latitude_deg, origin.longitude_deg, HOME_LAT, HOME_LON) < 0.1
        assert abs(origin.altitude_m - HOME_ALT) < 0.01
        alt = await wait_until(d.telemetry.subscribe_altitude(), lambda a: True, 10, "ALTITUDE")
        assert abs(alt.altitude_amsl_m - HOME_ALT) < 0.2 and abs(alt.altitude_relative_m) < 0.2

        # Parameters: ints byte-wise (MAV_PARAM_TYPE_INT32), floats as floats.
        p = d.param
        assert await p.get_param_int("CTL_TYPE") == 2  # default LQI
        await p.set_param_int("CTL_TYPE", 1)
        assert await p.get_param_int("CTL_TYPE") == 1
        assert await p.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(2.5)
        await p.set_param_float("MIS_TAKEOFF_ALT", 3.75)
        assert await p.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(3.75)
        await p.set_param_float("SIM_WIND_E", -1.5)
        assert await p.get_param_float("SIM_WIND_E") == pytest.approx(-1.5)

        with pytest.raises(ParamError) as exc:
            await p.get_param_float("CTL_TYPE")  # an int parameter read as a float
        assert exc.value.result in (ParamResult.WRONG_TYPE, ParamResult.TYPE_MISMATCH)
        with pytest.raises(ParamError):
            await p.get_param_int("NO_SUCH_PARAM")
        with pytest.raises(ParamError):
            await p.set_param_int("CTL_TYPE", 7)  # out of range (0..2): refused, value unchanged
        assert await p.get_param_int("CTL_TYPE") == 1

        allp = await p.get_all_params()
        ints = {ip.name: ip.value for ip in allp.int_params}
        floats = {fp.name: fp.value for fp in allp.float_params}
        # Every parameter of the vehicle's table, with its type and (where not set above) its default.
        changed = {"CTL_TYPE": 1, "MIS_TAKEOFF_ALT": 3.75, "SIM_WIND_E": -1.5, "SIM_SPEEDUP": speedup}
        assert set(ints) == {q.name for q in PARAMS.TABLE if q.type == "int"}
        assert set(floats) == {q.name for q in PARAMS.TABLE if q.type == "float"}
        for q in PARAMS.TABLE:
            got = ints[q.name] if q.type == "int" else floats[q.name]
            assert got == pytest.approx(changed.get(q.name, q.default), rel=1e-6), q.name

    run(body, tmp_path, timeout=60, speedup=speedup)
    saved = json.loads((tmp_path / "params.json").read_text())  # the sets were persisted
    assert saved["CTL_TYPE"] == 1 and saved["MIS_TAKEOFF_ALT"] == pytest.approx(3.75)


def test_action_takeoff_goto_land(tmp_path):
    """Action plugin: takeoff altitude, arm, takeoff, Hold, go-to, land, auto-disarm."""

    async def body(d: Drone):
        await d.action.set_takeoff_altitude(4.0)
        assert await d.action.get_takeoff_altitude() == pytest.approx(4.0)
        assert await d.param.get_param_float("MIS_TAKEOFF_ALT") == pytest.approx(4.0)

        await wait_health(d)
        await d.action.arm()
        assert await wait_until(d.telemetry.subscribe_armed(), lambda a: a, 5, "armed")
        await d.action.takeoff()
        await wait_until(d.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.TAKEOFF, 5, "Takeoff mode")
        await wait_until(
            d.telemetry.subscribe_landed_state(),
            lambda s: s in (LandedState.TAKING_OFF, LandedState.IN_AIR),
            10,
            "taking off",
        )
        pos = await wait_until(
            d.telemetry.subscribe_position(), lambda p: p.relative_altitude_m > 3.8, 30, "climb to 4 m"
        )
        assert _distance_m(pos.latitude_deg, pos.longitude_deg, HOME_LAT, HOME_LON) < 0.5
        # As PX4, Hold when the takeoff is done; it holds 4 m (no overshoot, no sinking).
        await wait_until(d.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 15, "Hold after takeoff")
        await asyncio.sleep(0.5)
        pos = await d.telemetry.position()
        assert abs(pos.relative_altitude_m - 4.0) < 0.3
        assert await d.telemetry.in_air()
        assert await d.telemetry.landed_state() == LandedState.IN_AIR

        # Go-to (MAVSDK: COMMAND_INT MAV_CMD_DO_REPOSITION): 6 m north, 4 m east, 5 m above home, heading 45°.
        lat, lon = _offset(HOME_LAT, HOME_LON, 6.0, 4.0)
        await d.action.goto_location(lat, lon, HOME_ALT + 5.0, 45.0)
        await wait_until(
            d.telemetry.subscribe_position(),
            lambda p: (
                _distance_m(p.latitude_deg, p.longitude_deg, lat, lon) < 0.3 and abs(p.relative_altitude_m - 5.0) < 0.3
            ),
            40,
            "go-to 6 m N, 4 m E, 5 m up",
        )
        try:
            await wait_until(
                d.telemetry.subscribe_heading(), lambda h: _angle_diff(h.heading_deg, 45.0) < 5, 5, "go-to heading 45°"
            )
        except AssertionError as exc:
            d.expect(False, str(exc))
        assert (await d.telemetry.flight_mode()) == FlightMode.HOLD

        await d.action.land()
        await wait_until(d.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.LAND, 5, "Land mode")
        await wait_until(d.telemetry.subscribe_landed_state(), lambda s: s == LandedState.LANDING, 5, "landing")
        await wait_until(
            d.telemetry.subscribe_landed_state(), lambda s: s == LandedState.ON_GROUND, 40, "on the ground"
        )
        pos = await d.telemetry.position()
        assert abs(pos.relative_altitude_m) < 0.2
        assert _distance_m(pos.latitude_deg, pos.longitude_deg, lat, lon) < 0.5  # landed where it was
        await wait_until(d.telemetry.subscribe_armed(), lambda a: not a, 15, "auto-disarm after landing")
        assert not await d.telemetry.in_air()
        # The info plugin asks for FLIGHT_INFORMATION again after a disarm: one flight counted.
        from mavsdk.asyncio.plugins.info import InfoAsync

        info = InfoAsync(d.system)
        try:
            await wait_until(info.subscribe_flight_information(), lambda f: f.flight_uid == 1, 10, "flight number 1")
        finally:
            info.destroy()

    run(body, tmp_path, timeout=120)


def test_offboard_position_ned(tmp_path):
    """Offboard plugin, as MAVSDK's offboard_position_ned example: setpoint, start, fly, stop."""

    async def body(d: Drone):
        await wait_health(d)
        await d.action.arm()
        with pytest.raises(OffboardError) as exc:
            await d.offboard.start()  # no setpoint yet: MAVSDK itself refuses
        assert exc.value.result == OffboardResult.NO_SETPOINT_SET
        await d.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))
        await d.offboard.start()
        assert await d.offboard.is_active()
        await wait_until(d.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.OFFBOARD, 5, "Offboard mode")

        targets = [(0.0, 0.0, -3.0, 0.0), (5.0, 0.0, -3.0, 90.0), (5.0, -4.0, -4.0, 180.0)]
        for n, e, dn, yaw in targets:
            await d.offboard.set_position_ned(PositionNedYaw(n, e, dn, yaw))
            pv = await wait_until(
                d.telemetry.subscribe_position_velocity_ned(),
                lambda pv, n=n, e=e, dn=dn: (
                    math.dist((pv.position.north_m, pv.position.east_m, pv.position.down_m), (n, e, dn)) < 0.25
                    and math.hypot(pv.velocity.north_m_s, pv.velocity.east_m_s) < 0.3
                ),
                40,
                f"offboard to N {n} E {e} D {dn}",
            )
            assert abs(pv.position.down_m - dn) < 0.25
            await wait_until(
                d.telemetry.subscribe_heading(),
                lambda h, yaw=yaw: _angle_diff(h.heading_deg, yaw % 360) < 5,
                15,
                f"heading {yaw}°",
            )
            assert await d.telemetry.flight_mode() == FlightMode.OFFBOARD

        await d.offboard.stop()
        assert not await d.offboard.is_active()
        mode = await wait_until(
            d.telemetry.subscribe_flight_mode(), lambda m: m != FlightMode.OFFBOARD, 5, "leaves Offboard"
        )
        assert mode == FlightMode.HOLD  # MAVSDK's stop() switches PX4 to Hold
        await asyncio.sleep(1.0)  # 5 s simulated: it holds where it was
        pv = await d.telemetry.position_velocity_ned()
        assert math.dist((pv.position.north_m, pv.position.east_m, pv.position.down_m), (5.0, -4.0, -4.0)) < 0.3
        await land_and_disarm(d)

    run(body, tmp_path, timeout=120)


def _waypoints(legs) -> list:
    """MissionItems for (north m, east m, relative altitude m, speed m/s, yaw deg) about home."""
    items = []
    for n, e, alt, speed, yaw in legs:
        lat, lon = _offset(HOME_LAT, HOME_LON, n, e)
        items.append(
            MissionItem(
                latitude_deg=lat,
                longitude_deg=lon,
                relative_altitude_m=alt,
                speed_m_s=speed,
                is_fly_through=False,
                acceptance_radius_m=0.5,
                yaw_deg=yaw,
            )
        )
    return items


def _assert_same_mission(up: list, down: list) -> None:
    assert len(down) == len(up)
    for i, (a, b) in enumerate(zip(up, down, strict=True)):
        where = f"item {i}: uploaded {a}, downloaded {b}"
        assert b.latitude_deg == pytest.approx(a.latitude_deg, abs=2e-7), where
        assert b.longitude_deg == pytest.approx(a.longitude_deg, abs=2e-7), where
        assert b.relative_altitude_m == pytest.approx(a.relative_altitude_m, abs=1e-3), where
        assert b.speed_m_s == pytest.approx(a.speed_m_s, abs=1e-3), where
        assert b.is_fly_through == a.is_fly_through, where
        assert b.acceptance_radius_m == pytest.approx(a.acceptance_radius_m, abs=1e-3), where
        for f in ("yaw_deg", "loiter_time_s"):
            va, vb = getattr(a, f), getattr(b, f)
            assert (math.isnan(va) and math.isnan(vb)) or vb == pytest.approx(va, abs=1e-3), where


def test_mission_upload_fly_download(tmp_path):
    """Mission plugin: upload, download and compare, start from the ground, progress to the end, RTL."""
    legs = [(8.0, 0.0, 5.0, 4.0, float("nan")), (8.0, 8.0, 5.0, 4.0, 90.0), (0.0, 8.0, 6.0, 3.0, float("nan"))]
    items = _waypoints(legs)

    async def body(d: Drone):
        await d.mission.clear_mission()
        await d.mission.set_return_to_launch_after_mission(False)
        await d.mission.upload_mission(MissionPlan(items))
        down = await d.mission.download_mission()
        _assert_same_mission(items, down.mission_items)
        progress = await d.mission.mission_progress()
        assert (progress.current, progress.total) == (0, len(items))
        assert not await d.mission.is_mission_finished()

        await wait_health(d)
        await d.action.arm()
        await d.mission.start_mission()  # from the ground, as MAVSDK's mission example does: auto take-off
        await wait_until(d.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.MISSION, 5, "Mission mode")

        seen, at = [], {}

        async def watch():
            async with contextlib.aclosing(d.mission.subscribe_mission_progress()) as updates:
                async for pr in updates:
                    assert pr.total == len(items)
                    if not seen or seen[-1] != pr.current:
                        seen.append(pr.current)
                        at[pr.current] = (await d.telemetry.position(), await d.telemetry.heading())
                    if pr.current == pr.total:
                        return

        await asyncio.wait_for(watch(), 90)
        assert seen == sorted(seen), f"mission progress went backwards: {seen}"
        # When item i became current, item i-1 had been reached: the vehicle was at that waypoint.
        for i in range(1, len(items) + 1):
            assert i in at, f"mission progress skipped item {i}: {seen}"
            wp, (pos, hdg) = items[i - 1], at[i]
            assert _distance_m(pos.latitude_deg, pos.longitude_deg, wp.latitude_deg, wp.longitude_deg) < 1.0, i
            assert abs(pos.relative_altitude_m - wp.relative_altitude_m) < 0.5, i
            if not math.isnan(wp.yaw_deg):
                assert _angle_diff(hdg.heading_deg, wp.yaw_deg) < 10, (i, hdg)
        assert await d.mission.is_mission_finished()
        assert await d.telemetry.armed() and await d.telemetry.in_air()

        # Done: it holds at the last waypoint until told otherwise. Then Return: home, land, disarm.
        await d.action.return_to_launch()
        await wait_until(
            d.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.RETURN_TO_LAUNCH, 5, "Return mode"
        )
        await wait_until(
            d.telemetry.subscribe_landed_state(), lambda s: s == LandedState.LANDING, 40, "descent in Return"
        )
        pos = await d.telemetry.position()
        assert _distance_m(pos.latitude_deg, pos.longitude_deg, HOME_LAT, HOME_LON) < 0.5  # descends over home
        await wait_until(
            d.telemetry.subscribe_landed_state(), lambda s: s == LandedState.ON_GROUND, 40, "landed after Return"
        )
        pos = await d.telemetry.position()
        assert _distance_m(pos.latitude_deg, pos.longitude_deg, HOME_LAT, HOME_LON) < 0.5
        await wait_until(d.telemetry.subscribe_armed(), lambda a: not a, 15, "auto-disarm after Return")

    run(body, tmp_path, timeout=150)


def test_mission_loiter_time_and_rtl_after_mission(tmp_path):
    """Two MissionItem options MAVSDK turns into extra mission items: loiter_time_s (MAV_CMD_NAV_DELAY
    after the waypoint) and set_return_to_launch_after_mission (a MAV_CMD_NAV_RETURN_TO_LAUNCH at the end)."""

    async def body(d: Drone):
        # 1. loiter_time_s: the upload must be accepted and come back unchanged.
        with_loiter = _waypoints([(5.0, 0.0, 4.0, 3.0, float("nan")), (5.0, 5.0, 4.0, 3.0, float("nan"))])
        with_loiter[0].loiter_time_s = 2.0
        try:
            await d.mission.upload_mission(MissionPlan(with_loiter))
            _assert_same_mission(with_loiter, (await d.mission.download_mission()).mission_items)
        except MissionError as exc:
            d.expect(False, f"mission with loiter_time_s = 2 (MAV_CMD_NAV_DELAY) refused: {exc.result.name}")

        # 2. Return to launch after the mission: it flies the waypoints, comes home, lands, disarms.
        items = _waypoints([(6.0, 0.0, 4.0, 3.0, float("nan")), (6.0, 6.0, 4.0, 3.0, float("nan"))])
        await d.mission.set_return_to_launch_after_mission(True)
        await d.mission.upload_mission(MissionPlan(items))
        down = await d.mission.download_mission()
        _assert_same_mission(items, down.mission_items)
        assert await d.mission.get_return_to_launch_after_mission()

        await wait_health(d)
        await d.action.arm()
        await d.mission.start_mission()
        await wait_until(d.mission.subscribe_mission_progress(), lambda p: p.current == 1, 30, "first waypoint reached")
        await wait_until(
            d.telemetry.subscribe_position(),
            lambda p: _distance_m(p.latitude_deg, p.longitude_deg, items[1].latitude_deg, items[1].longitude_deg) < 1,
            30,
            "at the second waypoint",
        )
        pos = await wait_until(
            d.telemetry.subscribe_position(),
            lambda p: _distance_m(p.latitude_deg, p.longitude_deg, HOME_LAT, HOME_LON) < 0.5,
            30,
            "back over home",
        )
        assert pos.relative_altitude_m > 3.0  # it flew back, it did not land on the way
        try:  # the descent is reported as such (EXTENDED_SYS_STATE), as in Land and Return mode
            await wait_until(
                d.telemetry.subscribe_landed_state(), lambda s: s == LandedState.LANDING, 15, "landing at home"
            )
        except AssertionError as exc:
            d.expect(False, str(exc))
        await wait_until(
            d.telemetry.subscribe_landed_state(), lambda s: s == LandedState.ON_GROUND, 30, "landed at home"
        )
        await wait_until(d.telemetry.subscribe_armed(), lambda a: not a, 15, "auto-disarm after the mission")
        assert await d.mission.is_mission_finished()
        progress = await d.mission.mission_progress()
        assert progress.current == progress.total == len(items)

    run(body, tmp_path, timeout=150)


async def _vehicle_clock(d: Drone) -> list:
    """A one-element list kept at the vehicle's time (s), from HIGHRES_IMU's time stamps: waits
    in sim seconds hold however fast the busy machine runs the sped-up vehicle."""
    clock = [None]
    await d.telemetry.set_rate_imu(50.0)

    async def _tick():
        async with contextlib.aclosing(d.telemetry.subscribe_imu()) as imus:
            async for imu in imus:
                clock[0] = imu.timestamp_us / 1e6

    clock.append(asyncio.ensure_future(_tick()))
    while clock[0] is None:
        await asyncio.sleep(0.01)
    return clock


async def _sim_sleep(clock, seconds: float) -> None:
    end = clock[0] + seconds
    while clock[0] < end:
        await asyncio.sleep(0.01)


def test_offboard_velocity_body_attitude_and_manual_control(tmp_path):
    """MAVSDK's offboard_velocity_ned / _body / offboard_attitude / manual_control / highres_imu
    examples in one flight: each does what it intends."""
    from mavsdk.asyncio.plugins.manual_control import ManualControlAsync
    from mavsdk.asyncio.plugins.offboard import Attitude, VelocityBodyYawspeed, VelocityNedYaw

    async def body(d: Drone):
        clock = await _vehicle_clock(d)
        imu = await d.telemetry.imu()
        assert imu.acceleration_frd.down_m_s2 == pytest.approx(-9.81, abs=0.05)  # set_rate_imu is not DENIED
        await wait_health(d)
        await d.action.arm()
        await d.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
        await d.offboard.start()
        await d.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, -2.0, 0.0))
        await _sim_sleep(clock, 3.0)
        pv = await d.telemetry.position_velocity_ned()
        assert pv.velocity.down_m_s == pytest.approx(-2.0, abs=0.05)  # climbing at the 2 m/s asked
        await d.offboard.set_velocity_ned(VelocityNedYaw(0.0, 2.0, 0.0, 90.0))
        await _sim_sleep(clock, 4.0)
        pv = await d.telemetry.position_velocity_ned()
        assert pv.velocity.east_m_s == pytest.approx(2.0, abs=0.05) and abs(pv.velocity.down_m_s) < 0.05
        await d.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
        await _sim_sleep(clock, 4.0)
        pv = await d.telemetry.position_velocity_ned()
        assert math.hypot(pv.velocity.north_m_s, pv.velocity.east_m_s) < 0.05  # told to stop: stopped
        await d.offboard.set_velocity_body(VelocityBodyYawspeed(5.0, 0.0, 0.0, 30.0))
        await _sim_sleep(clock, 8.0)
        h0 = (await d.telemetry.heading()).heading_deg
        await _sim_sleep(clock, 2.0)
        h1 = (await d.telemetry.heading()).heading_deg
        pv = await d.telemetry.position_velocity_ned()
        assert math.hypot(pv.velocity.north_m_s, pv.velocity.east_m_s) == pytest.approx(5.0, abs=0.15)
        assert ((h1 - h0) % 360) == pytest.approx(60.0, abs=4.0)  # 30°/s clockwise
        await d.offboard.set_velocity_body(VelocityBodyYawspeed(0.0, 0.0, 0.0, 0.0))
        await _sim_sleep(clock, 6.0)

        # Attitude: roll right, then level, thrust around MPC_THR_HOVER.
        await d.offboard.set_attitude(Attitude(20.0, 0.0, 90.0, 0.6))
        await _sim_sleep(clock, 2.0)
        att = await d.telemetry.attitude_euler()
        assert att.roll_deg == pytest.approx(20.0, abs=1.5) and _angle_diff(att.yaw_deg, 90.0) < 3
        await d.offboard.set_attitude(Attitude(0.0, 0.0, 90.0, 0.6))
        await _sim_sleep(clock, 2.0)
        await d.offboard.stop()
        await wait_until(d.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 5, "Hold")

        # Manual control: sticks at 10 Hz (vehicle time), Position, then Altitude.
        mc = ManualControlAsync(d.system)
        sticks = [0.0, 0.0, 0.5, 0.0]

        async def feed():
            while True:
                await mc.set_manual_control_input(*sticks)
                await _sim_sleep(clock, 0.1)

        task = asyncio.ensure_future(feed())
        try:
            await _sim_sleep(clock, 0.5)
            await mc.start_position_control()
            await wait_until(d.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.POSCTL, 5, "Position")
            sticks[:] = [1.0, 0.0, 0.5, 0.0]
            await _sim_sleep(clock, 5.0)
            pv = await d.telemetry.position_velocity_ned()
            assert math.hypot(pv.velocity.north_m_s, pv.velocity.east_m_s) == pytest.approx(10.0, abs=0.3)
            sticks[:] = [0.0, 0.0, 0.5, 0.0]
            await _sim_sleep(clock, 8.0)
            pv = await d.telemetry.position_velocity_ned()
            assert math.hypot(pv.velocity.north_m_s, pv.velocity.east_m_s) < 0.05
            await mc.start_altitude_control()
            await wait_until(d.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.ALTCTL, 5, "Altitude")
            sticks[:] = [0.0, 1.0, 0.5, 0.0]  # full right: 35° of roll
            await _sim_sleep(clock, 1.5)
            assert (await d.telemetry.attitude_euler()).roll_deg == pytest.approx(35.0, abs=1.5)
            sticks[:] = [0.0, 0.0, 0.5, 0.0]
            await _sim_sleep(clock, 3.0)
        finally:
            task.cancel()
        await wait_until(d.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.RETURN_TO_LAUNCH, 5, "RC loss")
        clock[1].cancel()

    run(body, tmp_path, timeout=180)


def test_do_orbit_and_follow_me(tmp_path):
    """MAVSDK's do_orbit and follow_me examples, in one flight: Action.do_orbit (COMMAND_INT
    MAV_CMD_DO_ORBIT) flies round the centre facing it; FollowMe.set_config writes FLW_TGT_*,
    start() enters PX4's Follow Me, set_target_location() is followed from behind, stop() holds.
    At 2x: MAVSDK re-sends the target once a wall second, which must stay inside FLW_TGT_LOSS_T."""
    from mavsdk.asyncio.plugins.action import OrbitYawBehavior
    from mavsdk.asyncio.plugins.follow_me import Config, FollowMeAsync, TargetLocation

    async def body(d: Drone):
        clock = await _vehicle_clock(d)
        await take_off(d, 10.0)
        clat, clon = _offset(HOME_LAT, HOME_LON, 15.0, 0.0)
        await d.action.do_orbit(8.0, 2.0, OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER, clat, clon, HOME_ALT + 10.0)
        await _sim_sleep(clock, 20.0)
        dist, speed = [], []
        for _ in range(20):
            p, v = await d.telemetry.position(), await d.telemetry.velocity_ned()
            dist.append(_distance_m(p.latitude_deg, p.longitude_deg, clat, clon))
            speed.append(math.hypot(v.north_m_s, v.east_m_s))
            await _sim_sleep(clock, 0.5)
        assert max(abs(r - 8.0) for r in dist) < 0.4, dist
        assert all(abs(s - 2.0) < 0.3 for s in speed), speed
        p = await d.telemetry.position()
        bearing = math.degrees(
            math.atan2((clon - p.longitude_deg) * _m_per_deg_lon(clat), (clat - p.latitude_deg) * M_PER_DEG_LAT)
        )
        assert _angle_diff((await d.telemetry.heading()).heading_deg, bearing) < 10

        fm = FollowMeAsync(d.system)
        await fm.set_config(Config(8.0, 4.0, 0.1, Config.FollowAltitudeMode.CONSTANT, 8.0, 180.0))
        assert await d.param.get_param_float("FLW_TGT_DST") == pytest.approx(4.0)
        await fm.start()
        await wait_until(d.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.FOLLOW_ME, 5, "Follow Me")
        # a target 10 m west of home walking north at 1 m/s, its position given each sim second
        t0 = clock[0]
        north = 0.0
        while clock[0] - t0 < 30.0:
            north = clock[0] - t0
            lat, lon = _offset(HOME_LAT, HOME_LON, north, -10.0)
            await fm.set_target_location(TargetLocation(lat, lon, HOME_ALT, 0.0, 0.0, 0.0))
            await _sim_sleep(clock, 1.0)
        p = await d.telemetry.position()
        tlat, tlon = _offset(HOME_LAT, HOME_LON, north, -10.0)
        behind = _offset(tlat, tlon, -4.0, 0.0)
        assert _distance_m(p.latitude_deg, p.longitude_deg, *behind) < 1.5, (p, behind)
        assert abs(p.relative_altitude_m - 8.0) < 0.5
        await fm.stop()
        await wait_until(d.telemetry.subscribe_flight_mode(), lambda m: m == FlightMode.HOLD, 5, "Hold after stop")
        await land_and_disarm(d, timeout=60)

    run(body, tmp_path, timeout=240, speedup=2.0)
