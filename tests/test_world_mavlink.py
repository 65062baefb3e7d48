"""The typical world over MAVLink, as a ground station sees it: the vehicle as a subprocess
(``--world typical``) on loopback, driven by pymavlink."""

from __future__ import annotations

import struct

import pytest

from tests.mav_helpers import M, command, param_set, wait, wait_text
from tests.vehicle_proc import start

GPS_UNIT, MOTOR_UNIT, MAVLINK_UNIT = 4, 101, 105
OFF, OK, GARBAGE = 1, 0, 3
SENSORS_NEEDED = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
)


def _int(value: int) -> float:
    return struct.unpack("<f", struct.pack("<i", value))[0]


@pytest.fixture
def typical(tmp_path):
    gcs, veh = start(tmp_path, speedup=2.0, extra=["--world", "typical"])
    yield gcs.m, veh
    code = veh.stop()
    gcs.close()
    assert code == 0, veh.output()


def test_typical_world_streams_health_and_estimator(typical):
    m, veh = typical
    st = wait(m, "SYS_STATUS", 10, lambda s: s.onboard_control_sensors_health & SENSORS_NEEDED == SENSORS_NEEDED)
    assert st is not None, "sensors and estimator never reported healthy"
    # The default LQI (the paper's torque weights) is unstable with this world's actuator:
    # arming is refused, and says why; LQR is not, and then every check passes.
    assert not st.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK
    m.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert wait_text(m, "PreArm: LQI unstable with this actuator", 5) is not None
    m.mav.param_set_send(1, 1, b"CTL_TYPE", _int(1), M.MAV_PARAM_TYPE_INT32)
    st = wait(m, "SYS_STATUS", 5, lambda s: s.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)
    assert st is not None
    es = wait(m, "ESTIMATOR_STATUS", 10, lambda e: e.flags & 0x31 == 0x31)  # attitude, horizontal and vertical position
    assert es is not None and 0.0 < es.pos_horiz_accuracy < 3.0
    for name in ("SCALED_PRESSURE", "GPS_RAW_INT"):
        assert wait(m, name, 5) is not None, name
    gps = wait(m, "GPS_RAW_INT", 5)
    assert gps.fix_type == M.GPS_FIX_TYPE_3D_FIX and gps.satellites_visible >= 6 and gps.h_acc > 0
    # IMU, ground truth and odometry are on the API link by default (PX4's onboard profile):
    # a ground station asks for them.
    for msg_id in (M.MAVLINK_MSG_ID_HIGHRES_IMU, M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, M.MAVLINK_MSG_ID_ODOMETRY):
        ack = command(m, M.MAV_CMD_SET_MESSAGE_INTERVAL, [msg_id, 100_000])
        assert ack.result == M.MAV_RESULT_ACCEPTED
    imu = wait(m, "HIGHRES_IMU", 5)
    assert imu is not None and abs(imu.zacc + 9.81) < 0.5  # at rest, FRD: the ground pushes up
    truth = wait(m, "HIL_STATE_QUATERNION", 5)
    odo = wait(m, "ODOMETRY", 5)
    assert truth is not None and odo is not None
    assert odo.frame_id == M.MAV_FRAME_LOCAL_NED and odo.estimator_type == 8 and odo.pose_covariance[0] > 0.0
    assert abs(truth.alt / 1000.0 - 488.0) < 1.0  # on the ground at home


def test_failure_injection_over_mavlink(typical):
    m, veh = typical
    ack = command(m, M.MAV_CMD_INJECT_FAILURE, [GPS_UNIT, OFF, 0])
    assert ack.result == M.MAV_RESULT_DENIED  # SYS_FAILURE_EN is 0 by default, as PX4's
    assert param_set(m, "SYS_FAILURE_EN", _int(1), M.MAV_PARAM_TYPE_INT32) is not None
    ack = command(m, M.MAV_CMD_INJECT_FAILURE, [MOTOR_UNIT, GARBAGE, 1])
    assert ack.result == M.MAV_RESULT_UNSUPPORTED
    ack = command(m, M.MAV_CMD_INJECT_FAILURE, [GPS_UNIT, OFF, 0])
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert wait(m, "GPS_RAW_INT", 5, lambda g: g.fix_type == M.GPS_FIX_TYPE_NO_GPS) is not None
    st = wait(m, "SYS_STATUS", 5, lambda s: not s.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_GPS)
    assert st is not None
    m.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
    assert wait_text(m, "PreArm: GPS missing", 5) is not None
    ack = command(m, M.MAV_CMD_INJECT_FAILURE, [GPS_UNIT, OK, 0])
    assert ack.result == M.MAV_RESULT_ACCEPTED
    assert wait(m, "GPS_RAW_INT", 5, lambda g: g.fix_type == M.GPS_FIX_TYPE_3D_FIX) is not None
    # The link itself: silence, then well again (receiving goes on, so OK is heard).
    ack = command(m, M.MAV_CMD_INJECT_FAILURE, [MAVLINK_UNIT, OFF, 0])
    assert ack.result == M.MAV_RESULT_ACCEPTED
    wait(m, "HEARTBEAT", 0.5)  # drain what was in flight
    assert wait(m, "HEARTBEAT", 3) is None
    m.mav.command_long_send(1, 1, M.MAV_CMD_INJECT_FAILURE, 0, MAVLINK_UNIT, OK, 0, 0, 0, 0, 0)
    assert wait(m, "HEARTBEAT", 5) is not None


def test_world_and_estimator_parameters_refuse_bad_values(typical):
    m, veh = typical
    for name, bad in (("SIM_MOT_TAU", 5.0), ("SIM_GPS_LATENCY", -0.1), ("EKF_GPS_DELAY", 2.0), ("SIM_WIND_TURB", 99.0)):
        before = param_set(m, name, float("nan"))  # non-finite: refused, the echo is the value kept
        assert before is not None
        echo = param_set(m, name, bad)
        assert echo is not None and echo.param_value == pytest.approx(before.param_value), name
    m.mav.param_set_send(1, 1, b"EKF_TYPE", _int(0), M.MAV_PARAM_TYPE_INT32)
    assert wait(m, "PARAM_VALUE", 3, lambda p: p.param_id == "EKF_TYPE") is not None
