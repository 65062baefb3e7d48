"""Estimator streams: ESTIMATOR_STATUS and ODOMETRY (the estimate and its accuracy), and the
world's ground truth as HIL_STATE_QUATERNION (what the estimate is judged against, for scripts
that measure the estimator themselves)."""

from __future__ import annotations

import math

from sim_bridge.state import P_RATE, PHI, PSI, Q_RATE, R_RATE, THETA, VX, VY, VZ, X, Y, Z

from ...estimator import EKF_TRUTH
from ...estimator.layout import (
    E_COV,
    E_FLAGS,
    E_HGT_RATIO,
    E_MAG_RATIO,
    E_POS_RATIO,
    E_RESETS,
    E_VEL_RATIO,
    EC_TYPE,
    I_P,
    I_TH,
    I_V,
    N_ERR,
)
from .. import frames
from ..dialect import mavlink as M
from .base import Stream

ESTIMATOR_TYPE_MOCAP, ESTIMATOR_TYPE_AUTOPILOT = 6, 8  # MAV_ESTIMATOR_TYPE
_DIAG = (0, 6, 11, 15, 18, 20)  # diagonal of a 6×6 upper triangle, row-major (21 floats)


def _var(est, i):
    return float(est[E_COV + i * N_ERR + i])


class EstimatorStatus(Stream):
    name, msg_id, rates = "ESTIMATOR_STATUS", M.MAVLINK_MSG_ID_ESTIMATOR_STATUS, (1.0, 5.0)

    def build(self, v):
        e = v.core.estimator
        est = e.est
        eph, epv = e.pos_accuracy
        return M.MAVLink_estimator_status_message(
            v.time_usec,
            int(est[E_FLAGS]),
            float(est[E_VEL_RATIO]),
            float(est[E_POS_RATIO]),
            float(est[E_HGT_RATIO]),
            float(est[E_MAG_RATIO]),
            0.0,
            0.0,
            float(eph),
            float(epv),
        )


class Odometry(Stream):
    """Position, attitude, velocity (local NED, as PX4 sends it) and rates (body FRD), with
    the diagonal of their covariances; zero with the ideal state sensor."""

    name, msg_id, rates = "ODOMETRY", M.MAVLINK_MSG_ID_ODOMETRY, (0.0, 30.0)

    def build(self, v):
        e = v.core.estimator
        x = v.core.est
        n, east, d = frames.enu_to_ned(x[X], x[Y], x[Z])
        vn, ve, vd = frames.enu_to_ned(x[VX], x[VY], x[VZ])
        roll, pitch, yaw = frames.attitude_to_ned(x[PHI], x[THETA], x[PSI])
        q = frames.quaternion_ned(roll, pitch, yaw)
        p, qr, r = frames.rates_to_frd(x[P_RATE], x[Q_RATE], x[R_RATE])
        pose = [0.0] * 21
        vel = [0.0] * 21
        truth = e.ec[EC_TYPE] == EKF_TRUTH
        if not truth:
            est = e.est
            tilt = 0.5 * (_var(est, I_TH) + _var(est, I_TH + 1))
            pv = (_var(est, I_P + 1), _var(est, I_P), _var(est, I_P + 2), tilt, tilt, _var(est, I_TH + 2))
            vv = (_var(est, I_V + 1), _var(est, I_V), _var(est, I_V + 2), math.nan, math.nan, math.nan)
            for k, i in enumerate(_DIAG):
                pose[i] = pv[k]
                vel[i] = vv[k]
        return M.MAVLink_odometry_message(
            v.time_usec,
            M.MAV_FRAME_LOCAL_NED,
            M.MAV_FRAME_BODY_FRD,
            n, east, d, q, vn, ve, vd, p, qr, r, pose, vel,
            int(e.est[E_RESETS]) & 0xFF,
            ESTIMATOR_TYPE_MOCAP if truth else ESTIMATOR_TYPE_AUTOPILOT,
            100 if truth or v.health.position_valid() else 0,
        )  # fmt: skip


class HilStateQuaternion(Stream):
    """The world's ground truth (not the estimate): attitude, rates, position, velocity and
    the acceleration an ideal accelerometer would read."""

    name, msg_id, rates = "HIL_STATE_QUATERNION", M.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, (0.0, 25.0)

    def build(self, v):
        x = v.core.truth
        roll, pitch, yaw = frames.attitude_to_ned(x[PHI], x[THETA], x[PSI])
        q = frames.quaternion_ned(roll, pitch, yaw)
        p, qr, r = frames.rates_to_frd(x[P_RATE], x[Q_RATE], x[R_RATE])
        lat, lon = v.home.to_global(x[X], x[Y])
        vn, ve, vd = frames.enu_to_ned(x[VX], x[VY], x[VZ])
        ax, ay, az = frames.flu_to_frd(*v.core.world.specific_force())
        g0 = 9.80665
        air = v.core.world.airspeed()
        return M.MAVLink_hil_state_quaternion_message(
            v.time_usec, q, p, qr, r,
            int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(v.home.local_z_to_amsl(x[Z]) * 1000)),
            _i16(vn * 100), _i16(ve * 100), _i16(vd * 100),
            _u16(air * 100), _u16(air * 100),
            _i16(ax / g0 * 1000), _i16(ay / g0 * 1000), _i16(az / g0 * 1000),
        )  # fmt: skip


def _i16(v: float) -> int:
    return max(-32768, min(32767, int(round(v))))


def _u16(v: float) -> int:
    return max(0, min(65535, int(round(v))))
