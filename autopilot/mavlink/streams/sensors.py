"""Sensor streams: HIGHRES_IMU, SCALED_IMU, SCALED_PRESSURE, VIBRATION, GPS_RAW_INT.

They report the samples the world's sensors delivered to the flight stack (the sensor frame,
:mod:`sim_bridge.boundary`): noisy, biased and late in the typical world, ideal in the paper
world. Units as the MAVLink messages define them; body frame FRD.
"""

from __future__ import annotations

import math

from sim_bridge.boundary import (
    S_ACC,
    S_BARO_P,
    S_BARO_TEMP,
    S_GPS_EPH,
    S_GPS_EPV,
    S_GPS_FIX,
    S_GPS_HDOP,
    S_GPS_NSATS,
    S_GPS_POS,
    S_GPS_SACC,
    S_GPS_VDOP,
    S_GPS_VEL,
    S_GYR,
    S_MAG,
)

from ...estimator.ekf import baro_altitude
from .. import frames
from ..dialect import mavlink as M
from .base import Stream

# HIGHRES_IMU.fields_updated: accel, gyro, mag, abs pressure, pressure altitude, temperature.
HIGHRES_FIELDS = 0x7 | 0x38 | 0x1C0 | 0x200 | 0x800 | 0x1000
ACCEL_RANGE = 16.0 * 9.80665  # m/s², the ±16 g MEMS accelerometer of the typical world


def imu_sample(v):
    """(accel, gyro, mag) in FRD (m/s², rad/s, gauss), pressure (Pa), temperature (°C), pressure altitude (m)."""
    s = v.core.sens
    acc = frames.flu_to_frd(s[S_ACC], s[S_ACC + 1], s[S_ACC + 2])
    gyro = frames.flu_to_frd(s[S_GYR], s[S_GYR + 1], s[S_GYR + 2])
    mag = frames.flu_to_frd(s[S_MAG] / 100.0, s[S_MAG + 1] / 100.0, s[S_MAG + 2] / 100.0)  # µT → gauss
    p = float(s[S_BARO_P])
    return acc, gyro, mag, p, float(s[S_BARO_TEMP]) - 273.15, float(baro_altitude(p))


class HighresImu(Stream):
    name, msg_id, rates = "HIGHRES_IMU", M.MAVLINK_MSG_ID_HIGHRES_IMU, (0.0, 50.0)

    def build(self, v):
        acc, gyro, mag, p, temp, alt = imu_sample(v)
        return M.MAVLink_highres_imu_message(
            v.time_usec, *acc, *gyro, *mag, p / 100.0, 0.0, alt, temp, HIGHRES_FIELDS, 0
        )


def _i16(value: float) -> int:
    return max(-32767, min(32767, int(round(value))))


class ScaledImu(Stream):
    name, msg_id, rates = "SCALED_IMU", M.MAVLINK_MSG_ID_SCALED_IMU, (0.0, 0.0)

    def build(self, v):
        acc, gyro, mag, _, temp, _ = imu_sample(v)
        mg = [_i16(a / 9.80665 * 1000.0) for a in acc]
        mrad = [_i16(w * 1000.0) for w in gyro]
        mgauss = [_i16(b * 1000.0) for b in mag]
        return M.MAVLink_scaled_imu_message(v.time_boot_ms, *mg, *mrad, *mgauss, _i16(temp * 100.0) or 1)


class ScaledPressure(Stream):
    name, msg_id, rates = "SCALED_PRESSURE", M.MAVLINK_MSG_ID_SCALED_PRESSURE, (1.0, 1.0)

    def build(self, v):
        s = v.core.sens
        temp = _i16((s[S_BARO_TEMP] - 273.15) * 100.0)
        return M.MAVLink_scaled_pressure_message(v.time_boot_ms, s[S_BARO_P] / 100.0, 0.0, temp, 0)


class Vibration(Stream):
    """Vibration levels (m/s², high-frequency RMS of the accelerometer) and clipping counts.
    The rigid-body world has no source of vibration (its sensor noise is white, below a
    vibration meter's band of interest): the levels are zero. Clipping counts the samples at
    the accelerometer's ±16 g since start (a hard touch-down or a crash)."""

    name, msg_id, rates = "VIBRATION", M.MAVLINK_MSG_ID_VIBRATION, (0.1, 0.5)

    def build(self, v):
        clips = min(v.health.accel_clipping, 0xFFFFFFFF)
        return M.MAVLink_vibration_message(v.time_usec, 0.0, 0.0, 0.0, clips, 0, 0)


class GpsRawInt(Stream):
    """The GPS receiver's last solution. As PX4: eph/epv carry HDOP/VDOP × 100, h_acc/v_acc the
    accuracy in mm; with no solution for 1 s, fix type NO_GPS and unknown values."""

    name, msg_id, rates = "GPS_RAW_INT", M.MAVLINK_MSG_ID_GPS_RAW_INT, (5.0, 10.0)

    def build(self, v):
        s = v.core.sens
        stale = not v.health.present("gps")
        if stale:
            return M.MAVLink_gps_raw_int_message(
                v.time_usec, M.GPS_FIX_TYPE_NO_GPS, 0, 0, 0, 65535, 65535, 65535, 65535, 255
            )
        lat, lon = v.home.to_global(s[S_GPS_POS], s[S_GPS_POS + 1])
        vn, ve, _ = frames.enu_to_ned(s[S_GPS_VEL], s[S_GPS_VEL + 1], s[S_GPS_VEL + 2])
        gs = math.hypot(vn, ve)
        cog = (math.degrees(math.atan2(ve, vn)) % 360.0) if gs > 0.1 else 0.0
        alt = v.home.local_z_to_amsl(s[S_GPS_POS + 2])
        return M.MAVLink_gps_raw_int_message(
            v.time_usec,
            int(s[S_GPS_FIX]),
            int(round(lat * 1e7)),
            int(round(lon * 1e7)),
            int(round(alt * 1000)),
            min(65534, int(round(s[S_GPS_HDOP] * 100))),
            min(65534, int(round(s[S_GPS_VDOP] * 100))),
            int(round(gs * 100)),
            int(round(cog * 100)) % 36000,
            int(s[S_GPS_NSATS]),
            int(round(alt * 1000)),
            int(round(s[S_GPS_EPH] * 1000)),
            int(round(s[S_GPS_EPV] * 1000)),
            int(round(s[S_GPS_SACC] * 1000)),
            0,
            0,
        )
