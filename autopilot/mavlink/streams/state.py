"""State streams: attitude, position (local, global, GPS), home, HUD."""

from __future__ import annotations

import math

from sim_bridge.state import P_RATE, PHI, PSI, Q_RATE, R_RATE, THETA, VX, VY, VZ, X, Y, Z

from .. import frames
from ..dialect import mavlink as M
from .base import Stream


class Attitude(Stream):
    name, msg_id, rates = "ATTITUDE", M.MAVLINK_MSG_ID_ATTITUDE, (50.0, 100.0)

    def build(self, v):
        x = v.core.est
        roll, pitch, yaw = frames.attitude_to_ned(x[PHI], x[THETA], x[PSI])
        p, q, r = frames.rates_to_frd(x[P_RATE], x[Q_RATE], x[R_RATE])
        return M.MAVLink_attitude_message(v.time_boot_ms, roll, pitch, yaw, p, q, r)


class AttitudeQuaternion(Stream):
    name, msg_id, rates = "ATTITUDE_QUATERNION", M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, (50.0, 50.0)

    def build(self, v):
        x = v.core.est
        roll, pitch, yaw = frames.attitude_to_ned(x[PHI], x[THETA], x[PSI])
        w, qx, qy, qz = frames.quaternion_ned(roll, pitch, yaw)
        p, q, r = frames.rates_to_frd(x[P_RATE], x[Q_RATE], x[R_RATE])
        return M.MAVLink_attitude_quaternion_message(v.time_boot_ms, w, qx, qy, qz, p, q, r, [0.0] * 4)


class LocalPositionNed(Stream):
    name, msg_id, rates = "LOCAL_POSITION_NED", M.MAVLINK_MSG_ID_LOCAL_POSITION_NED, (50.0, 30.0)

    def build(self, v):
        x = v.core.est
        n, e, d = frames.enu_to_ned(x[X], x[Y], x[Z])
        vn, ve, vd = frames.enu_to_ned(x[VX], x[VY], x[VZ])
        return M.MAVLink_local_position_ned_message(v.time_boot_ms, n, e, d, vn, ve, vd)


class GlobalPositionInt(Stream):
    name, msg_id, rates = "GLOBAL_POSITION_INT", M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, (50.0, 50.0)

    def build(self, v):
        x = v.core.est
        lat, lon = v.home.to_global(x[X], x[Y])
        vn, ve, vd = frames.enu_to_ned(x[VX], x[VY], x[VZ])
        hdg = math.degrees(frames.yaw_enu_to_ned(x[PSI])) % 360.0
        return M.MAVLink_global_position_int_message(
            v.time_boot_ms,
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            int(round(v.home.local_z_to_amsl(x[Z]) * 1000)),
            int(round((x[Z] - v.home.home_local()[2]) * 1000)),
            int(round(vn * 100)),
            int(round(ve * 100)),
            int(round(vd * 100)),
            int(round(hdg * 100)) % 36000,
        )


class Altitude(Stream):
    """ALTITUDE: the estimate's height, AMSL, in the local frame (up) and above home; the terrain
    is the world's flat ground (local z 0), so the height above it is the local one; no range
    sensor, so no bottom clearance (NaN). 10 Hz on both links (PX4: 1 Hz to ground stations):
    once QGroundControl has an ALTITUDE it shows its altitudes from it alone, and its fly view
    refreshes at 10 Hz."""

    name, msg_id, rates = "ALTITUDE", M.MAVLINK_MSG_ID_ALTITUDE, (10.0, 10.0)

    def build(self, v):
        z = float(v.core.est[Z])
        amsl = v.home.local_z_to_amsl(z)
        rel = z - v.home.home_local()[2]
        return M.MAVLink_altitude_message(v.time_usec, amsl, amsl, z, rel, z, math.nan)


class GpsGlobalOrigin(Stream):
    """GPS_GLOBAL_ORIGIN, PX4's 0.1 Hz (1 Hz to APIs) and on request (MAVSDK's
    ``get_gps_global_origin``): where the local frame's origin is, degE7 and mm AMSL."""

    name, msg_id, rates = "GPS_GLOBAL_ORIGIN", M.MAVLINK_MSG_ID_GPS_GLOBAL_ORIGIN, (0.1, 1.0)

    def build(self, v):
        lat, lon = v.home.to_global(0.0, 0.0)
        alt = v.home.local_z_to_amsl(0.0)
        return M.MAVLink_gps_global_origin_message(
            int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(alt * 1000)), v.time_usec
        )


class HomePosition(Stream):
    name, msg_id, rates = "HOME_POSITION", M.MAVLINK_MSG_ID_HOME_POSITION, (0.5, 0.5)

    def build(self, v):
        h = v.home
        n, e, d = frames.enu_to_ned(*h.home_local())
        return M.MAVLink_home_position_message(
            int(round(h.lat * 1e7)),
            int(round(h.lon * 1e7)),
            int(round(h.alt * 1000)),
            n,
            e,
            d,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            v.time_usec,
        )


class VfrHud(Stream):
    name, msg_id, rates = "VFR_HUD", M.MAVLINK_MSG_ID_VFR_HUD, (4.0, 10.0)

    def build(self, v):
        x = v.core.est
        gs = math.hypot(x[VX], x[VY])
        hdg = int(round(math.degrees(frames.yaw_enu_to_ned(x[PSI])) % 360.0)) % 360
        thr = int(round(100 * v.throttle))
        return M.MAVLink_vfr_hud_message(gs, gs, hdg, thr, v.home.local_z_to_amsl(x[Z]), x[VZ])
