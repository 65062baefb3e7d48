"""Failsafes in simulation time, in-process (the same Vehicle the MAVLink process runs)."""

import pytest

from autopilot.commander import Mode
from autopilot.params import ParamStore
from autopilot.setpoints import Setpoint
from autopilot.vehicle import Vehicle


def vehicle(**params) -> Vehicle:
    st = ParamStore(None)
    for k, v in params.items():
        st.set(k, v)
    return Vehicle(st)


def run(v: Vehicle, seconds: float, until=None):
    for _ in range(int(round(seconds / v.core.dt))):
        v.step()
        if until is not None and until():
            return True
    return until is None


def airborne(v: Vehicle, alt: float = 3.0) -> None:
    assert v.commander.arm()[0]
    v.commander.takeoff(alt)
    assert run(v, 15.0, lambda: v.commander.mode is Mode.LOITER)


def texts(v):
    return [e[1] for e in v.failsafes.events]


def test_link_loss_holds_then_returns_and_lands():
    v = vehicle(NAV_DLL_ACT=2, COM_DL_LOSS_T=3.0, COM_DLL_HOLD_T=2.0)
    airborne(v)
    v.commander.reposition((5.0, 0.0, 3.0))
    v.failsafes.gcs_heartbeat_t = v.core.t  # the ground station was there ...
    t_last = v.core.t
    assert run(v, 10.0, lambda: v.commander.mode is Mode.LOITER and v.failsafes.link_lost_at is not None)
    assert v.failsafes.link_lost_at - t_last == pytest.approx(3.0, abs=0.01)  # simulation time
    assert run(v, 5.0, lambda: v.commander.mode is Mode.RTL)
    assert v.core.t - v.failsafes.link_lost_at == pytest.approx(2.0, abs=0.01)
    assert run(v, 60.0, lambda: not v.commander.armed)
    assert abs(v.core.truth[0]) < 0.3 and abs(v.core.truth[1]) < 0.3
    assert any("link lost" in t for t in texts(v))


def test_link_loss_is_off_by_default_and_needs_a_first_heartbeat():
    v = vehicle()
    airborne(v)
    v.failsafes.gcs_heartbeat_t = v.core.t
    run(v, 30.0)
    assert v.commander.mode is Mode.LOITER and v.commander.armed
    v = vehicle(NAV_DLL_ACT=3)
    airborne(v)
    run(v, 30.0)  # no ground station ever: nothing to lose
    assert v.commander.mode is Mode.LOITER and v.commander.armed


def test_offboard_loss_then_link_loss():
    v = vehicle(NAV_DLL_ACT=3, COM_DL_LOSS_T=4.0, COM_DLL_HOLD_T=1.0)
    airborne(v)
    c = v.commander
    v.failsafes.gcs_heartbeat_t = v.core.t
    for _ in range(50):
        c.offboard_setpoint(Setpoint(v.core.t, (2.0, 2.0, 3.0)))
        v.step()
    assert c.set_mode(Mode.OFFBOARD)[0]
    for k in range(400):  # 2 s of streaming, heartbeats on
        if k % 4 == 0:
            c.offboard_setpoint(Setpoint(v.core.t, (2.0, 2.0, 3.0)))
        v.failsafes.gcs_heartbeat_t = v.core.t
        v.step()
    # Both stop: offboard loss first (1 s) → hold, then the link loss (4 s) → hold → land.
    assert run(v, 2.0, lambda: c.mode is Mode.LOITER)
    assert run(v, 10.0, lambda: c.mode is Mode.LAND)
    assert run(v, 30.0, lambda: not c.armed)


def test_geofence_altitude_and_polygon():
    v = vehicle(GF_MAX_VER_DIST=4.0, GF_ACTION=2)
    airborne(v)
    v.commander.reposition((0.0, 0.0, 6.0))
    assert run(v, 10.0, lambda: v.commander.mode is Mode.RTL)
    assert any("more than 4 m above home" in t for t in texts(v))
    assert run(v, 60.0, lambda: not v.commander.armed)

    v = vehicle(GF_ACTION=1)
    v.failsafes.fence = [("polygon", True, [(-5, -5), (5, -5), (5, 5), (-5, 5)])]
    airborne(v)
    v.commander.reposition((20.0, 0.0, 3.0))  # a go-to through the fence at MPC_XY_CRUISE
    assert run(v, 10.0, lambda: v.failsafes.fence_breached)
    assert v.commander.mode is Mode.LOITER and v.core.truth[0] > 4.5
    run(v, 6.0)
    stop = v.core.truth[0]
    run(v, 3.0)
    # it holds where braking from the breach (5 m/s, MPC_ACC_HOR, MPC_JERK_AUTO) stopped it, short of the go-to
    assert stop < 5.0 + 10.0 and abs(v.core.truth[0] - stop) < 0.01


def test_arming_outside_the_fence_is_refused_with_the_reason():
    v = vehicle()
    said = []
    v.commander.notify = lambda sev, text: said.append(text)
    v.failsafes.fence = [("circle", True, (50.0, 50.0, 10.0))]
    ok, why = v.commander.arm()
    assert not ok and "geofence" in why
    assert any(t.startswith("PreArm: outside the geofence") for t in said)


def test_battery_low_returns_then_critical_lands():
    v = vehicle(BAT_LOW_THR=0.5, BAT_CRIT_THR=0.35)
    airborne(v)
    assert v.set_param("SIM_BAT_DRAIN", 300.0) == ""
    v.commander.reposition((10.0, 0.0, 3.0))
    assert run(v, 60.0, lambda: v.commander.mode is Mode.RTL)
    assert any("battery low" in t for t in texts(v))
    assert run(v, 120.0, lambda: v.commander.mode is Mode.LAND)
    assert any("battery critical" in t for t in texts(v))
    assert run(v, 60.0, lambda: not v.commander.armed)


@pytest.mark.parametrize("act,mode", [(1, Mode.LAND), (0, None)])
def test_flight_envelope_failsafe(act, mode):
    v = vehicle(CTL_TYPE=0, FD_ACT=act, FD_FAIL_TILT=30.0)
    airborne(v)
    # Gains that make the inner loop oscillate with a growing amplitude.
    assert v.set_param("PD_ATT_D", 0.0001) == "" and v.set_param("PD_ATT_P", 60.0) == ""
    assert run(v, 10.0, lambda: v.failsafes.envelope_done)
    if mode is None:
        assert not v.commander.armed and not v.core.motors_on
        assert any("motors cut" in t for t in texts(v))
    else:
        assert v.commander.mode is mode and any("land" in t for t in texts(v))


def test_link_loss_over_mavlink_counts_vehicle_time(tmp_path):
    """A ground station that sends heartbeats at 1 Hz of vehicle time, then goes silent, at 10x."""
    import math
    import struct
    import time

    from tests.mav_helpers import M, command, wait
    from tests.vehicle_proc import start

    gcs, veh = start(tmp_path, speedup=10.0)
    m = gcs.m
    try:
        for name, value in (("NAV_DLL_ACT", 2), ("COM_DL_LOSS_T", 5.0), ("COM_DLL_HOLD_T", 3.0)):
            wire = struct.unpack("<f", struct.pack("<i", value))[0] if isinstance(value, int) else value
            ptype = M.MAV_PARAM_TYPE_INT32 if isinstance(value, int) else M.MAV_PARAM_TYPE_REAL32
            m.mav.param_set_send(1, 1, name.encode(), wire, ptype)
            assert wait(m, "PARAM_VALUE", 2, lambda p, n=name: p.param_id == n) is not None
        assert command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [1]).result == 0
        assert command(m, M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, math.nan, math.nan, math.nan, math.nan]).result == 0
        t_end = time.monotonic() + 3.0  # 30 s of vehicle time with heartbeats every 0.1 s of wall (1 s of vehicle)
        t_seen = 0.0  # vehicle time of the newest message drained: the vehicle's time is at least this
        while time.monotonic() < t_end:
            t_last_hb = t_seen  # the heartbeat about to go arrives at or after this vehicle time
            m.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            time.sleep(0.1)
            while (msg := m.recv_match(blocking=False)) is not None:  # keep the socket drained
                if msg.get_type() == "ATTITUDE":
                    t_seen = msg.time_boot_ms / 1000
        hb = wait(m, "HEARTBEAT", 2)
        assert hb.custom_mode == 0x3040000  # still holding after take-off: the link was fine
        assert wait(m, "STATUSTEXT", 5, lambda s: "link lost: hold" in s.text) is not None
        t_hold = wait(m, "ATTITUDE", 2).time_boot_ms / 1000
        assert wait(m, "STATUSTEXT", 5, lambda s: "link lost: return" in s.text) is not None
        t_ret = wait(m, "ATTITUDE", 2).time_boot_ms / 1000
        # COM_DL_LOSS_T of vehicle time after the last heartbeat: never sooner (t_last_hb is at or before its
        # arrival); later by the time the test took to send it after reading t_last_hb, and the hold's report.
        assert 5.0 - 0.3 <= t_hold - t_last_hb <= 5.0 + 2.5
        assert 3.0 - 0.5 <= t_ret - t_hold <= 3.0 + 0.5  # COM_DLL_HOLD_T of vehicle time
        assert wait(m, "HEARTBEAT", 60, lambda h: not h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED) is not None
    finally:
        assert veh.stop() == 0
        gcs.close()


def test_envelope_failure_cuts_motors_and_the_vehicle_keeps_serving(tmp_path):
    import math
    import struct

    from tests.mav_helpers import M, command, param_set, wait
    from tests.vehicle_proc import start

    gcs, veh = start(tmp_path, speedup=4.0)
    m = gcs.m
    try:
        m.mav.param_set_send(1, 1, b"CTL_TYPE", struct.unpack("<f", struct.pack("<i", 0))[0], M.MAV_PARAM_TYPE_INT32)
        m.mav.param_set_send(1, 1, b"FD_ACT", struct.unpack("<f", struct.pack("<i", 0))[0], M.MAV_PARAM_TYPE_INT32)
        assert command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [1]).result == 0
        assert command(m, M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, math.nan, math.nan, math.nan, math.nan]).result == 0
        assert wait(m, "HEARTBEAT", 20, lambda h: h.custom_mode == 0x3040000) is not None
        param_set(m, "FD_FAIL_TILT", 30.0)
        for name, value in (("PD_ATT_D", 0.0001), ("PD_ATT_P", 60.0)):  # no waiting: the failure comes fast
            m.mav.param_set_send(1, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
        st = wait(m, "STATUSTEXT", 10, lambda s: "Failsafe" in s.text and "motors cut" in s.text)
        assert st is not None and "tilt" in st.text
        assert wait(m, "HEARTBEAT", 5, lambda h: not h.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED) is not None
        assert wait(m, "EXTENDED_SYS_STATE", 30, lambda e: e.landed_state == M.MAV_LANDED_STATE_ON_GROUND)
        assert command(m, M.MAV_CMD_REQUEST_MESSAGE, [148]).result == 0  # still serving
    finally:
        assert veh.stop() == 0
        gcs.close()
