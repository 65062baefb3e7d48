"""Sensor, motor, battery and estimator faults in the typical world, in-process (the same
Vehicle the MAVLink process runs): injected into the world, met by the estimator, the health
checks and the failsafes through their effects."""

from __future__ import annotations

import numpy as np
import pytest

from autopilot.commander import Mode
from autopilot.params import ParamStore
from autopilot.vehicle import Vehicle

GYRO, ACCEL, MAG, BARO, GPS, BATTERY, MOTOR, MAVLINK = 0, 1, 2, 3, 4, 100, 101, 105
OK, OFF, STUCK, GARBAGE, WRONG = 0, 1, 2, 3, 4


def typical(**params) -> Vehicle:
    v = Vehicle(ParamStore(None))
    assert v.set_param("SIM_WORLD", 1) == ""
    for k, val in {"CTL_TYPE": 1, "SYS_FAILURE_EN": 1, **params}.items():
        assert v.set_param(k, val) == "", k
    return v


def run(v: Vehicle, seconds: float, until=None, check=None) -> bool:
    for _ in range(int(round(seconds / v.core.dt))):
        v.step()
        if check is not None:
            check(v)
        if until is not None and until():
            return True
    return until is None


def texts(v):
    return [e[1] for e in v.failsafes.events]


def airborne(v, alt=5.0):
    assert run(v, 10.0, lambda: not v.commander.prearm_failures())
    assert v.commander.arm()[0]
    v.commander.takeoff(alt)
    assert run(v, 20.0, lambda: v.commander.mode is Mode.LOITER)


def test_arming_waits_for_the_estimator():
    v = typical()
    fails = v.commander.prearm_failures()
    assert any("estimator not converged" in f for f in fails), fails
    ok, why = v.commander.arm()
    assert not ok and "estimator not converged" in why
    assert run(v, 10.0, lambda: not v.commander.prearm_failures())
    assert v.health.position_valid() and all(v.health.sys_status().values())
    assert v.commander.arm()[0]


def test_gps_loss_dead_reckons_then_lands():
    v = typical(EKF_FAIL_ACT=3)
    airborne(v)
    assert v.inject_failure(GPS, OFF, 0)[0]
    t0 = v.core.t
    assert run(v, 2.0, lambda: "GPS lost" in " ".join(texts(v)))
    # Dead-reckoning: the position estimate is still flown on for EKF_NOAID_TOUT ...
    assert run(v, 10.0, lambda: not v.health.position_valid())
    assert v.core.t - t0 == pytest.approx(5.0, abs=0.5)
    assert not v.health.sys_status()["GPS"]
    run(v, 0.1)
    # ... then the failsafe: land level (no position), the vehicle comes down and disarms.
    assert v.commander.mode is Mode.LAND and v.commander.nav_lost
    assert any("position estimate lost: land" in t for t in texts(v))
    assert v.commander.set_mode(Mode.LOITER) == (False, "no position estimate")
    assert run(v, 30.0, lambda: not v.commander.armed)
    assert v.core.truth[2] == 0.0


def test_gps_loss_can_hold_altitude_and_recovers_when_gps_returns():
    v = typical(EKF_FAIL_ACT=1)
    airborne(v)
    z0 = v.core.truth[2]
    v.inject_failure(GPS, OFF, 0)
    assert run(v, 10.0, lambda: v.commander.nav_lost)
    assert v.commander.mode is Mode.ALTCTL
    run(v, 10.0)
    assert v.commander.armed and abs(v.core.truth[2] - z0) < 1.0  # level, at its altitude
    v.inject_failure(GPS, OK, 0)
    assert run(v, 10.0, lambda: not v.commander.nav_lost)
    assert v.commander.set_mode(Mode.LOITER)[0]


def test_garbage_accelerometer_never_reaches_the_laws_as_nan():
    v = typical()
    airborne(v)
    v.inject_failure(ACCEL, GARBAGE, 0)

    def finite(v):
        assert np.all(np.isfinite(v.core.est)), v.core.est

    run(v, 10.0, check=finite)
    assert not v.health.sys_status()["3D_ACCEL"]
    assert any("estimate lost" in t for t in texts(v))


def test_a_motor_off_is_detected_and_physics_decides():
    v = typical()
    airborne(v, 10.0)
    assert v.inject_failure(MOTOR, OFF, 2) == (True, "motor 2 off")
    run(v, 1.0)
    assert "Motor 2 failure detected" in texts(v)
    assert not v.health.sys_status()["MOTOR_OUTPUTS"]
    run(v, 5.0)
    assert v.core.truth[2] < 5.0  # a quadrotor on three rotors falls
    assert np.all(np.isfinite(v.core.truth))


def test_battery_off_triggers_the_battery_failsafe():
    v = typical()
    airborne(v)
    assert v.inject_failure(BATTERY, OFF, 0)[0]
    run(v, 1.0)
    assert v.commander.mode is Mode.LAND
    assert any("battery critical" in t for t in texts(v))


@pytest.mark.parametrize(
    "unit, ftype, instance, why",
    [
        (7, OFF, 0, "unit 7 not supported"),
        (MOTOR, GARBAGE, 1, "motor: type 'garbage' not supported"),
        (MOTOR, OFF, 5, "instance 5 does not exist"),
        (GPS, OFF, 2, "instance 2 does not exist"),
        (BATTERY, STUCK, 0, "type 'stuck' not supported"),
        (GPS, 9, 0, "failure type 9 unknown"),
    ],
)
def test_unsupported_injections_change_nothing(unit, ftype, instance, why):
    v = typical()
    ok, reason = v.inject_failure(unit, ftype, instance)
    assert not ok and why in reason
    assert v.core.world.failures() == {} and v.battery.fault == 0


def test_baro_and_mag_loss_show_in_health_and_arming():
    v = typical()
    run(v, 5.0)
    v.inject_failure(BARO, OFF, 0)
    v.inject_failure(MAG, OFF, 0)
    run(v, 1.0)
    fails = v.commander.prearm_failures()
    assert "Barometer sensor missing" in fails and "Compass sensor missing" in fails
    h = v.health.sys_status()
    assert not h["ABSOLUTE_PRESSURE"] and not h["3D_MAG"] and h["3D_GYRO"]


SENSOR_UNITS = {GYRO: "3D_GYRO", ACCEL: "3D_ACCEL", MAG: "3D_MAG", BARO: "ABSOLUTE_PRESSURE", GPS: "GPS"}


@pytest.mark.parametrize("unit", list(SENSOR_UNITS), ids=["gyro", "accel", "mag", "baro", "gps"])
def test_every_failure_type_of_every_sensor_in_flight(unit):
    """Each FAILURE_TYPE injected into each sensor while hovering: the process carries on, the
    estimate never reaches the laws as NaN, an 'off' sensor is reported unhealthy, and 'ok'
    brings it back."""
    v = typical()
    airborne(v)
    for ftype in range(1, 8):
        ok, why = v.inject_failure(unit, ftype, 0)
        assert ok, why

        def finite(v):
            assert np.all(np.isfinite(v.core.est))

        run(v, 1.5, check=finite)
        if ftype == OFF:
            assert not v.health.sys_status()[SENSOR_UNITS[unit]]
        assert v.inject_failure(unit, OK, 0)[0]
        run(v, 1.5, check=finite)
        if not v.commander.armed or v.core.truth[2] < 0.5:  # a failure that brought it down
            break
    assert v.core.world.failures() == {}
    run(v, 2.0)
    assert v.health.ok({GYRO: "gyro", ACCEL: "accel", MAG: "mag", BARO: "baro", GPS: "gps"}[unit]), (
        "the sensor is healthy again after 'ok'"
    )


def test_a_sensor_failure_in_the_paper_world_says_the_flight_is_unaffected():
    """EKF_TYPE 0 flies on the true state: a GPS failure cannot move the vehicle, and says so
    (a MAVSDK failure_injection user would otherwise see nothing happen); health still shows it."""
    v = Vehicle(ParamStore(None))
    assert v.set_param("SYS_FAILURE_EN", 1) == ""
    airborne(v)
    ok, said = v.inject_failure(GPS, OFF, 0)
    assert ok and said.startswith("GPS off") and "flight unaffected: EKF_TYPE 0" in said
    run(v, 3.0)
    assert not v.health.sys_status()["GPS"]
    assert v.commander.mode is Mode.LOITER and np.linalg.norm(v.core.truth[:3] - [0.0, 0.0, 5.0]) < 0.01
    assert v.inject_failure(MOTOR, OFF, 2) == (True, "motor 2 off")  # the world's motors are felt: no note
