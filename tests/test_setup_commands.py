"""QGroundControl's Vehicle Setup commands against the real vehicle (a subprocess on loopback):
MAV_CMD_DO_MOTOR_TEST spins one rotor, disarmed, for a set time (seen in SERVO_OUTPUT_RAW and
in the world's rotor speed, ESC_STATUS), and MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN restarts one
vehicle's flight stack on the same sockets (parameters from the file, on the ground at home,
time_boot_ms from 0), or ends the process.

Every time compared is the vehicle's own (simulation) time; wall time only bounds the waits.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import time

import pytest

from tests.mav_helpers import NAN, M, wait
from tests.test_vehicle_pymavlink import upload_mission, wp
from tests.vehicle_proc import Gcs, VehicleProcess, free_udp_port

HOME_LAT_E7, HOME_LON_E7 = 473977420, 85455940  # the vehicle's default home
PWM_OFF = 900  # a disarmed output (PX4's simulator)
OMEGA_MAX = 320.0  # rad/s, the paper's rotor limit
PX4_HOLD = 0x3040000


def _rpm(share: float) -> float:
    """The rotor speed (rpm) of ``share`` of full thrust (thrust ∝ Ω²)."""
    return math.sqrt(share) * OMEGA_MAX * 60.0 / (2.0 * math.pi)


def ask(m, cmd, p=(), sysid=1, timeout=5.0):
    """COMMAND_LONG to ``sysid`` → (COMMAND_ACK or None, [STATUSTEXT texts said until it came]): the
    vehicle says why it refuses before it acknowledges, so both are read in one loop (a long text
    comes in 50-character chunks of one ``id``: joined here)."""
    p = list(p) + [0.0] * (7 - len(p))
    m.mav.command_long_send(sysid, 1, cmd, 0, *p)
    texts: dict = {}
    ack = None
    end = time.monotonic() + timeout
    while ack is None and time.monotonic() < end:
        msg = m.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.5)
        if msg is None or msg.get_srcSystem() != sysid:
            continue
        if msg.get_type() == "STATUSTEXT":
            key = msg.id or f"single{len(texts)}"
            texts.setdefault(key, {})[msg.chunk_seq] = msg.text
        elif msg.command == cmd:
            ack = msg
    return ack, ["".join(parts[k] for k in sorted(parts)) for parts in texts.values()]


def motor_test(m, motor, percent, timeout_s, throttle_type=0, count=0.0):
    """QGroundControl's motor test command (Vehicle::motorTest: order MOTOR_TEST_ORDER_BOARD)."""
    return ask(m, M.MAV_CMD_DO_MOTOR_TEST, [motor, throttle_type, percent, timeout_s, count, 2])


def record(m, span, wall_limit=30.0):
    """SERVO_OUTPUT_RAW, ESC_STATUS and the state for ``span`` s of the vehicle's time:
    ([(t, [pwm x4])], [(t, [rpm x4])], armed seen, largest |z| seen, landed states seen)."""
    servo, esc, armed, z, landed = [], [], False, 0.0, set()
    t0 = None
    end = time.monotonic() + wall_limit
    types = ["SERVO_OUTPUT_RAW", "ESC_STATUS", "HEARTBEAT", "LOCAL_POSITION_NED", "EXTENDED_SYS_STATE"]
    while time.monotonic() < end:
        msg = m.recv_match(type=types, blocking=True, timeout=0.5)
        if msg is None:
            continue
        kind = msg.get_type()
        if kind == "SERVO_OUTPUT_RAW":
            t = msg.time_usec / 1e6
            t0 = t if t0 is None else t0
            servo.append((t, [msg.servo1_raw, msg.servo2_raw, msg.servo3_raw, msg.servo4_raw]))
            if t - t0 >= span:
                break
        elif kind == "ESC_STATUS":
            esc.append((msg.time_usec / 1e6, list(msg.rpm)))
        elif kind == "HEARTBEAT":
            armed |= bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        elif kind == "LOCAL_POSITION_NED":
            z = max(z, abs(msg.z))
        else:
            landed.add(msg.landed_state)
    return servo, esc, armed, z, landed


def on_span(samples, index, value, tol=0):
    """(first, last) time of the samples whose entry ``index`` is ``value`` (± tol), or None."""
    times = [t for t, v in samples if abs(v[index] - value) <= tol]
    return (times[0], times[-1]) if times else None


@pytest.fixture
def vehicle(tmp_path):
    gcs = Gcs()
    veh = VehicleProcess(tmp_path, [gcs.port], speedup=4.0)
    try:
        assert gcs.m.wait_heartbeat(timeout=60) is not None, veh.output()
        yield gcs.m, veh
    finally:
        code = veh.stop()
        gcs.close()
    assert "Traceback" not in veh.output(), veh.output()[-4000:]
    assert code == 0, veh.output()[-4000:]


def test_motor_test_spins_one_rotor_disarmed_for_its_time_and_refuses_what_px4_refuses(vehicle):
    m, veh = vehicle
    interval = M.MAV_CMD_SET_MESSAGE_INTERVAL
    assert ask(m, interval, [M.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, 50_000])[0].result == M.MAV_RESULT_ACCEPTED
    assert ask(m, interval, [291, 50_000])[0].result == M.MAV_RESULT_ACCEPTED  # ESC_STATUS at 20 Hz

    # Motor 2 at 30 % for 1.5 s: that output and that rotor only, for that long; the vehicle
    # stays disarmed on the ground (one rotor gives half the weight at most); then it stops.
    ack, texts = motor_test(m, 2, 30, 1.5)
    assert ack.result == M.MAV_RESULT_ACCEPTED and any("motor 2 at 30 %" in t for t in texts), texts
    servo, esc, armed, z, landed = record(m, 3.0)
    seen = f"servo {servo}\nesc {esc}"
    on = on_span(servo, 1, 1300)
    assert on is not None, seen
    assert 1.5 - 0.15 <= on[1] - on[0] <= 1.5 + 1e-5, (on, seen)  # samples 50 ms apart within the 1.5 s it ran
    assert all(v[0] == v[2] == v[3] == PWM_OFF for _, v in servo), seen
    assert all(v[1] == PWM_OFF for t, v in servo if t > on[1] + 0.01), seen
    spinning = [v for t, v in esc if on[0] + 0.1 <= t <= on[1]]
    assert spinning and all(abs(v[1] - _rpm(0.3)) < 2 and v[0] == v[2] == v[3] == 0 for v in spinning), seen
    assert all(v == [0, 0, 0, 0] for t, v in esc if t > on[1] + 0.1), seen  # the world's rotor stopped
    assert not armed and z < 0.01, (armed, z)
    assert landed <= {M.MAV_LANDED_STATE_ON_GROUND}, landed

    # A new command for the same motor replaces its value; one for another motor joins it (PX4's
    # actuator test: QGroundControl's "all motors" slider); 0 % stops that one; asked for 10 s,
    # a test runs at most 3 s (PX4), counted from the last command.
    assert motor_test(m, 2, 60, 10)[0].result == M.MAV_RESULT_ACCEPTED
    assert motor_test(m, 3, 20, 10)[0].result == M.MAV_RESULT_ACCEPTED
    servo, esc, *_ = record(m, 0.5)
    assert servo[-1][1] == [PWM_OFF, 1600, 1200, PWM_OFF], servo[-1]
    t_last = servo[-1][0]  # the stop below is sent after this instant
    assert motor_test(m, 2, 0, 0)[0].result == M.MAV_RESULT_ACCEPTED
    servo, esc, armed, z, _ = record(m, 4.0)
    assert all(v[1] == PWM_OFF for _, v in servo[1:])
    on3 = on_span(servo, 2, 1200)
    assert on3 is not None and on3[1] - t_last <= 3.0 + 0.2, (on3, t_last)  # 3 s from the stop, at most
    assert servo[-1][1] == [PWM_OFF] * 4 and esc[-1][1] == [0, 0, 0, 0]
    assert not armed and z < 0.01

    # Arming ends a running test (PX4 applies a test's outputs disarmed only); armed, a test is DENIED.
    assert motor_test(m, 1, 20, 3)[0].result == M.MAV_RESULT_ACCEPTED
    ack, texts = ask(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [1])
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert wait(m, "STATUSTEXT", 3, lambda s: "Motor test stopped (armed)" in s.text) is not None
    ack, texts = motor_test(m, 1, 20, 1)
    assert ack.result == M.MAV_RESULT_DENIED and any("armed" in t for t in texts), texts
    servo, *_ = record(m, 0.3)
    assert all(v[0] != 1200 for _, v in servo)
    assert ask(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [0])[0].result == M.MAV_RESULT_ACCEPTED

    # What cannot be flown is refused, says why, and changes nothing.
    for p, result, why in (
        ((1, 0, 150, 1), M.MAV_RESULT_DENIED, "throttle 150 %"),
        ((9, 0, 10, 1), M.MAV_RESULT_DENIED, "motor 9"),
        ((0, 0, 10, 1), M.MAV_RESULT_DENIED, "motor 0"),
        ((1, 0, NAN, 1), M.MAV_RESULT_DENIED, "throttle (param3) is not a number"),
        ((NAN, 0, 10, 1), M.MAV_RESULT_DENIED, "motor (param1) is not a number"),
        ((1, 0, 10, -1), M.MAV_RESULT_DENIED, "timeout"),
        ((1, 1, 1500, 1), M.MAV_RESULT_UNSUPPORTED, "throttle type 1"),  # PWM: PX4 supports percent only
        ((1, 0, 10, 1, 4), M.MAV_RESULT_UNSUPPORTED, "one motor"),  # PX4: motor count > 1 unsupported
    ):
        ack, texts = ask(m, M.MAV_CMD_DO_MOTOR_TEST, p)
        assert ack.result == result and any("Motor test denied" in t and why in t for t in texts), (p, texts)
    servo, esc, armed, z, _ = record(m, 0.5)
    assert all(v == [PWM_OFF] * 4 for _, v in servo) and all(v == [0] * 4 for _, v in esc)

    # Shutdown (param1 = 2) of the only vehicle of its process: ACCEPTED, then the process ends cleanly.
    ack, texts = ask(m, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, [2])
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert veh.proc.wait(20) == 0
    assert "shutdown asked over MAVLink" in veh.output()


def test_motor_test_in_the_batched_fleet_step_is_the_vehicle_steps():
    """With many vehicles due together (autopilot.fleet, one compiled call), a motor test flies as
    it does alone: the same world to the bit, the rotor turning for its time, disarmed."""
    import numpy as np

    from autopilot.fleet import BATCH_MIN, Fleet
    from autopilot.params import ParamStore
    from autopilot.vehicle import Vehicle

    fleet_vehicles = [Vehicle(ParamStore(None)) for _ in range(BATCH_MIN + 1)]
    alone = Vehicle(ParamStore(None))
    fleet = Fleet(fleet_vehicles)
    tested = fleet_vehicles[2]
    for v in (tested, alone):
        assert v.motor_test(1, 50.0, 0.5) == (True, "motor 1 at 50 % for 0.5 s")
    speeds = []
    for _ in range(150):  # 0.75 s
        fleet.step(list(range(len(fleet_vehicles))))
        alone.step()
        speeds.append(tested.core.world.rotor_speeds.copy())
    assert np.array_equal(tested.core.world.ws, alone.core.world.ws)
    assert np.array_equal(tested.core.truth, alone.core.truth)
    turning = [k for k, w in enumerate(speeds) if w[0] > 0]
    assert turning == list(range(100)) and all(w[0] == pytest.approx(math.sqrt(0.5) * OMEGA_MAX) for w in speeds[:100])
    assert all(not w[1:].any() for w in speeds)
    assert not tested.commander.armed and tested.core.truth[2] == 0.0 and tested.core.motor_test is None
    assert all(not v.core.world.rotor_speeds.any() for v in fleet_vehicles if v is not tested)


def _from(sysid):
    return lambda msg: msg.get_srcSystem() == sysid


def test_reboot_keeps_saved_parameters_and_sockets_comes_back_home_and_flies(tmp_path):
    """Two vehicles in one process: vehicle 1 flies, lands, reboots; vehicle 2 flies on undisturbed."""
    gcs = Gcs()
    m = gcs.m
    veh = VehicleProcess(tmp_path, [gcs.port], speedup=5.0, extra=["--count", "2"])
    one = _from(1)
    try:
        assert wait(m, "HEARTBEAT", 60, one) is not None, veh.output()
        assert wait(m, "HEARTBEAT", 10, _from(2)) is not None
        wait(m, "HEARTBEAT", 5, one)
        address = m.last_address  # where vehicle 1 sends from (one frame per datagram)

        # A mission uploaded before the reboot is there after it (PX4 keeps missions in its dataman).
        items = [wp(m, 0, 0.0, 0.0, 5.0, cmd=M.MAV_CMD_NAV_TAKEOFF), wp(m, 1, 10.0, 0.0, 5.0)]
        assert upload_mission(m, items) == M.MAV_MISSION_ACCEPTED

        # A parameter set long before the reboot, and one just before it (still a pending, debounced save).
        m.mav.param_set_send(1, 1, b"MPC_XY_CRUISE", 3.5, M.MAV_PARAM_TYPE_REAL32)
        assert wait(m, "PARAM_VALUE", 5, lambda p: one(p) and p.param_id == "MPC_XY_CRUISE") is not None

        # Armed: refused, and said why (PX4's shutdown_if_allowed).
        assert ask(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [1])[0].result == M.MAV_RESULT_ACCEPTED
        ack, texts = ask(m, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, [1])
        assert ack.result == M.MAV_RESULT_DENIED and any("Reboot denied: vehicle is armed" in t for t in texts)

        # Fly away from home and land there.
        assert ask(m, M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, NAN, NAN, NAN, NAN])[0].result == M.MAV_RESULT_ACCEPTED
        assert wait(m, "LOCAL_POSITION_NED", 20, lambda p: one(p) and abs(p.z + 2.5) < 0.15) is not None
        assert wait(m, "HEARTBEAT", 20, lambda h: one(h) and h.custom_mode == PX4_HOLD) is not None
        m.mav.command_int_send(
            1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_DO_REPOSITION, 0, 0,
            -1, 1, 0, NAN, HOME_LAT_E7 + 360, HOME_LON_E7, 2.5,
        )  # fmt: skip
        held = lambda p: one(p) and abs(p.x - 4.0) < 0.1 and math.hypot(p.vx, p.vy) < 0.05  # noqa: E731
        assert wait(m, "LOCAL_POSITION_NED", 30, held) is not None
        assert ask(m, M.MAV_CMD_NAV_LAND)[0].result == M.MAV_RESULT_ACCEPTED
        disarmed = lambda h: one(h) and not h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED  # noqa: E731
        assert wait(m, "HEARTBEAT", 40, disarmed) is not None
        before = wait(m, "LOCAL_POSITION_NED", 5, one)
        assert abs(before.x - 4.0) < 0.3 and abs(before.z) < 0.05  # landed 4 m north of home
        other_before = wait(m, "ATTITUDE", 5, _from(2)).time_boot_ms

        m.mav.param_set_send(1, 1, b"NAV_ACC_RAD", 0.8, M.MAV_PARAM_TYPE_REAL32)
        ack, texts = ask(m, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, [1])
        assert ack.result == M.MAV_RESULT_ACCEPTED, texts
        t_ack = time.monotonic()

        # Silence from vehicle 1, vehicle 2 on; then vehicle 1 again, its time restarted from 0.
        silence, other_beats, first = 0.0, 0, None
        last = t_ack
        end = time.monotonic() + 30
        while first is None and time.monotonic() < end:
            msg = m.recv_match(blocking=True, timeout=0.5)
            if msg is None:
                continue
            if msg.get_srcSystem() == 2:
                other_beats += msg.get_type() == "HEARTBEAT"
            elif msg.get_srcSystem() == 1 and msg.get_type() in ("ATTITUDE", "LOCAL_POSITION_NED", "SYS_STATUS"):
                if getattr(msg, "time_boot_ms", before.time_boot_ms) < before.time_boot_ms:
                    first = msg
                silence = max(silence, time.monotonic() - last)
                last = time.monotonic()
        print(f"vehicle 1 silent for {silence:.2f} s of wall time; vehicle 2 sent {other_beats} heartbeats meanwhile")
        assert first is not None, veh.output()[-3000:]
        assert first.time_boot_ms < 2000  # from 0 again (simulation ms)
        assert m.last_address == address  # the same socket
        assert other_beats >= 1

        # Back at home, on the ground, disarmed, in Hold; the parameters as saved.
        p = wait(m, "LOCAL_POSITION_NED", 5, one)
        assert math.hypot(p.x, p.y) < 0.01 and abs(p.z) < 0.01 and p.time_boot_ms < before.time_boot_ms
        g = wait(m, "GLOBAL_POSITION_INT", 5, one)
        assert abs(g.lat - HOME_LAT_E7) <= 2 and abs(g.lon - HOME_LON_E7) <= 2
        hb = wait(m, "HEARTBEAT", 5, one)
        assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED and hb.custom_mode == PX4_HOLD
        assert wait(m, "EXTENDED_SYS_STATE", 5, one).landed_state == M.MAV_LANDED_STATE_ON_GROUND
        m.mav.mission_request_list_send(1, 1, 0)
        assert wait(m, "MISSION_COUNT", 5, lambda c: one(c) and c.mission_type == 0).count == 2
        m.mav.mission_ack_send(1, 1, 0, 0)
        for name, value in (("MPC_XY_CRUISE", 3.5), ("NAV_ACC_RAD", 0.8)):
            m.mav.param_request_read_send(1, 1, name.encode(), -1)
            got = wait(m, "PARAM_VALUE", 5, lambda q, n=name: one(q) and q.param_id == n)
            assert got is not None and got.param_value == pytest.approx(value, abs=1e-6), name

        # Vehicle 2 was not disturbed: its clock went on.
        assert wait(m, "ATTITUDE", 5, _from(2)).time_boot_ms > other_before

        # With two vehicles in the process a shutdown is refused (it would end both).
        ack, texts = ask(m, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, [2])
        assert ack.result == M.MAV_RESULT_DENIED and any("2 vehicles share this process" in t for t in texts)
        assert ask(m, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, [0])[0].result == M.MAV_RESULT_ACCEPTED  # nothing

        # The rebooted vehicle flies.
        assert ask(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [1])[0].result == M.MAV_RESULT_ACCEPTED
        assert ask(m, M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, NAN, NAN, NAN, NAN])[0].result == M.MAV_RESULT_ACCEPTED
        assert wait(m, "EXTENDED_SYS_STATE", 20, lambda e: one(e) and e.landed_state == M.MAV_LANDED_STATE_IN_AIR)
        assert wait(m, "LOCAL_POSITION_NED", 20, lambda p: one(p) and abs(p.z + 2.5) < 0.15) is not None
    finally:
        code = veh.stop()
        gcs.close()
    log = veh.output()
    assert code == 0 and "Traceback" not in log, log[-4000:]
    assert "sysid 1: booted" in log and "sysid 2: booted" not in log
    # One onboard log per flight: the one before the reboot was closed, the rebooted vehicle began the next.
    assert len(list((tmp_path / "logs" / "sys1").glob("log_*.ulg"))) == 2


def test_mavsdk_reboot_then_reconnects_and_flies(tmp_path):
    """MAVSDK 4's action.reboot(): accepted, and after the silence MAVSDK talks to the rebooted
    vehicle as before: the parameter it set before is there, it arms and takes off."""
    import mavsdk  # the test extras install mavsdk>=4: a missing or older one fails here, it does not skip

    assert int(mavsdk.__version__.split(".")[0]) >= 4, f"MAVSDK 4 (the test extras) needed, found {mavsdk.__version__}"
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action import ActionAsync
    from mavsdk.asyncio.plugins.param import ParamAsync
    from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

    async def main(veh, port):
        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            await sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
            system = await asyncio.wait_for(sdk.first_autopilot(timeout_s=30.0), 35.0)
            assert system is not None
            action, param, telemetry = ActionAsync(system), ParamAsync(system), TelemetryAsync(system)
            await asyncio.wait_for(param.set_param_float("MPC_XY_CRUISE", 4.0), 10)
            await asyncio.wait_for(action.reboot(), 10)
            end = time.monotonic() + 20
            while "sysid 1: booted" not in veh.output() and time.monotonic() < end:
                await asyncio.sleep(0.1)
            assert "sysid 1: booted" in veh.output()
            assert await asyncio.wait_for(param.get_param_float("MPC_XY_CRUISE"), 10) == pytest.approx(4.0)
            await asyncio.sleep(0.5)  # a few heartbeats of the rebooted vehicle
            await asyncio.wait_for(action.arm(), 10)
            await asyncio.wait_for(action.takeoff(), 10)

            async def climbed():
                async with contextlib.aclosing(telemetry.subscribe_position()) as positions:
                    async for pos in positions:
                        if pos.relative_altitude_m > 1.5:
                            return

            await asyncio.wait_for(climbed(), 20)
        finally:
            sdk.destroy()

    port = free_udp_port()
    veh = VehicleProcess(tmp_path, [port], speedup=4.0)
    try:
        asyncio.run(main(veh, port))
    finally:
        code = veh.stop()
    assert code == 0 and "Traceback" not in veh.output(), veh.output()[-4000:]


def test_a_motor_test_drains_the_battery():
    from autopilot.params import ParamStore
    from autopilot.vehicle import Vehicle

    v = Vehicle(ParamStore(None))
    v.commander.notify = lambda severity, text: None
    steps = int(round(1.0 / v.core.dt))

    def drain() -> float:
        before = v.battery.remaining
        for _ in range(steps):
            v.step()
        return before - v.battery.remaining

    idle = drain()
    assert v.motor_test(2, 50.0, 1.0)[0]
    spinning = drain()
    assert spinning > 2.0 * idle > 0.0  # one rotor at 50 % of full thrust, against the idle draw
    assert drain() == pytest.approx(idle, rel=0.1)  # stopped after its second
