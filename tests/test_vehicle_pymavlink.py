"""The vehicle as a real subprocess, driven over loopback by pymavlink as users do."""

from __future__ import annotations

import json
import math
import struct
import time

import pytest

from tests.mav_helpers import NAN, M, command, command_int, param_set, sim_time, wait, wait_position
from tests.vehicle_proc import start

PX4_HOLD = 0x3040000  # AUTO_LOITER: the boot mode, as PX4's
PX4_HOLD = 0x3040000
PX4_OFFBOARD = 0x60000
PX4_MISSION = 0x4040000


@pytest.fixture
def vehicle(tmp_path, request):
    speedup = getattr(request, "param", 1.0)
    gcs, veh = start(tmp_path, speedup=speedup)
    yield gcs.m, veh
    code = veh.stop()
    gcs.close()
    assert code == 0, veh.output()


def test_identity_streams_and_requests(vehicle):
    m, _ = vehicle
    hb = wait(m, "HEARTBEAT", 5)
    assert hb.type == M.MAV_TYPE_QUADROTOR and hb.autopilot == M.MAV_AUTOPILOT_PX4
    assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == PX4_HOLD and hb.system_status == M.MAV_STATE_STANDBY

    ack = command(m, M.MAV_CMD_REQUEST_MESSAGE, [M.MAVLINK_MSG_ID_AUTOPILOT_VERSION])
    assert ack.result == M.MAV_RESULT_ACCEPTED and ack.target_system == 255 and ack.target_component == 190
    ver = wait(m, "AUTOPILOT_VERSION", 3)
    for cap in (
        "MISSION_INT",
        "COMMAND_INT",
        "PARAM_ENCODE_BYTEWISE",
        "MAVLINK2",
        "MISSION_FENCE",
        "MISSION_RALLY",
        "SET_POSITION_TARGET_LOCAL_NED",
    ):
        assert ver.capabilities & getattr(M, f"MAV_PROTOCOL_CAPABILITY_{cap}"), cap

    assert command(m, M.MAV_CMD_REQUEST_MESSAGE, [300]).result == M.MAV_RESULT_ACCEPTED
    pv = wait(m, "PROTOCOL_VERSION", 3)
    assert pv is not None and pv.version == 200
    assert command(m, M.MAV_CMD_REQUEST_MESSAGE, [M.MAVLINK_MSG_ID_AVAILABLE_MODES]).result == M.MAV_RESULT_ACCEPTED
    modes = {}
    while (am := wait(m, "AVAILABLE_MODES", 1.5)) is not None:
        modes[am.mode_index] = (am.mode_name, am.custom_mode, am.standard_mode)
    names = {n: (cm, std) for n, cm, std in modes.values()}
    assert len(modes) == 11 and set(names) >= {
        "Position",
        "Altitude",
        "Stabilized",
        "Hold",
        "Offboard",
        "Return",
        "Orbit",
        "Follow Me",
    }
    # PX4's standard-mode tags (QGroundControl renames a mode by its tag): only Position is POSITION_HOLD.
    assert names["Position"] == (0x30000, M.MAV_STANDARD_MODE_POSITION_HOLD)
    assert names["Altitude"] == (0x20000, M.MAV_STANDARD_MODE_ALTITUDE_HOLD)
    assert names["Hold"] == (0x3040000, M.MAV_STANDARD_MODE_NON_STANDARD)
    assert names["Return"][1] == M.MAV_STANDARD_MODE_SAFE_RECOVERY and names["Land"][1] == M.MAV_STANDARD_MODE_LAND

    assert command(m, M.MAV_CMD_REQUEST_MESSAGE, [9999]).result == M.MAV_RESULT_DENIED
    assert command(m, 31999, [1]).result == M.MAV_RESULT_UNSUPPORTED
    assert command(m, M.MAV_CMD_REQUEST_MESSAGE, [M.MAVLINK_MSG_ID_HOME_POSITION]).result == M.MAV_RESULT_ACCEPTED
    home = wait(m, "HOME_POSITION", 3)
    assert home.latitude == pytest.approx(473977420, abs=2) and home.altitude == 488000
    # The local frame's origin (here home), as MAVSDK's get_gps_global_origin asks for it.
    assert command(m, M.MAV_CMD_REQUEST_MESSAGE, [M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN]).result == 0
    origin = wait(m, "GPS_GLOBAL_ORIGIN", 3)
    assert (origin.latitude, origin.longitude, origin.altitude) == (home.latitude, home.longitude, 488000)
    alt = wait(m, "ALTITUDE", 3)  # on the ground at home: 488 m AMSL, 0 above home and terrain
    assert alt.altitude_amsl == pytest.approx(488.0, abs=0.01) and abs(alt.altitude_relative) < 0.01
    assert abs(alt.altitude_terrain) < 0.01 and math.isnan(alt.bottom_clearance)

    for name in (
        "SYS_STATUS",
        "ATTITUDE",
        "ATTITUDE_QUATERNION",
        "LOCAL_POSITION_NED",
        "GLOBAL_POSITION_INT",
        "GPS_RAW_INT",
        "EXTENDED_SYS_STATE",
        "VFR_HUD",
        "BATTERY_STATUS",
        "SYSTEM_TIME",
        "NAMED_VALUE_FLOAT",
        "MISSION_CURRENT",
        "CURRENT_MODE",
    ):
        assert wait(m, name, 4) is not None, name
    st = wait(m, "SYS_STATUS", 3)
    assert st.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_GPS and st.voltage_battery > 11000
    assert st.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    ext = wait(m, "EXTENDED_SYS_STATE", 3)
    assert ext.landed_state == M.MAV_LANDED_STATE_ON_GROUND

    # Stream control: 10 Hz ATTITUDE, measured against the vehicle's own clock.
    assert command(m, M.MAV_CMD_SET_MESSAGE_INTERVAL, [M.MAVLINK_MSG_ID_ATTITUDE, 100000]).result == 0
    ack = command(m, M.MAV_CMD_GET_MESSAGE_INTERVAL, [M.MAVLINK_MSG_ID_ATTITUDE])
    assert ack.result == 0 and wait(m, "MESSAGE_INTERVAL", 2).interval_us == 100000
    t0 = wait(m, "ATTITUDE", 2).time_boot_ms
    n = 0
    while (a := wait(m, "ATTITUDE", 2)) is not None and a.time_boot_ms - t0 < 3000:
        n += 1
    assert 27 <= n <= 31
    m.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_POSITION, 0, 0)
    time.sleep(0.3)
    m.recv_match(type="LOCAL_POSITION_NED", blocking=False)
    while m.recv_match(blocking=False) is not None:
        pass
    assert wait(m, "LOCAL_POSITION_NED", 1.5) is None
    m.mav.request_data_stream_send(1, 1, M.MAV_DATA_STREAM_POSITION, 5, 1)
    assert wait(m, "LOCAL_POSITION_NED", 2) is not None

    m.mav.timesync_send(0, 12345)
    ts = wait(m, "TIMESYNC", 2, lambda t: t.ts1 == 12345)
    assert ts is not None and abs(ts.tc1 / 1e9 - sim_time(m)) < 1.0
    # Each frame carries its link's next sequence number: QGroundControl and pymavlink count
    # the gaps as lost packets (loopback loses none, unless the test's own socket overflows).
    assert m.mav_count > 500 and m.mav_loss < 0.01 * m.mav_count, (m.mav_count, m.mav_loss)


def test_parameter_protocol_and_persistence(tmp_path):
    gcs, veh = start(tmp_path)
    m = gcs.m
    try:
        m.mav.param_request_list_send(1, 1)
        seen = {}
        while (p := wait(m, "PARAM_VALUE", 2)) is not None:
            seen[p.param_index] = p
        count = next(iter(seen.values())).param_count
        assert len(seen) == count and count >= 50
        by_name = {p.param_id: p for p in seen.values()}
        ctl = by_name["CTL_TYPE"]
        assert ctl.param_type == M.MAV_PARAM_TYPE_INT32
        assert struct.unpack("<i", struct.pack("<f", ctl.param_value))[0] == 2  # byte-wise
        assert by_name["SIM_WIND_N"].param_type == M.MAV_PARAM_TYPE_REAL32

        m.mav.param_request_read_send(1, 1, b"PD_ATT_P", -1)
        assert wait(m, "PARAM_VALUE", 2).param_value == pytest.approx(1.17)
        m.mav.param_request_read_send(1, 1, b"", ctl.param_index)
        assert wait(m, "PARAM_VALUE", 2).param_id == "CTL_TYPE"

        assert param_set(m, "SIM_WIND_N", 1.25).param_value == pytest.approx(1.25)
        wire = struct.unpack("<f", struct.pack("<i", 1))[0]
        echo = param_set(m, "CTL_TYPE", wire, M.MAV_PARAM_TYPE_INT32)
        assert struct.unpack("<i", struct.pack("<f", echo.param_value))[0] == 1
        assert wait(m, "NAMED_VALUE_FLOAT", 3, lambda v: v.name == "CTL_TYPE" and v.value == 1.0) is not None

        # Refused sets: the echo carries the unchanged value, a STATUSTEXT says why.
        assert param_set(m, "SIM_WIND_N", 99.0).param_value == pytest.approx(1.25)
        assert "SIM_WIND_N" in wait(m, "STATUSTEXT", 2, lambda s: "refused" in s.text).text
        assert param_set(m, "SIM_WIND_E", NAN).param_value == 0.0
        bad = struct.unpack("<f", struct.pack("<i", 7))[0]
        echo = param_set(m, "CTL_TYPE", bad, M.MAV_PARAM_TYPE_INT32)
        assert struct.unpack("<i", struct.pack("<f", echo.param_value))[0] == 1
        m.mav.param_set_send(1, 1, b"NO_SUCH_PARAM", 1.0, M.MAV_PARAM_TYPE_REAL32)
        err = wait(m, "PARAM_ERROR", 2)
        assert err is not None and err.param_id == "NO_SUCH_PARAM" and err.error == M.MAV_PARAM_ERROR_DOES_NOT_EXIST
    finally:
        code = veh.stop()
        gcs.close()
    assert code == 0
    saved = json.loads((tmp_path / "params.json").read_text())
    assert saved["CTL_TYPE"] == 1 and saved["SIM_WIND_N"] == 1.25

    gcs, veh = start(tmp_path)  # same parameter file: the values come back
    try:
        gcs.m.mav.param_request_read_send(1, 1, b"CTL_TYPE", -1)
        p = wait(gcs.m, "PARAM_VALUE", 3, lambda p: p.param_id == "CTL_TYPE")
        assert struct.unpack("<i", struct.pack("<f", p.param_value))[0] == 1
        assert wait(gcs.m, "NAMED_VALUE_FLOAT", 3, lambda v: v.name == "WIND_N").value == pytest.approx(1.25)
    finally:
        assert veh.stop() == 0
        gcs.close()


def upload_mission(m, items, mission_type=0, timeout=10.0):
    """pymavlink's mission protocol from the ground side; returns the final MISSION_ACK type."""
    m.mav.mission_count_send(1, 1, len(items), mission_type)
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        msg = wait(m, ["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], 2)
        if msg is None:
            continue
        if msg.get_type() == "MISSION_ACK":
            return msg.type
        m.mav.send(items[msg.seq])
    return None


def download_mission(m, mission_type=0):
    m.mav.mission_request_list_send(1, 1, mission_type)
    count = wait(m, "MISSION_COUNT", 3).count
    out = []
    for seq in range(count):
        m.mav.mission_request_int_send(1, 1, seq, mission_type)
        out.append(wait(m, "MISSION_ITEM_INT", 3, lambda i, s=seq: i.seq == s))
    m.mav.mission_ack_send(1, 1, 0, mission_type)
    return out


def wp(m, seq, north, east, alt, cmd=M.MAV_CMD_NAV_WAYPOINT, p1=0.0):
    home_lat, home_lon = 47.397742, 8.545594
    lat = home_lat + north / 111194.93  # ~ m per degree at R = 6371 km
    lon = home_lon + east / (111194.93 * math.cos(math.radians(home_lat)))
    return m.mav.mission_item_int_encode(
        1,
        1,
        seq,
        M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        cmd,
        0,
        1,
        p1,
        0.3,
        0,
        NAN,
        int(round(lat * 1e7)),
        int(round(lon * 1e7)),
        alt,
        0,
    )


def flight_information(m):
    assert command(m, M.MAV_CMD_REQUEST_MESSAGE, [M.MAVLINK_MSG_ID_FLIGHT_INFORMATION]).result == 0
    return wait(m, "FLIGHT_INFORMATION", 3)


@pytest.mark.parametrize("vehicle", [4.0], indirect=True)
def test_flight_offboard_switch_mission_return(vehicle):
    m, veh = vehicle
    speed = 4.0
    # The offboard-loss timeout raised from 1 s of simulation time (0.25 s of wall time here), so
    # that a busy test machine pausing this script cannot end Offboard early; it still ends it.
    assert param_set(m, "COM_OF_LOSS_T", 3.0).param_value == 3.0
    info = flight_information(m)  # nothing has happened yet: all 0, flight number 0
    assert (info.arming_time_utc, info.takeoff_time_utc, info.landing_time, info.flight_uuid) == (0, 0, 0, 0)
    # Offboard is refused without a setpoint stream; arming works on the ground.
    assert command(m, M.MAV_CMD_DO_SET_MODE, [1, 6, 0]).result == M.MAV_RESULT_DENIED
    assert command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [1]).result == M.MAV_RESULT_ACCEPTED
    assert wait(m, "HEARTBEAT", 3, lambda h: h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED) is not None
    assert command(m, M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, NAN, NAN, NAN, NAN]).result == M.MAV_RESULT_ACCEPTED
    assert wait(m, "EXTENDED_SYS_STATE", 10, lambda e: e.landed_state == M.MAV_LANDED_STATE_IN_AIR) is not None
    assert wait(m, "HEARTBEAT", 15, lambda h: h.custom_mode == PX4_HOLD) is not None
    assert wait_position(m, 0, 0, -2.5, 0.1, 10) is not None
    info = flight_information(m)  # times since boot, whatever the field names say
    assert 0 < info.arming_time_utc < info.takeoff_time_utc < info.time_boot_ms * 1000
    assert (info.landing_time, info.flight_uuid) == (0, 0)

    # Offboard: setpoints already streaming (20 Hz of simulation time), then the mode switch.
    target = (3.0, 2.0, -3.0)
    mask = 0b110111111000  # position only (and yaw ignored)

    def stream(seconds):
        end = time.monotonic() + seconds / speed
        while time.monotonic() < end:
            m.mav.set_position_target_local_ned_send(
                0, 1, 1, M.MAV_FRAME_LOCAL_NED, mask, *target, 0, 0, 0, 0, 0, 0, 0, 0
            )
            time.sleep(0.05 / speed)

    stream(1.0)
    assert command(m, M.MAV_CMD_DO_SET_MODE, [1, 6, 0]).result == M.MAV_RESULT_ACCEPTED
    stream(8.0)
    assert wait_position(m, *target, 0.15, 2) is not None

    # The controller switched in flight, by parameter, while holding the offboard point.
    for ctl in (0, 1, 2):
        wire = struct.unpack("<f", struct.pack("<i", ctl))[0]
        m.mav.param_set_send(1, 1, b"CTL_TYPE", wire, M.MAV_PARAM_TYPE_INT32)
        stream(4.0)
        assert wait(m, "NAMED_VALUE_FLOAT", 2, lambda v, c=ctl: v.name == "CTL_TYPE" and v.value == c) is not None
        worst = 0.0
        for _ in range(20):
            p = wait(m, "LOCAL_POSITION_NED", 1)
            worst = max(worst, math.dist((p.x, p.y, p.z), target))
            att = wait(m, "ATTITUDE", 1)
            assert abs(att.roll) < 0.1 and abs(att.pitch) < 0.1
        stream(0.5)
        assert worst < 0.3

    # The stream stops: the vehicle holds (simulation-time timeout COM_OF_LOSS_T, 3 s here).
    assert wait(m, "STATUSTEXT", 4, lambda s: "Offboard setpoints lost" in s.text) is not None
    assert wait(m, "HEARTBEAT", 3, lambda h: h.custom_mode == PX4_HOLD) is not None

    # A go-to by COMMAND_INT DO_REPOSITION (QGroundControl's), relative altitude.
    lat, lon = 473977420 + 90, 85455940  # ≈ 1 m north
    ack = command_int(m, M.MAV_CMD_DO_REPOSITION, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, [-1, 1, 0, NAN], lat, lon, 4.0)
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert (
        wait(m, "LOCAL_POSITION_NED", 15, lambda p: abs(p.x - 1.0) < 0.2 and abs(p.y) < 0.2 and abs(p.z + 4.0) < 0.2)
        is not None
    )

    # Mission: upload, download back, fly, item by item.
    items = [wp(m, 0, 4.0, 0.0, 3.0), wp(m, 1, 4.0, 4.0, 3.0), wp(m, 2, 0.0, 4.0, 3.0)]
    assert upload_mission(m, items) == M.MAV_MISSION_ACCEPTED
    back = download_mission(m)
    assert [(i.seq, i.command, i.x, i.y, i.z) for i in back] == [(i.seq, i.command, i.x, i.y, i.z) for i in items]
    assert command(m, M.MAV_CMD_MISSION_START, [0, 0]).result == M.MAV_RESULT_ACCEPTED
    reached = []
    end = time.monotonic() + 60 / speed
    while len(reached) < 3 and time.monotonic() < end:
        r = wait(m, "MISSION_ITEM_REACHED", 2)
        if r is not None and r.seq not in reached:
            reached.append(r.seq)
    assert reached == [0, 1, 2]
    p = wait(m, "LOCAL_POSITION_NED", 2)
    assert math.dist((p.x, p.y), (0.0, 4.0)) < 0.4
    assert wait(m, "MISSION_CURRENT", 3, lambda c: c.mission_state == M.MISSION_STATE_COMPLETE) is not None

    # Return: climb/return/land at home, then disarm on its own.
    assert command(m, M.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == M.MAV_RESULT_ACCEPTED
    assert wait(m, "EXTENDED_SYS_STATE", 60 / speed, lambda e: e.landed_state == M.MAV_LANDED_STATE_LANDING)
    assert wait(m, "HEARTBEAT", 90 / speed, lambda h: not h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED) is not None
    p = wait(m, "LOCAL_POSITION_NED", 2)
    assert math.hypot(p.x, p.y) < 0.3 and abs(p.z) < 0.05
    assert wait(m, "EXTENDED_SYS_STATE", 3).landed_state == M.MAV_LANDED_STATE_ON_GROUND
    # A flight: landed after its takeoff, and counted on the disarm (PX4's COM_FLIGHT_UUID).
    after = flight_information(m)
    assert after.arming_time_utc == info.arming_time_utc and after.takeoff_time_utc == info.takeoff_time_utc
    assert info.takeoff_time_utc / 1000 < after.landing_time < after.time_boot_ms
    assert after.flight_uuid == 1


def test_bad_input_changes_nothing_and_the_vehicle_survives(vehicle):
    m, veh = vehicle
    wait(m, "HEARTBEAT", 3)
    addr = next(iter(m.clients))
    sock = m.port

    def raw(data: bytes):
        sock.sendto(data, addr)

    good = m.mav.command_long_encode(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0).pack(m.mav)
    raw(b"\x00\xffnot mavlink at all" * 20)
    raw(good[:-3])  # truncated
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    raw(bytes(bad_crc))
    raw(bytes([0xFD, 200, 0, 0, 1, 255, 190, 0x39, 0x30, 0x00]))  # unknown message id, lying length
    # Addressed to another system: no answer, no arming.
    m.mav.command_long_send(7, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert wait(m, "COMMAND_ACK", 1.0) is None
    # NaN / out-of-range values, commands in the wrong state.
    m.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0, NAN, 0, -2, 0, 0, 0, 0, 0, 0, 0, 0)
    assert wait(m, "STATUSTEXT", 2, lambda s: "setpoint rejected" in s.text) is not None
    assert command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [5]).result == M.MAV_RESULT_DENIED
    assert command(m, M.MAV_CMD_DO_REPOSITION, [NAN, 0, 0, NAN, 47.4, 8.5, 500]).result == M.MAV_RESULT_DENIED
    assert command(m, M.MAV_CMD_DO_SET_MODE, [1, 99, 0]).result == M.MAV_RESULT_DENIED
    assert command(m, M.MAV_CMD_DO_SET_MODE, [NAN, NAN, NAN]).result == M.MAV_RESULT_DENIED
    assert command(m, M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, 0, 0, 0, float("inf")]).result == M.MAV_RESULT_DENIED
    m.mav.set_mode_send(1, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0x7F7F0000)
    assert wait(m, "STATUSTEXT", 2, lambda s: "not available" in s.text) is not None
    m.mav.mission_count_send(1, 1, 1, 0)
    req = wait(m, "MISSION_REQUEST_INT", 2)
    m.mav.mission_item_int_send(1, 1, req.seq, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 31000, 0, 1, 0, 0, 0, 0, 0, 0, 5, 0)
    assert wait(m, "MISSION_ACK", 2).type == M.MAV_MISSION_UNSUPPORTED
    # Nothing changed: still disarmed, no mission, the same mode, and still talking.
    hb = wait(m, "HEARTBEAT", 3)
    assert not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.custom_mode == PX4_HOLD
    assert wait(m, "MISSION_CURRENT", 3).total == 0
    assert veh.proc.poll() is None


def test_fence_and_rally_transfers_like_qgroundcontrol(vehicle):
    m, _ = vehicle
    # QGroundControl downloads mission, fence and rally at connect: empty lists are answers too.
    for mtype in (0, 1, 2):
        m.mav.mission_request_list_send(1, 1, mtype)
        c = wait(m, "MISSION_COUNT", 3, lambda c, t=mtype: c.mission_type == t)
        assert c is not None and c.count == 0
    lat0, lon0 = 473977420, 85455940
    fence = [
        m.mav.mission_item_int_encode(
            1,
            1,
            i,
            M.MAV_FRAME_GLOBAL_INT,
            M.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            0,
            1,
            4,
            0,
            0,
            0,
            lat0 + dy,
            lon0 + dx,
            0,
            1,
        )
        for i, (dx, dy) in enumerate([(-900, -900), (900, -900), (900, 900), (-900, 900)])
    ]
    assert upload_mission(m, fence, mission_type=1) == M.MAV_MISSION_ACCEPTED
    rally = [
        m.mav.mission_item_int_encode(
            1,
            1,
            0,
            M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            M.MAV_CMD_NAV_RALLY_POINT,
            0,
            1,
            0,
            0,
            0,
            0,
            lat0 + 300,
            lon0,
            10.0,
            2,
        )
    ]
    assert upload_mission(m, rally, mission_type=2) == M.MAV_MISSION_ACCEPTED
    got = download_mission(m, 1)
    assert [(i.command, i.x, i.y, i.mission_type) for i in got] == [(i.command, i.x, i.y, 1) for i in fence]
    assert [(i.command, i.x, i.z) for i in download_mission(m, 2)] == [(M.MAV_CMD_NAV_RALLY_POINT, lat0 + 300, 10.0)]
    # A waypoint is not a fence item; the vehicle says which parameter is wrong, keeps the old fence.
    bad = [
        m.mav.mission_item_int_encode(
            1, 1, 0, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, lat0, lon0, 0, 1
        )
    ]
    assert upload_mission(m, bad, mission_type=1) == M.MAV_MISSION_UNSUPPORTED
    assert len(download_mission(m, 1)) == 4
    m.mav.mission_clear_all_send(1, 1, M.MAV_MISSION_TYPE_ALL)
    assert wait(m, "MISSION_ACK", 3).type == M.MAV_MISSION_ACCEPTED
    for mtype in (0, 1, 2):
        m.mav.mission_request_list_send(1, 1, mtype)
        assert wait(m, "MISSION_COUNT", 3, lambda c, t=mtype: c.mission_type == t).count == 0


def test_listen_port_answers_whoever_sends(tmp_path):
    from pymavlink import mavutil

    from tests.vehicle_proc import VehicleProcess, free_udp_port

    port = free_udp_port()
    veh = VehicleProcess(tmp_path, [], extra=["--listen", f"127.0.0.1:{port}", "--out", "127.0.0.1:9"])
    m = mavutil.mavlink_connection(
        f"udpout:127.0.0.1:{port}", source_system=255, source_component=190, dialect="development"
    )
    try:
        hb = None
        end = time.monotonic() + 30
        while hb is None and time.monotonic() < end:
            m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            hb = wait(m, "HEARTBEAT", 1, lambda h: h.type == M.MAV_TYPE_QUADROTOR)
        assert hb is not None
        assert command(m, M.MAV_CMD_REQUEST_MESSAGE, [M.MAVLINK_MSG_ID_AUTOPILOT_VERSION]).result == 0
    finally:
        assert veh.stop() == 0
        m.close()


@pytest.mark.parametrize(
    "content,why",
    [
        ("{not json", "Expecting"),
        ('{"CTL_TYPE": 9}', "CTL_TYPE"),
        ('{"LQR_Q_X": 0, "LQR_Q_Y": 0}', "not asymptotically stable"),
    ],
)
def test_bad_parameter_file_falls_back_to_defaults_and_is_kept(tmp_path, content, why):
    pf = tmp_path / "params.json"
    pf.write_text(content)
    gcs, veh = start(tmp_path, params_file=pf)
    try:
        gcs.m.mav.param_request_read_send(1, 1, b"CTL_TYPE", -1)
        p = wait(gcs.m, "PARAM_VALUE", 3, lambda p: p.param_id == "CTL_TYPE")
        assert struct.unpack("<i", struct.pack("<f", p.param_value))[0] == 2
    finally:
        assert veh.stop() == 0
        gcs.close()
    assert (tmp_path / "params.json.rejected").read_text() == content
    assert why in veh.output()
    assert json.loads(pf.read_text())["CTL_TYPE"] == 2  # a clean file was written at stop


def test_count_runs_several_vehicles_in_one_process(tmp_path):
    from tests.vehicle_proc import Gcs, VehicleProcess

    g = Gcs()
    veh = VehicleProcess(tmp_path, [g.port], extra=["--count", "3"])
    try:
        seen = set()
        end = time.monotonic() + 60
        while len(seen) < 3 and time.monotonic() < end:
            hb = wait(g.m, "HEARTBEAT", 2)
            if hb is not None:
                seen.add(hb.get_srcSystem())
        assert seen == {1, 2, 3}
        g.m.mav.command_long_send(2, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        ack = wait(g.m, "COMMAND_ACK", 3)
        assert ack is not None and ack.get_srcSystem() == 2 and ack.result == 0
        armed = {}
        end = time.monotonic() + 10
        while len(armed) < 3 and time.monotonic() < end:
            hb = wait(g.m, "HEARTBEAT", 2)
            if hb is not None:
                armed[hb.get_srcSystem()] = bool(hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        assert armed == {1: False, 2: True, 3: False}
    finally:
        assert veh.stop() == 0
        g.close()
    assert {p.name for p in tmp_path.glob("params-sys*.json")} == {
        "params-sys1.json",
        "params-sys2.json",
        "params-sys3.json",
    }
