"""QGroundControl's fly-view actions over MAVLink, against the vehicle as a subprocess:
Orbit (MAV_CMD_DO_ORBIT, ORBIT_EXECUTION_STATUS), region of interest (DO_SET_ROI_LOCATION /
NONE) and Follow Me (FOLLOW_TARGET), with their refusals. Times and positions are the
vehicle's (its messages' time_boot_ms), so a busy machine only makes the test slower."""

from __future__ import annotations

import math
import time

import pytest

from autopilot.geo import Home
from autopilot.mavlink.modes import MAIN_AUTO, MAIN_POSCTL, SUB_FOLLOW_TARGET, SUB_POSCTL_ORBIT
from tests.mav_helpers import NAN, M, command, command_int, param_set, set_mode_px4, wait, wait_text
from tests.vehicle_proc import start

HOME = Home()
SPEEDUP = 4.0


def custom(main, sub):
    return (sub << 24) | (main << 16)


@pytest.fixture
def flying(tmp_path):
    """A vehicle 10 m up in Hold, and a pymavlink ground station."""
    gcs, veh = start(tmp_path, speedup=SPEEDUP)
    m = gcs.m
    try:
        assert command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [1]).result == M.MAV_RESULT_ACCEPTED
        ack = command(m, M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, NAN, NAN, NAN, HOME.alt + 10.0])
        assert ack.result == M.MAV_RESULT_ACCEPTED
        assert wait(m, "LOCAL_POSITION_NED", 60, lambda p: p.z < -9.8) is not None
        assert wait(m, "HEARTBEAT", 30, lambda h: h.custom_mode == custom(MAIN_AUTO, 3)) is not None
        yield m
    finally:
        code = veh.stop()
        gcs.close()
    assert code == 0, veh.output()


def track(m, seconds, types=("LOCAL_POSITION_NED",)):
    """Messages of ``types`` over ``seconds`` of the vehicle's time."""
    out, t0 = [], None
    while True:
        msg = wait(m, list(types), 10)
        assert msg is not None, "telemetry stopped"
        t = msg.time_boot_ms / 1000.0 if hasattr(msg, "time_boot_ms") else None
        if t is not None:
            t0 = t if t0 is None else t0
            if t - t0 > seconds:
                return out
        out.append(msg)


def orbit(m, radius, speed=NAN, yaw=NAN, turns=NAN, lat=None, lon=None, alt=NAN, frame=M.MAV_FRAME_GLOBAL):
    x = 0x7FFFFFFF if lat is None else int(round(lat * 1e7))
    y = 0x7FFFFFFF if lon is None else int(round(lon * 1e7))
    return command_int(m, M.MAV_CMD_DO_ORBIT, frame, [radius, speed, yaw, turns], x, y, alt)


def denied(m, send, command_id, needle, timeout=5.0):
    """Send (``send()``), then the COMMAND_ACK and the STATUSTEXT containing ``needle`` (they may
    come in either order): the ACK's result and the text (None if it never came)."""
    send()
    ack = text = None
    end = time.monotonic() + timeout
    while time.monotonic() < end and (ack is None or text is None):
        msg = m.recv_match(type=["COMMAND_ACK", "STATUSTEXT"], blocking=True, timeout=0.5)
        if msg is None:
            continue
        if msg.get_type() == "COMMAND_ACK" and msg.command == command_id:
            ack = msg.result
        elif msg.get_type() == "STATUSTEXT" and needle in msg.text:
            text = msg.text
    return ack, text


def orbit_send(m, radius, speed=NAN, lat=None, lon=None):
    x = 0x7FFFFFFF if lat is None else int(round(lat * 1e7))
    y = 0x7FFFFFFF if lon is None else int(round(lon * 1e7))
    return lambda: m.mav.command_int_send(
        1, 1, M.MAV_FRAME_GLOBAL, M.MAV_CMD_DO_ORBIT, 0, 0, radius, speed, NAN, NAN, x, y, NAN
    )


def test_orbit_flies_the_circle_reports_it_and_refuses_what_it_cannot_fly(flying):
    m = flying
    clat, clon = HOME.to_global(0.0, 15.0)  # 15 m north of home
    ack = orbit(m, 8.0, 2.0, 0, lat=clat, lon=clon, alt=HOME.alt + 12.0)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert wait(m, "HEARTBEAT", 10, lambda h: h.custom_mode == custom(MAIN_POSCTL, SUB_POSCTL_ORBIT)) is not None
    st = wait(m, "ORBIT_EXECUTION_STATUS", 10)
    assert st is not None and st.frame == M.MAV_FRAME_GLOBAL
    assert st.radius == pytest.approx(8.0) and st.z == pytest.approx(HOME.alt + 12.0, abs=0.01)
    assert (st.x / 1e7, st.y / 1e7) == (pytest.approx(clat, abs=1e-7), pytest.approx(clon, abs=1e-7))
    # approach (about 10 m at 5 m/s) and get round: then on the circle, clockwise, at 2 m/s, facing the centre
    track(m, 15)
    msgs = track(m, 12, ("LOCAL_POSITION_NED", "ATTITUDE"))
    pos = [p for p in msgs if p.get_type() == "LOCAL_POSITION_NED"]
    radial = [abs(math.hypot(p.x - 15.0, p.y) - 8.0) for p in pos]
    assert max(radial) < 0.3, max(radial)
    assert all(abs(p.z + 12.0) < 0.3 for p in pos)
    assert all(abs(math.hypot(p.vx, p.vy) - 2.0) < 0.2 for p in pos)
    # clockwise seen from above in NED: the angle atan2(e, n) about the centre grows
    ang = [math.atan2(p.y, p.x - 15.0) for p in pos]
    turned = sum(math.remainder(b - a, 2 * math.pi) for a, b in zip(ang, ang[1:], strict=False))
    assert turned > 0.5 * (2.0 / 8.0) * 12, turned
    att = [a for a in msgs if a.get_type() == "ATTITUDE"]
    p = pos[-1]
    to_centre = math.atan2(0.0 - p.y, 15.0 - p.x)
    assert abs(math.remainder(att[-1].yaw - to_centre, 2 * math.pi)) < math.radians(8)

    # NaN keeps: only the velocity changes, sign of radius reverses direction
    assert orbit(m, -8.0, 1.0).result == M.MAV_RESULT_ACCEPTED
    st = wait(m, "ORBIT_EXECUTION_STATUS", 10, lambda s: s.radius < 0)
    assert st.radius == pytest.approx(-8.0) and st.x == pytest.approx(int(round(clat * 1e7)), abs=1)
    pos = track(m, 8)[-20:]
    assert all(abs(math.hypot(q.x - 15.0, q.y) - 8.0) < 0.3 for q in pos)

    # refused with the reason, the orbit kept
    for radius, speed, lat, why in (
        (0.0, NAN, None, "radius"),
        (8.0, 25.0, None, "MPC_XY_VEL_MAX"),
        (2.0, 4.0, None, "MPC_ACC_HOR"),
    ):
        ack, text = denied(m, orbit_send(m, radius, speed, lat=lat, lon=None if lat is None else clon),
                           M.MAV_CMD_DO_ORBIT, why)  # fmt: skip
        assert ack == M.MAV_RESULT_DENIED and text is not None, (radius, speed, ack, text)
    assert param_set(m, "GF_MAX_HOR_DIST", 100.0).param_value == 100.0
    far_lat, far_lon = HOME.to_global(0.0, 95.0)
    ack, text = denied(m, orbit_send(m, 10.0, 2.0, far_lat, far_lon), M.MAV_CMD_DO_ORBIT, "geofence")
    assert ack == M.MAV_RESULT_DENIED and text is not None
    st = wait(m, "ORBIT_EXECUTION_STATUS", 10)
    assert st.radius == pytest.approx(-8.0)
    assert wait(m, "HEARTBEAT", 5).custom_mode == custom(MAIN_POSCTL, SUB_POSCTL_ORBIT)
    # a mode switch ends it; ORBIT_EXECUTION_STATUS stops
    assert set_mode_px4(m, MAIN_AUTO, 3).result == M.MAV_RESULT_ACCEPTED
    assert wait(m, "HEARTBEAT", 5, lambda h: h.custom_mode == custom(MAIN_AUTO, 3)) is not None
    m.recv_match(type="ORBIT_EXECUTION_STATUS", blocking=False)
    assert wait(m, "ORBIT_EXECUTION_STATUS", 3) is None


def test_roi_turns_the_vehicle_to_the_point_in_hold_and_back_when_cleared(flying):
    m = flying
    lat, lon = HOME.to_global(-30.0, 0.0)  # 30 m west
    ack = command_int(m, M.MAV_CMD_DO_SET_ROI_LOCATION, M.MAV_FRAME_GLOBAL, [0], int(lat * 1e7), int(lon * 1e7), 0)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    track(m, 6)
    att = wait(m, "ATTITUDE", 5)
    assert abs(math.remainder(att.yaw - (-math.pi / 2), 2 * math.pi)) < math.radians(3)  # west: -90°
    # a go-to in Hold keeps facing it
    glat, glon = HOME.to_global(0.0, 20.0)
    ack = command_int(
        m, M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL, [-1, 1, 0, NAN], int(glat * 1e7), int(glon * 1e7), HOME.alt + 10
    )
    assert ack.result == M.MAV_RESULT_ACCEPTED
    track(m, 10)
    p = wait(m, "LOCAL_POSITION_NED", 5)
    att = wait(m, "ATTITUDE", 5)
    want = math.atan2(-30.0 - p.y, 0.0 - p.x)  # NED: bearing = atan2(east, north)
    assert abs(math.remainder(att.yaw - want, 2 * math.pi)) < math.radians(5)
    # cleared: it keeps the heading it has (no turn back), and yaw never stepped
    assert command(m, M.MAV_CMD_DO_SET_ROI_NONE).result == M.MAV_RESULT_ACCEPTED
    yaw0 = wait(m, "ATTITUDE", 5).yaw
    yaws = [a.yaw for a in track(m, 4, ("ATTITUDE",))]
    assert max(abs(math.remainder(y - yaw0, 2 * math.pi)) for y in yaws) < math.radians(3)
    # bad input
    roi = M.MAV_CMD_DO_SET_ROI_LOCATION
    ack, text = denied(m, lambda: m.mav.command_long_send(1, 1, roi, 0, 0, 0, 0, 0, NAN, NAN, 0), roi, "latitude")
    assert ack == M.MAV_RESULT_DENIED and text is not None
    assert command(m, M.MAV_CMD_DO_SET_ROI_LOCATION, [0, 0, 0, 0, 95.0, 8.0, 0]).result == M.MAV_RESULT_DENIED


def _named(m, name, timeout=5.0):
    return wait(m, "NAMED_VALUE_FLOAT", timeout, lambda v: v.name == name)


def test_follow_me_follows_ignores_bad_fixes_and_holds_when_the_target_is_lost(flying):
    m = flying
    assert param_set(m, "FLW_TGT_DST", 5.0).param_value == 5.0
    ack = set_mode_px4(m, MAIN_AUTO, SUB_FOLLOW_TARGET)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert wait(m, "HEARTBEAT", 5, lambda h: h.custom_mode == custom(MAIN_AUTO, SUB_FOLLOW_TARGET)) is not None
    # a target walking north at 1.5 m/s from 20 m east of home; fixes at 2 Hz of vehicle time
    t0 = wait(m, "ATTITUDE", 5).time_boot_ms
    stamp = 1000
    last_sent = None
    end_n = None
    while True:
        msg = wait(m, "ATTITUDE", 5)
        tau = (msg.time_boot_ms - t0) / 1000.0
        if tau > 40.0:
            break
        if last_sent is None or tau - last_sent >= 0.5:
            last_sent = tau
            n = 1.5 * tau
            lat, lon = HOME.to_global(20.0, n)
            stamp += 500
            m.mav.follow_target_send(stamp, 1 | 2, int(lat * 1e7), int(lon * 1e7), HOME.alt, [1.5, 0, 0], [0, 0, 0],
                                     [1, 0, 0, 0], [0, 0, 0], [0, 0, 0], 0)  # fmt: skip
            end_n = n
    p = wait(m, "LOCAL_POSITION_NED", 5)
    # behind (FLW_TGT_FA 180): 5 m south of the target, 8 m up (FLW_TGT_HT), facing it (north)
    assert abs(p.x - (end_n - 5.0)) < 1.5 and abs(p.y - 20.0) < 0.5 and abs(p.z + 8.0) < 0.5, (p, end_n)
    assert abs(math.remainder(wait(m, "ATTITUDE", 5).yaw, 2 * math.pi)) < math.radians(10)
    # a stale fix (old timestamp) and an impossible one are ignored and counted
    before = _named(m, "IN_REJECT").value
    lat, lon = HOME.to_global(20.0, end_n)
    m.mav.follow_target_send(stamp - 400, 1, int(lat * 1e7), int(lon * 1e7), HOME.alt, [0] * 3, [0] * 3, [1, 0, 0, 0],
                             [0] * 3, [0] * 3, 0)  # fmt: skip
    assert wait_text(m, "stale", 5) is not None
    far_lat, far_lon = HOME.to_global(5000.0, 0.0)
    m.mav.follow_target_send(stamp + 100, 1, int(far_lat * 1e7), int(far_lon * 1e7), HOME.alt, [0] * 3, [0] * 3,
                             [1, 0, 0, 0], [0] * 3, [0] * 3, 0)  # fmt: skip
    m.mav.follow_target_send(stamp + 200, 1, 95 * 10**7, 0, HOME.alt, [0] * 3, [0] * 3, [1, 0, 0, 0], [0] * 3,
                             [0] * 3, 0)  # fmt: skip
    assert wait(m, "NAMED_VALUE_FLOAT", 5, lambda v: v.name == "IN_REJECT" and v.value >= before + 3) is not None
    # no fix for FLW_TGT_LOSS_T (3 s): Hold, near where it was (the bad fixes moved nothing)
    assert wait_text(m, "no target fix", 15) is not None
    assert wait(m, "HEARTBEAT", 5, lambda h: h.custom_mode == custom(MAIN_AUTO, 3)) is not None
    q = wait(m, "LOCAL_POSITION_NED", 5)
    assert abs(q.x - (end_n - 5.0)) < 3.0 and abs(q.y - 20.0) < 1.0


def test_orbit_and_follow_me_are_listed_and_need_a_flying_vehicle(tmp_path):
    gcs, veh = start(tmp_path, speedup=SPEEDUP)
    m = gcs.m
    try:
        assert command(m, M.MAV_CMD_REQUEST_MESSAGE, [M.MAVLINK_MSG_ID_AVAILABLE_MODES, 0]).result == 0
        modes = {}
        while True:
            a = wait(m, "AVAILABLE_MODES", 3)
            if a is None:
                break
            modes[a.mode_name] = a
            if len(modes) == a.number_modes:
                break
        assert modes["Orbit"].custom_mode == custom(MAIN_POSCTL, SUB_POSCTL_ORBIT)
        assert modes["Orbit"].properties & M.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE
        assert modes["Follow Me"].custom_mode == custom(MAIN_AUTO, SUB_FOLLOW_TARGET)
        ack, text = denied(m, orbit_send(m, 10.0, 2.0), M.MAV_CMD_DO_ORBIT, "not flying")
        assert ack == M.MAV_RESULT_DENIED and text is not None
        assert set_mode_px4(m, MAIN_AUTO, SUB_FOLLOW_TARGET).result == M.MAV_RESULT_DENIED
        assert set_mode_px4(m, MAIN_POSCTL, SUB_POSCTL_ORBIT).result == M.MAV_RESULT_DENIED
        assert wait(m, "HEARTBEAT", 5).custom_mode == custom(MAIN_AUTO, 3)
    finally:
        code = veh.stop()
        gcs.close()
    assert code == 0, veh.output()
