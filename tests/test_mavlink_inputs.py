"""End to end with pymavlink: the inputs and streams PX4 clients use beyond position setpoints.
SET_ATTITUDE_TARGET (attitude and body rates), MANUAL_CONTROL (Position, Altitude, the loss
failsafe), shaped offboard steps and velocity setpoints, the sensor and set-point streams,
and bad input of each kind refused with the reason while the vehicle keeps flying."""

from __future__ import annotations

import math
import time

import pytest

from autopilot import params as P
from autopilot.mavlink import frames
from tests.mav_helpers import NAN, M, command, param_set, wait, wait_position, wait_text
from tests.vehicle_proc import start

SPEED = 4.0
HOVER = P.BY_NAME["MPC_THR_HOVER"].default  # the normalised thrust that hovers
PX4_HOLD, PX4_OFFBOARD, PX4_POSCTL, PX4_RTL = 0x3040000, 0x60000, 0x30000, 0x5040000


@pytest.fixture
def flying(tmp_path):
    gcs, veh = start(tmp_path, speedup=SPEED)
    m = gcs.m
    try:
        # Longer input-loss timeouts than PX4's defaults (1 s, 0.5 s of simulation time are 0.25 s and
        # 0.125 s of wall time at SPEED 4): a busy test machine pausing this process for that long
        # would trigger the failsafe mid-test. The failsafes themselves still fire, only later.
        assert param_set(m, "COM_OF_LOSS_T", 4.0).param_value == 4.0
        assert param_set(m, "COM_RC_LOSS_T", 2.0).param_value == 2.0
        assert command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [1]).result == M.MAV_RESULT_ACCEPTED
        assert command(m, M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, NAN, NAN, NAN, NAN]).result == M.MAV_RESULT_ACCEPTED
        assert wait(m, "HEARTBEAT", 15, lambda h: h.custom_mode == PX4_HOLD) is not None
        assert wait_position(m, 0, 0, -2.5, 0.1, 10) is not None
        yield m, veh
    finally:
        code = veh.stop()
        gcs.close()
    assert code == 0
    assert "Traceback" not in veh.output()


def stream(m, seconds, send, rate=20.0, keep=None, until=None):
    """Call ``send()`` at about ``rate`` Hz of simulation time for ``seconds`` of the vehicle's
    own time (from the time_boot_ms of what it sends), reading what arrives meanwhile (the
    messages of ``keep`` types are returned). Wall time only bounds a hang: on a busy machine
    the vehicle may run slower than SPEED, and the window stays ``seconds`` of its flight.
    With ``until``, the window ends early at the first message for which ``until(msg)`` holds
    (then the caller asserts that it did: the window is an upper bound, not a target)."""
    got = []
    t0 = t = None
    hang = time.monotonic() + 30.0 + 10.0 * seconds / SPEED
    nxt = 0.0
    done = False
    while not done and (t0 is None or t - t0 < seconds) and time.monotonic() < hang:
        if time.monotonic() >= nxt:
            send()
            nxt = time.monotonic() + 1.0 / (rate * SPEED)
        msg = m.recv_match(blocking=True, timeout=0.005)
        while msg is not None:
            if getattr(msg, "time_boot_ms", None) is not None and msg.get_srcSystem() == 1:
                t = msg.time_boot_ms / 1000.0
                t0 = t if t0 is None else t0
            if keep and msg.get_type() in keep:
                got.append(msg)
            if until is not None and until(msg):
                done = True
                break
            msg = m.recv_match(blocking=False)
    assert done or (t0 is not None and t - t0 >= seconds), f"the vehicle's clock did not advance {seconds} s"
    return got


def rejected_count(m) -> float:
    return wait(m, "NAMED_VALUE_FLOAT", 3, lambda v: v.name == "IN_REJECT").value


def attitude_q(roll, pitch, yaw):
    return frames.quaternion_ned(roll, pitch, yaw)


def test_attitude_and_rate_offboard(flying):
    m, veh = flying
    q = attitude_q(0.2, 0.0, math.pi / 2)  # 0.2 rad right, facing east (as it took off)
    mask = frames.ATT_IGNORE_ROLL_RATE | frames.ATT_IGNORE_PITCH_RATE | frames.ATT_IGNORE_YAW_RATE

    def roll():
        m.mav.set_attitude_target_send(0, 1, 1, mask, q, 0, 0, 0, HOVER)

    stream(m, 0.5, roll)
    assert command(m, M.MAV_CMD_DO_SET_MODE, [1, 6, 0]).result == M.MAV_RESULT_ACCEPTED
    got = stream(m, 1.5, roll, keep=("ATTITUDE", "ATTITUDE_TARGET", "POSITION_TARGET_LOCAL_NED"))
    att = [a for a in got if a.get_type() == "ATTITUDE"][-1]
    assert att.roll == pytest.approx(0.2, abs=0.02) and abs(att.pitch) < 0.02
    tgt = [a for a in got if a.get_type() == "ATTITUDE_TARGET"][-1]
    r, p, y = frames.euler_from_quaternion_ned(*tgt.q)
    assert (r, p) == (pytest.approx(0.2, abs=1e-3), pytest.approx(0.0, abs=1e-3))
    assert tgt.thrust == pytest.approx(HOVER, abs=0.05)
    pos_tgt = [a for a in got if a.get_type() == "POSITION_TARGET_LOCAL_NED"][-1]
    assert pos_tgt.type_mask & 0x1FF == 0x1FF  # flying attitude: no position target

    # Bad input: refused with the reason, counted, the last valid setpoint flown on.
    before = rejected_count(m)
    m.mav.set_attitude_target_send(0, 1, 1, mask, [0.5, 0.0, 0.0, 0.0], 0, 0, 0, HOVER)
    assert wait_text(m, "not a unit quaternion", 3) is not None
    m.mav.set_attitude_target_send(0, 1, 1, mask, q, 0, 0, 0, NAN)
    m.mav.set_attitude_target_send(0, 1, 1, mask, q, 0, 0, 0, 1.5)
    got = stream(m, 0.5, roll, keep=("ATTITUDE",))
    assert got[-1].roll == pytest.approx(0.2, abs=0.02)
    assert rejected_count(m) >= before + 3

    # Body rates alone: yaw rate 1 rad/s (FRD: positive is clockwise), level.
    rates_mask = frames.ATT_IGNORE_ATTITUDE

    def spin():
        m.mav.set_attitude_target_send(0, 1, 1, rates_mask, [1, 0, 0, 0], 0.0, 0.0, 1.0, HOVER)

    got = stream(m, 2.0, spin, keep=("ATTITUDE",))
    assert got[-1].yawspeed == pytest.approx(1.0, abs=0.05) and abs(got[-1].rollspeed) < 0.05

    # Position setpoints again: back to position flight, shaped to the point.
    here = wait(m, "LOCAL_POSITION_NED", 2)
    target = (here.x, here.y, -6.0)

    def hold():
        m.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000, *target, *[0] * 8)

    stream(m, 12.0, hold)
    assert wait_position(m, *target, 0.1, 2) is not None
    assert wait(m, "HEARTBEAT", 2).custom_mode == PX4_OFFBOARD


def test_offboard_steps_are_shaped_and_velocity_setpoints_flown_on_velocity(flying):
    m, veh = flying
    target = (20.0, 0.0, -2.5)  # a 20 m step north

    def step():
        m.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000, *target, *[0] * 8)

    stream(m, 0.5, step)
    assert command(m, M.MAV_CMD_DO_SET_MODE, [1, 6, 0]).result == M.MAV_RESULT_ACCEPTED

    # Flown until the shaped target is within 1 cm of the step and the vehicle within 5 cm of it
    # (about 12 s of flight); 30 s is the bound.
    def arrived(msg):
        return msg.get_type() == "LOCAL_POSITION_NED" and abs(msg.x - 20.0) < 0.05 and abs(msg.vx) < 0.05

    last = {}

    def settled(msg):
        last[msg.get_type()] = msg
        tgt = last.get("POSITION_TARGET_LOCAL_NED")
        return arrived(msg) and tgt is not None and abs(tgt.x - 20.0) < 0.01

    keep = ("LOCAL_POSITION_NED", "ATTITUDE", "POSITION_TARGET_LOCAL_NED")
    got = stream(m, 30.0, step, keep=keep, until=settled)
    pos = [g for g in got if g.get_type() == "LOCAL_POSITION_NED"]
    tilt = max(max(abs(a.roll), abs(a.pitch)) for a in got if a.get_type() == "ATTITUDE")
    assert max(p.x for p in pos) < 20.0 + 0.5  # approached, not overshot (< 2.5 %)
    assert max(math.hypot(p.vx, p.vy) for p in pos) <= 12.0 + 0.3  # MPC_XY_VEL_MAX
    assert math.degrees(tilt) < 25  # MPC_ACC_HOR's 3 m/s², not the 34° tilt limit
    assert arrived(pos[-1]), f"not within 5 cm of the step after 30 s: x {pos[-1].x:.3f} m"
    tgt = [g for g in got if g.get_type() == "POSITION_TARGET_LOCAL_NED"][-1]
    assert tgt.type_mask == 0 and tgt.x == pytest.approx(20.0, abs=0.01)  # the last centimetres take a while

    # Velocity only, 2 m/s east: flown on velocity, the position target flagged ignored.
    vel_mask = 0b110111000111

    def east():
        m.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, vel_mask, 0, 0, 0, 0, 2.0, 0, *[0] * 5)

    got = stream(m, 6.0, east, keep=("LOCAL_POSITION_NED", "POSITION_TARGET_LOCAL_NED"))
    pos = [g for g in got if g.get_type() == "LOCAL_POSITION_NED"]
    assert pos[-1].vy == pytest.approx(2.0, abs=0.05) and abs(pos[-1].vx) < 0.05
    tgt = [g for g in got if g.get_type() == "POSITION_TARGET_LOCAL_NED"][-1]
    assert tgt.type_mask & 0b111 == 0b111 and tgt.vy == pytest.approx(2.0, abs=1e-3)

    def stop():
        m.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, vel_mask, 0, 0, 0, 0, 0, 0, *[0] * 5)

    got = stream(m, 4.0, stop, keep=("LOCAL_POSITION_NED",))
    assert math.hypot(got[-1].vx, got[-1].vy) < 0.05  # told to stop, stopped


def test_manual_control_position_altitude_and_loss(flying):
    m, veh = flying
    sticks = [0, 0, 500, 0]

    def send():
        m.mav.manual_control_send(1, *sticks, 0)

    st = stream(m, 2.0, send, keep=("SYS_STATUS",))[-1]
    rc = M.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
    assert st.onboard_control_sensors_present & rc and st.onboard_control_sensors_health & rc
    # The mode request goes out between two stick messages: the sticks must not pause for
    # COM_RC_LOSS_T or the loss failsafe takes over, as it would in PX4.
    m.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 3, 0, 0, 0, 0, 0)  # Position
    got = stream(m, 2.0, send, rate=25, keep=("HEARTBEAT", "COMMAND_ACK"))
    assert [a.result for a in got if a.get_type() == "COMMAND_ACK"] == [M.MAV_RESULT_ACCEPTED]
    hb = [h for h in got if h.get_type() == "HEARTBEAT"][-1]
    assert hb.custom_mode == PX4_POSCTL and hb.base_mode & M.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    sticks[:] = [1000, 0, 500, 0]  # full forward; it faces east
    got = stream(m, 5.0, send, rate=25, keep=("LOCAL_POSITION_NED",))
    assert got[-1].vy == pytest.approx(10.0, abs=0.3)  # MPC_VEL_MANUAL
    sticks[:] = [0, 0, 500, 0]
    got = stream(m, 8.0, send, rate=25, keep=("LOCAL_POSITION_NED",))
    assert math.hypot(got[-1].vx, got[-1].vy) < 0.05 and abs(got[-1].z + 2.5) < 0.1  # centred: holds

    # A stick out of range: refused, counted, said; the last valid sticks held.
    got = stream(m, 0.5, send, rate=25, keep=("NAMED_VALUE_FLOAT",))
    before = [v.value for v in got if v.name == "IN_REJECT"][-1]

    def bad():
        m.mav.manual_control_send(1, 2000, 0, 500, 0, 0)
        send()

    got = stream(m, 1.0, bad, rate=25, keep=("NAMED_VALUE_FLOAT", "STATUSTEXT"))
    assert any("Manual control rejected: x=2000" in t.text for t in got if t.get_type() == "STATUSTEXT")
    assert [v.value for v in got if v.get_type() == "NAMED_VALUE_FLOAT" and v.name == "IN_REJECT"][-1] > before

    # Altitude: pitch stick tilts the vehicle, altitude held.
    m.mav.command_long_send(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 2, 0, 0, 0, 0, 0)
    sticks[:] = [-500, 0, 500, 0]  # half back
    got = stream(m, 1.5, send, rate=25, keep=("ATTITUDE", "LOCAL_POSITION_NED"))
    att = [g for g in got if g.get_type() == "ATTITUDE"][-1]
    assert att.pitch == pytest.approx(math.radians(35.0) * 0.5, abs=0.03)  # nose up, MAVLink's sign
    sticks[:] = [0, 0, 500, 0]
    stream(m, 2.0, send, rate=25)

    # The sticks stop: after COM_RC_LOSS_T the failsafe returns (NAV_RCL_ACT = 2).
    assert wait_text(m, "manual control lost", 5) is not None
    assert wait(m, "HEARTBEAT", 5, lambda h: h.custom_mode == PX4_RTL) is not None
    st = wait(m, "SYS_STATUS", 3)
    assert not st.onboard_control_sensors_present & rc and st.onboard_control_sensors_enabled & rc


def test_sensor_and_output_streams(tmp_path):
    gcs, veh = start(tmp_path, speedup=SPEED)
    m = gcs.m
    try:
        assert wait(m, "HIGHRES_IMU", 1.5) is None  # not a default stream on a ground-station link
        assert command(m, M.MAV_CMD_SET_MESSAGE_INTERVAL, [M.MAVLINK_MSG_ID_HIGHRES_IMU, 5000]).result == 0
        imu = wait(m, "HIGHRES_IMU", 3)
        assert imu.zacc == pytest.approx(-9.81, abs=1e-3) and abs(imu.xacc) < 1e-6  # at rest: g up, FRD
        assert imu.abs_pressure == pytest.approx(955.98, abs=0.05)  # ISA at 488 m, hPa
        assert imu.fields_updated & 0x3F == 0x3F
        # Home's field, 0.218 G north, 0.011 G east, 0.428 G down, seen facing east: north is to the left.
        assert (imu.xmag, imu.ymag, imu.zmag) == (
            pytest.approx(0.0114, abs=1e-3),
            pytest.approx(-0.2177, abs=1e-3),
            pytest.approx(0.4283, abs=1e-3),
        )
        ack = command(m, M.MAV_CMD_GET_MESSAGE_INTERVAL, [M.MAVLINK_MSG_ID_HIGHRES_IMU])
        assert ack.result == 0 and wait(m, "MESSAGE_INTERVAL", 2).interval_us == 5000
        for name, mid in (("SCALED_IMU", 26), ("ACTUATOR_OUTPUT_STATUS", 375), ("VIBRATION", 241)):
            assert command(m, M.MAV_CMD_REQUEST_MESSAGE, [mid]).result == 0, name
            assert wait(m, name, 3) is not None, name
        sp = wait(m, "SCALED_PRESSURE", 3)
        assert sp.press_abs == pytest.approx(955.98, abs=0.05)
        servo = wait(m, "SERVO_OUTPUT_RAW", 3)
        assert (servo.servo1_raw, servo.servo4_raw) == (900, 900)  # disarmed
        assert command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [1]).result == 0
        assert command(m, M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, NAN, NAN, NAN, NAN]).result == 0
        assert wait(m, "LOCAL_POSITION_NED", 20, lambda p: abs(p.z + 2.5) < 0.01 and abs(p.vz) < 0.01) is not None
        servo = wait(m, "SERVO_OUTPUT_RAW", 3)
        hover_pwm = 1000 + 1000 / 2.01  # PWM is linear in thrust: hover over full thrust (Table I, Ω_max)
        pwm = [getattr(servo, f"servo{i}_raw") for i in range(1, 5)]
        assert all(abs(p - hover_pwm) < 10 for p in pwm), pwm
        imu = wait(m, "HIGHRES_IMU", 3)
        assert imu.zacc == pytest.approx(-9.81, abs=0.05)  # hovering: thrust balances gravity
        tgt = wait(m, "ATTITUDE_TARGET", 3)
        assert tgt.thrust == pytest.approx(HOVER, abs=0.02)  # hovering: MPC_THR_HOVER
        pt = wait(m, "POSITION_TARGET_LOCAL_NED", 3)
        assert pt.coordinate_frame == M.MAV_FRAME_LOCAL_NED and pt.z == pytest.approx(-2.5, abs=1e-3)
    finally:
        code = veh.stop()
        gcs.close()
    assert code == 0


def test_a_zero_shaping_limit_is_refused_over_param_set(tmp_path):
    gcs, veh = start(tmp_path)
    m = gcs.m
    try:
        for name, bad in (("MPC_XY_VEL_MAX", 0.0), ("MPC_ACC_HOR", -1.0), ("MPC_JERK_AUTO", 0.0)):
            pv = param_set(m, name, bad)
            assert pv is not None and pv.param_value > 0  # the unchanged value echoed
            text = wait_text(m, f"{name}: {bad!r} refused", 3)
            assert text is not None and "must be > 0" in text, text
    finally:
        veh.stop()
        gcs.close()
