"""Orbit, ROI and Follow Me in the flight core, in-process (no network): every registered
controller flies an orbit, a reversal on the circle has no step in the reference, an orbit of
a set angle ends in Hold, a mission ROI item sets the heading, Follow Me tracks a target's
altitude and holds when it is lost, and the target estimate refuses what cannot be a fix."""

import math

import numpy as np
import pytest

from autopilot.commander import Mode
from autopilot.controllers import controller_names
from autopilot.controllers.registry import by_name
from autopilot.follow import TargetEstimator, TargetFix
from autopilot.navigator import Nav, NavItem
from autopilot.orbit import YawSlew
from autopilot.params import ParamStore
from autopilot.vehicle import Vehicle
from sim_bridge.state import PSI, VX, VY, X, Y, Z


def airborne(kind: int = 2, alt: float = 5.0) -> Vehicle:
    v = Vehicle(ParamStore(None))
    assert v.set_param("CTL_TYPE", kind) == ""
    c = v.commander
    c.notify = lambda s, t: None
    assert c.arm()[0] and c.takeoff(alt)[0]
    run(v, 3.0 + alt)  # climbs at MPC_Z_VEL_UP, 1 m/s
    assert c.mode is Mode.LOITER
    return v


def run(v: Vehicle, seconds: float, each=None) -> None:
    for _ in range(int(round(seconds / v.core.dt))):
        v.step()
        if each is not None:
            each(v)


@pytest.mark.parametrize("name", controller_names())
def test_every_controller_flies_an_orbit(name):
    v = airborne(by_name(name).kind)
    c = v.commander
    assert c.orbit(6.0, 3.0, 0, (10.0, 0.0), 6.0, None) == (True, "orbit")
    run(v, 15.0)
    radial, tilt = [], []

    def rec(v):
        x = v.core.truth
        radial.append(abs(math.hypot(x[X] - 10.0, x[Y]) - 6.0))
        tilt.append(max(abs(x[6]), abs(x[7])))

    run(v, 15.0, rec)
    assert v.commander.motion.on_circle and not v.core.fault
    # LQI, adaptive and geometric hold the circle to 1 cm; PD 0.56, LQR 0.31, MPC 0.37 m: with no
    # acceleration feed-forward (CTL_ACC_FF 0, the paper's) nor integral action they lag on a circle
    # as on the paper's helix (docs/vehicle.md)
    print(name, "radial error max (m)", round(max(radial), 4))
    assert max(radial) < 0.6, (name, max(radial))
    assert math.degrees(max(tilt)) < 20.0


def test_reversal_on_the_circle_is_smooth_and_an_orbit_of_half_a_turn_ends_in_hold():
    v = airborne()
    c = v.commander
    assert c.orbit(5.0, 2.0, 0, (0.0, 8.0), 5.0, None)[0]
    run(v, 12.0)
    assert c.motion.on_circle
    assert c.orbit(-5.0, None, None, (None, None), None, None)[0]  # same circle, the other way
    assert c.motion.on_circle  # no new approach
    vel, yaw = [], []
    run(v, 8.0, lambda v: (vel.append(np.array(v.core.ref[3:6])), yaw.append(float(v.core.ref[9]))))
    dv = max(float(np.linalg.norm(b - a)) for a, b in zip(vel, vel[1:], strict=False))
    assert dv < 0.01, dv  # 1.5 m/s² × 5 ms: the speed ramps through zero
    dyaw = max(abs(math.remainder(b - a, 2 * math.pi)) for a, b in zip(yaw, yaw[1:], strict=False))
    assert dyaw < math.radians(1.0)
    x = v.core.truth
    # anticlockwise now (negative radius): about the centre (0, 8), the angle grows
    th0 = math.atan2(x[Y] - 8.0, x[X])
    run(v, 1.0)
    x = v.core.truth
    assert math.remainder(math.atan2(x[Y] - 8.0, x[X]) - th0, 2 * math.pi) > 0.2
    # half a turn, then Hold
    assert c.orbit(None, None, None, (None, None), None, math.pi)[0]
    run(v, 5.0 * math.pi / 2.0 + 5.0)
    assert c.mode is Mode.LOITER


def test_orbit_refusals_change_nothing():
    v = airborne()
    c = v.commander
    assert c.orbit(5.0, 2.0, 3, (0.0, 8.0), 5.0, None)[0]
    before = c.motion.spec
    for args, why in (
        ((0.5, None, None, (None, None), None, None), "radius"),
        ((5000.0, None, None, (None, None), None, None), "MC_ORBIT_RAD_MAX"),
        ((5.0, 13.0, None, (None, None), None, None), "MPC_XY_VEL_MAX"),
        ((1.0, 2.0, None, (None, None), None, None), "MPC_ACC_HOR"),
        ((5.0, 2.0, 7, (None, None), None, None), "yaw behaviour"),
        ((5.0, 2.0, None, (None, None), -3.0, None), "altitude"),
        ((5.0, 2.0, None, (None, None), None, -1.0), "orbits"),
    ):
        ok, reason = c.orbit(*args)
        assert not ok and why in reason, (args, reason)
        assert c.mode is Mode.ORBIT and c.motion.spec is before
    v.params.set("GF_MAX_VER_DIST", 10.0)
    ok, reason = c.orbit(None, None, None, (None, None), 20.0, None)
    assert not ok and "geofence" in reason
    # a default speed too fast for a small circle is slowed (PX4), an explicit one refused
    assert c.orbit(1.0, None, None, (None, None), None, None)[0]
    assert abs(c.motion.spec.speed) < math.sqrt(3.0 * 1.0)


def test_mission_roi_item_sets_the_heading_and_yaw_slew_never_steps():
    v = airborne()
    c = v.commander
    items = [
        NavItem(0, Nav.ROI, (30.0, 30.0, 0.0)),
        NavItem(1, Nav.WAYPOINT, (10.0, 0.0, 5.0)),
        NavItem(2, Nav.ROI_NONE),
        NavItem(3, Nav.WAYPOINT, (10.0, 10.0, 5.0), yaw=0.0),
    ]
    c.load_mission(items)
    assert c.set_mode(Mode.MISSION)[0]
    errs, yaws = [], []
    t_start = v.core.t

    def rec(v):
        x = v.core.truth
        yaws.append(float(v.core.ref[9]))
        if c.runner.index == 1 and v.core.t - t_start > 2.0:  # turned to it (45°/s), flying the leg
            errs.append(abs(math.remainder(x[PSI] - math.atan2(30.0 - x[Y], 30.0 - x[X]), 2 * math.pi)))

    run(v, 30.0, rec)
    assert errs and max(errs) < math.radians(3), math.degrees(max(errs))
    dyaw = max(abs(math.remainder(b - a, 2 * math.pi)) for a, b in zip(yaws, yaws[1:], strict=False))
    assert dyaw <= math.radians(float(v.params["MPC_YAWRAUTO_MAX"])) * v.core.dt * 1.01
    assert abs(math.remainder(v.core.truth[PSI], 2 * math.pi)) < math.radians(2)  # item 3's yaw after ROI_NONE
    slew = YawSlew(0.0, 1.0)  # 1 rad/s at most: towards 3 rad it moves 0.1 rad in 0.1 s, then tracks
    slew.step(0.0, 3.0)
    assert slew.step(0.1, 3.0) == (pytest.approx(0.1), 1.0) and not slew.tracking
    assert slew.step(0.2, 0.15, 0.5) == (pytest.approx(0.15), 0.5) and slew.tracking


def test_follow_me_tracks_altitude_and_holds_when_the_target_is_lost():
    v = airborne(alt=10.0)
    c = v.commander
    v.params.set("FLW_TGT_ALT_M", 2)
    v.params.set("FLW_TGT_DST", 4.0)
    assert c.set_mode(Mode.FOLLOW)[0]
    t0 = v.core.t
    nxt = [t0]

    def target(v):
        t = v.core.t
        if t >= nxt[0] and t - t0 < 30.0:
            tau = t - t0
            fix = TargetFix(t, int(1000 * tau) + 1, (2.0 * tau, 5.0, 3.0 + 0.1 * tau), (2.0, 0.0, 0.1))
            assert c.follow_target(fix) == ""
            nxt[0] += 0.2

    run(v, 30.0, target)
    x = v.core.truth
    tau = v.core.t - t0
    assert abs(x[X] - (2.0 * tau - 4.0)) < 0.6 and abs(x[Y] - 5.0) < 0.3
    assert abs(x[Z] - (3.0 + 0.1 * tau + 8.0)) < 0.3  # FLW_TGT_HT above the target's altitude
    assert abs(math.hypot(x[VX], x[VY]) - 2.0) < 0.2
    run(v, 4.0)  # fixes stopped: lost after FLW_TGT_LOSS_T
    assert c.mode is Mode.LOITER


def test_target_estimator_refuses_what_cannot_be_a_fix():
    est = TargetEstimator()
    assert est.offer(TargetFix(0.0, 1000, (0.0, 0.0, 0.0)), 0.1) == ""
    assert "stale" in est.offer(TargetFix(0.1, 900, (1.0, 0.0, 0.0)), 0.1)
    assert "moved" in est.offer(TargetFix(0.2, 1100, (500.0, 0.0, 0.0)), 0.1)
    assert "km from home" in est.offer(TargetFix(0.3, 1200, (20_000.0, 0.0, 0.0)), 0.1)
    assert "not a number" in est.offer(TargetFix(0.4, 1300, (math.nan, 0.0, 0.0)), 0.1)
    assert "velocity" in est.offer(TargetFix(0.5, 1400, (1.0, 0.0, 0.0), (99.0, 0.0, 0.0)), 0.1)
    assert est.rejected == 5 and est.accepted == 1 and est.pos == [0.0, 0.0, 0.0]
    # no timestamp (0, as MAVSDK 4 sends): neither order nor speed judged
    assert est.offer(TargetFix(0.6, 0, (40.0, 0.0, 0.0)), 0.0) == ""
    assert est.pos[0] == pytest.approx(40.0)
    # a sender that restarted (its clock far behind) is taken
    assert est.offer(TargetFix(0.7, 5, (41.0, 0.0, 0.0)), 0.0) == ""


def test_roi_overrides_the_orbit_heading_and_hands_back_without_a_step():
    v = airborne()
    c = v.commander
    assert c.orbit(5.0, 1.5, 0, (0.0, 8.0), 5.0, None)[0]
    run(v, 12.0)
    c.set_roi((20.0, 8.0, 0.0))
    yaws, errs = [], []

    def rec(v):
        x = v.core.truth
        yaws.append(float(v.core.ref[9]))
        errs.append(abs(math.remainder(x[PSI] - math.atan2(8.0 - x[Y], 20.0 - x[X]), 2 * math.pi)))

    run(v, 6.0, rec)
    assert max(errs[-400:]) < math.radians(3)  # facing the ROI, not the centre, while going round
    c.set_roi(None)
    run(v, 6.0, lambda v: yaws.append(float(v.core.ref[9])))
    x = v.core.truth
    assert abs(math.remainder(x[PSI] - math.atan2(8.0 - x[Y], 0.0 - x[X]), 2 * math.pi)) < math.radians(3)
    dyaw = max(abs(math.remainder(b - a, 2 * math.pi)) for a, b in zip(yaws, yaws[1:], strict=False))
    assert dyaw <= math.radians(float(v.params["MPC_YAWRAUTO_MAX"])) * v.core.dt * 1.01


def test_yaw_stick_turns_the_heading_in_an_orbit_with_yaw_behaviour_4():
    v = airborne()
    c = v.commander
    assert c.orbit(5.0, 1.0, 4, (0.0, 8.0), 5.0, None)[0]
    run(v, 12.0)
    assert c.motion.on_circle
    yaw0 = float(v.core.truth[PSI])
    run(v, 2.0)  # no sticks: the heading is held
    assert abs(math.remainder(v.core.truth[PSI] - yaw0, 2 * math.pi)) < math.radians(1)

    def stick(v, yaw):
        assert c.manual_input(0.0, 0.0, 0.0, yaw)

    yaw1 = float(v.core.truth[PSI])
    run(v, 1.0, lambda v: stick(v, 0.6))  # yaw stick right: clockwise, the flight-core heading decreases
    turned = math.remainder(v.core.truth[PSI] - yaw1, 2 * math.pi)
    assert turned < -math.radians(10), math.degrees(turned)
    yaw2 = float(v.core.truth[PSI])
    run(v, 2.0, lambda v: stick(v, 0.0))  # centred: held again
    assert abs(math.remainder(v.core.truth[PSI] - yaw2, 2 * math.pi)) < math.radians(3)
