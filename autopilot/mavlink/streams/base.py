"""The base of every telemetry stream, and what the status streams share."""

from __future__ import annotations

from ...commander import Mode
from ..dialect import mavlink as M

_SENSORS = (
    M.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | M.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | M.MAV_SYS_STATUS_SENSOR_3D_MAG
    | M.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | M.MAV_SYS_STATUS_SENSOR_GPS
    | M.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
    | M.MAV_SYS_STATUS_SENSOR_YAW_POSITION
    | M.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
    | M.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | M.MAV_SYS_STATUS_AHRS
    | M.MAV_SYS_STATUS_SENSOR_BATTERY
)
LANDED = {
    "on_ground": M.MAV_LANDED_STATE_ON_GROUND,
    "in_air": M.MAV_LANDED_STATE_IN_AIR,
    "takeoff": M.MAV_LANDED_STATE_TAKEOFF,
    "landing": M.MAV_LANDED_STATE_LANDING,
}
AUTO_MODES = {Mode.LOITER, Mode.TAKEOFF, Mode.MISSION, Mode.RTL, Mode.LAND, Mode.FOLLOW}


class Stream:
    name = ""
    msg_id = -1
    rates = (0.0, 0.0)  # Hz (gcs link, api link)
    count = 1  # messages per send

    def build(self, v):
        """The message to send now, or None for nothing (a subclass gives one or overrides ``messages``)."""
        return None

    def messages(self, v):
        m = self.build(v)
        return [] if m is None else [m]
