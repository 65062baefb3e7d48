"""Stick modes (Position, Altitude, Stabilized), attitude and body-rate offboard, manual-control
loss, for every controller, in-process on the real vehicle logic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot.attitude import AttitudeSetpoint, thrust_newtons, thrust_normalised
from autopilot.commander import Mode
from autopilot.params import BY_NAME, ParamStore
from autopilot.setpoints import Setpoint
from autopilot.vehicle import Vehicle

DT = 0.005
HOVER = BY_NAME["MPC_THR_HOVER"].default
KINDS = [0, 1, 2]


def vehicle(kind, **params):
    store = ParamStore(None)
    store.set("CTL_TYPE", kind)
    for k, val in params.items():
        store.set(k, val)
    v = Vehicle(store)
    v.texts = []
    v.commander.notify = lambda sev, text: v.texts.append(text)
    return v


def run(v, seconds, sticks=None, each=None):
    for _ in range(int(round(seconds / DT))):
        if sticks is not None:
            v.commander.manual_input(*sticks)
        if each is not None:
            each(v.core.t)
        v.step()


def airborne(kind, z=5.0, **params):
    v = vehicle(kind, **params)
    assert v.commander.arm() == (True, "armed")
    v.commander.takeoff(z)
    run(v, 14.0)  # LQR's slowest pole (z, Q33 = 1) is at −0.26 rad/s
    assert abs(v.core.truth[2] - z) < 0.05
    return v


@pytest.mark.parametrize("kind", KINDS)
def test_position_sticks_command_velocity_and_centred_holds(kind):
    v = airborne(kind)
    c = v.commander
    c.manual_input(0, 0, 0, 0)
    assert c.set_mode(Mode.POSCTL)[0]
    run(v, 6.0, (1.0, 0.0, 0.0, 0.0))  # full forward stick, facing east
    assert v.core.truth[3] == pytest.approx(10.0, abs=0.1)  # MPC_VEL_MANUAL along the heading
    run(v, 8.0, (0.0, 0.0, 0.0, 0.0))  # centred: brake, then hold
    x0 = v.core.truth[0:3].copy()
    run(v, 5.0, (0.0, 0.0, 0.0, 0.0))
    assert np.linalg.norm(v.core.truth[0:2] - x0[0:2]) < 0.01 and np.linalg.norm(v.core.truth[3:5]) < 0.01
    assert abs(v.core.truth[2] - x0[2]) < 0.1  # LQR's altitude loop (its slowest pole) takes its time
    run(v, 3.0, (0.0, 0.0, 1.0, 0.0))  # full throttle: climb at MPC_Z_VEL_MAX_UP
    assert v.core.truth[5] == pytest.approx(3.0, abs=0.05)
    run(v, 2.0, (0.0, 0.0, 0.0, 1.0))  # full yaw right: clockwise at MPC_MAN_Y_MAX
    assert math.degrees(v.core.truth[11]) == pytest.approx(-150.0, abs=3.0)
    assert c.mode is Mode.POSCTL and not v.core.fault


@pytest.mark.parametrize("kind", KINDS)
def test_altitude_and_stabilized_sticks_command_tilt(kind):
    v = airborne(kind)
    c = v.commander
    c.manual_input(0, 0, 0, 0)
    assert c.set_mode(Mode.ALTCTL)[0]
    z0 = v.core.truth[2]
    run(v, 2.0, (0.5, -0.5, 0.0, 0.0))  # half forward, half left
    assert v.core.truth[7] == pytest.approx(math.radians(35.0) * 0.5, abs=0.02)  # θ = pitch stick × MPC_MAN_TILT_MAX
    assert v.core.truth[6] == pytest.approx(-math.radians(35.0) * 0.5, abs=0.02)
    assert v.core.truth[2] == pytest.approx(z0, abs=0.3)  # altitude held while tilted
    run(v, 5.0, (0.0, 0.0, 0.0, 0.0))
    assert abs(v.core.truth[6]) < 0.01 and abs(v.core.truth[7]) < 0.01
    assert c.set_mode(Mode.STABILIZED)[0]
    z1 = v.core.truth[2]
    run(v, 1.0, (0.0, 0.0, 0.0, 0.0))  # centre throttle is MPC_THR_HOVER: hovers
    assert abs(v.core.truth[5]) < 0.3 and abs(v.core.truth[2] - z1) < 0.3
    run(v, 1.0, (0.0, 0.0, 0.5, 0.0))  # more throttle: climbs
    assert v.core.truth[5] > 0.5
    assert not v.core.fault


def test_stick_modes_need_sticks_to_arm_or_to_switch_in_flight():
    v = vehicle(2)
    c = v.commander
    assert c.mode is Mode.LOITER  # PX4 boots in Hold
    assert c.set_mode(Mode.POSCTL)[0]  # any mode while disarmed
    ok, why = c.arm()
    assert not ok and "manual control" in why
    c.manual_input(0, 0, 0.5, 0)  # throttle above centre in a climb-rate mode
    assert c.arm() == (False, "throttle above centre")
    c.set_mode(Mode.STABILIZED)
    c.manual_input(0, 0, 0.0, 0)
    assert c.arm() == (False, "high throttle (lower it to arm)")
    c.manual_input(0, 0, -1.0, 0)
    assert c.arm()[0]
    c.disarm()
    v2 = airborne(0)
    run(v2, 1.0)  # no sticks ever
    ok, why = v2.commander.set_mode(Mode.ALTCTL)
    assert not ok and v2.commander.mode is Mode.LOITER


@pytest.mark.parametrize(
    "action,mode",
    [(2, Mode.RTL), (3, Mode.LAND), (1, Mode.LOITER), (0, Mode.POSCTL)],
)
def test_manual_control_loss_failsafe(action, mode):
    v = airborne(1, NAV_RCL_ACT=action)
    c = v.commander
    c.manual_input(0, 0, 0, 0)
    assert c.set_mode(Mode.POSCTL)[0]
    run(v, 1.0, (0, 0, 0, 0))
    run(v, 0.6)  # sticks stop: COM_RC_LOSS_T = 0.5 s
    assert c.mode is mode
    assert any("Manual control lost" in t or "manual control lost" in t for t in v.texts)
    assert c.armed and not v.core.fault


def test_no_manual_control_failsafe_for_a_vehicle_armed_without_sticks():
    v = airborne(2)  # armed without sticks, as a MAVSDK script does
    run(v, 2.0)
    assert v.commander.mode is Mode.LOITER and not any("anual control" in t for t in v.texts)


@pytest.mark.parametrize("kind", KINDS)
def test_offboard_attitude_then_rates_then_position_again(kind):
    v = airborne(kind)
    c = v.commander

    def roll(t):
        c.offboard_attitude(AttitudeSetpoint(t, (0.3, 0.0, 0.0), (None, None, None), HOVER))

    roll(v.core.t)
    assert c.set_mode(Mode.OFFBOARD)[0]
    run(v, 1.5, each=roll)
    assert v.core.level == "attitude"
    assert v.core.truth[6] == pytest.approx(0.3, abs=0.01)

    def spin(t):
        c.offboard_attitude(AttitudeSetpoint(t, None, (0.0, 0.0, 1.0), HOVER))

    run(v, 2.0, each=spin)
    assert v.core.truth[11] == pytest.approx(1.0, abs=0.05) and abs(v.core.truth[9]) < 0.05
    here = tuple(v.core.truth[0:3])

    def hold(t):
        c.offboard_setpoint(Setpoint(t, (here[0], here[1], 8.0), yaw=0.0))

    u_before = v.core.u.copy()
    hold(v.core.t)
    v.step()
    assert v.core.level == "position"
    assert abs(v.core.u[0] - u_before[0]) < 0.5  # bumpless: no thrust jump on the switch
    run(v, 20.0, each=hold)
    assert np.linalg.norm(v.core.truth[0:3] - (here[0], here[1], 8.0)) < 0.05
    assert not v.core.fault


def test_thrust_convention_goes_through_the_hover_point(vehicle):
    mg = vehicle.mass * vehicle.gravity
    assert thrust_newtons(0.5, 0.5, vehicle) == pytest.approx(mg)
    assert thrust_newtons(1.0, 0.5, vehicle) == pytest.approx(4 * vehicle.k_f * vehicle.omega_max**2)
    assert thrust_newtons(0.0, 0.3, vehicle) == 0.0 and thrust_newtons(0.3, 0.3, vehicle) == pytest.approx(mg)
    for t in np.linspace(0, 1, 11):
        assert thrust_normalised(thrust_newtons(t, 0.4, vehicle), 0.4, vehicle) == pytest.approx(t)


def cruise_east(v, seconds: float) -> None:
    """Fly offboard at 10 m/s east (paper x), 5 m up, for ``seconds`` of vehicle time."""
    c = v.commander

    def fast(t):
        c.offboard_setpoint(Setpoint(t, (None, None, 5.0), vel=(10.0, 0.0, None), yaw=0.0))

    fast(v.core.t)
    c.set_mode(Mode.OFFBOARD)
    run(v, seconds, each=fast)


def test_hold_brakes_from_speed_and_holds_where_it_stopped():
    v = airborne(2)
    c = v.commander
    cruise_east(v, 8.0)
    assert v.core.truth[3] == pytest.approx(10.0, abs=0.05)
    c.set_mode(Mode.LOITER)
    peak_tilt = 0.0
    for _ in range(int(10 / DT)):
        v.step()
        peak_tilt = max(peak_tilt, abs(v.core.truth[7]))
    x0 = v.core.truth[0:3].copy()
    run(v, 3.0)
    assert np.linalg.norm(v.core.truth[0:3] - x0) < 0.01 and np.linalg.norm(v.core.truth[3:6]) < 0.01
    assert math.degrees(peak_tilt) < 20  # braked within MPC_ACC_HOR (≈ 17°), not flung to the tilt limit
    for _ in range(5):  # asking for Hold again and again keeps the point
        c.set_mode(Mode.LOITER)
        run(v, 0.01)
    run(v, 2.0)
    assert np.linalg.norm(v.core.truth[0:3] - x0) < 0.01


@pytest.mark.parametrize("kind", KINDS)
def test_land_and_return_commanded_at_speed_brake_first(kind):
    """An automatic move never starts from rest while the vehicle moves: Land at 10 m/s brakes
    within the shaping limits, then descends where it stopped."""
    v = airborne(kind)
    c = v.commander
    cruise_east(v, 6.0)
    assert c.land()[0]
    tilt = 0.0
    while c.armed and v.core.t < 200:
        v.step()
        tilt = max(tilt, abs(v.core.truth[6]), abs(v.core.truth[7]))
    assert c.landed and not v.core.fault
    assert math.degrees(tilt) < 20  # braked at MPC_ACC_HOR, not flung to the tilt clamp


def test_com_rc_in_mode_decides_whether_mavlink_sticks_count():
    v = vehicle(2, COM_RC_IN_MODE=4)  # manual control disabled
    assert v.commander.manual_input(0, 0, 0, 0) is False
    assert not v.commander.manual_control_valid()
    assert v.set_param("COM_RC_IN_MODE", 1) == ""
    assert v.commander.manual_input(0, 0, 0, 0) is True and v.commander.manual_control_valid()
