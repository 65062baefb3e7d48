"""Layouts of the estimator's configuration (``EC_*``) and state (``E_*``) arrays.

The estimate itself goes to a separate 12-element array in the plant's layout
(:mod:`sim_bridge.state`), which is all the controllers and the flight logic read.
"""

from __future__ import annotations

from sim_bridge.layout import Layout

# ESTIMATOR_STATUS_FLAGS (MAVLink common.xml).
F_ATTITUDE = 1
F_VELOCITY_HORIZ = 2
F_VELOCITY_VERT = 4
F_POS_HORIZ_REL = 8
F_POS_HORIZ_ABS = 16
F_POS_VERT_ABS = 32
F_CONST_POS_MODE = 128
F_PRED_POS_HORIZ_REL = 256
F_PRED_POS_HORIZ_ABS = 512
F_GPS_GLITCH = 1024
F_ACCEL_ERROR = 2048
ALL_GOOD = (
    F_ATTITUDE
    | F_VELOCITY_HORIZ
    | F_VELOCITY_VERT
    | F_POS_HORIZ_REL
    | F_POS_HORIZ_ABS
    | F_POS_VERT_ABS
    | F_PRED_POS_HORIZ_REL
    | F_PRED_POS_HORIZ_ABS
)

# Estimator modes.
MODE_WAITING = 0  # no attitude yet: waiting for accelerometer and magnetometer samples
MODE_ATTITUDE = 1  # attitude aligned; no GPS yet (position held, constant-position fusion)
MODE_NAV = 2  # GPS-aided navigation

N_ERR = 16  # error states: δθ (3, local frame), δv (3), δp (3), δb_g (3), δb_a (3), δb_baro (1)
I_TH, I_V, I_P, I_BG, I_BA, I_BH = 0, 3, 6, 9, 12, 15
N_BUF = 128  # steps of history for delayed fusion (0.64 s at 5 ms)
BUF_W = 10  # p (3), v (3), q (4)

CONFIG = Layout("estimator config")
_c = CONFIG
EC_TYPE = _c("EKF_TYPE")
EC_HGT_REF = _c("EKF_HGT_REF")
EC_ACC_NOISE = _c("EKF_ACC_NOISE", unit="m/s²/√Hz")
EC_GYR_NOISE = _c("EKF_GYR_NOISE", unit="rad/s/√Hz")
EC_ACC_B_NOISE = _c("EKF_ACC_B_NOISE", unit="m/s³/√Hz")
EC_GYR_B_NOISE = _c("EKF_GYR_B_NOISE", unit="rad/s²/√Hz")
EC_BARO_B_NOISE = _c("EKF_BARO_B_NOISE", unit="m/√s")
EC_GPS_P_NOISE = _c("EKF_GPS_P_NOISE", unit="m")
EC_GPS_Z_NOISE = _c("EKF_GPS_Z_NOISE", unit="m")
EC_GPS_V_NOISE = _c("EKF_GPS_V_NOISE", unit="m/s")
EC_BARO_NOISE = _c("EKF_BARO_NOISE", unit="m")
EC_MAG_NOISE = _c("EKF_MAG_NOISE", unit="µT")
EC_GPS_DELAY = _c("EKF_GPS_DELAY", unit="s")
EC_BARO_DELAY = _c("EKF_BARO_DELAY", unit="s")
EC_MAG_DELAY = _c("EKF_MAG_DELAY", unit="s")
EC_GPS_GATE = _c("EKF_GPS_GATE", unit="σ")
EC_BARO_GATE = _c("EKF_BARO_GATE", unit="σ")
EC_MAG_GATE = _c("EKF_MAG_GATE", unit="σ")
EC_NOAID_TOUT = _c("EKF_NOAID_TOUT", unit="s")
EC_REQ_EPH = _c("EKF_REQ_EPH", unit="m")
EC_REQ_NSATS = _c("EKF_REQ_NSATS")
N_PARAM_SLOTS = _c.size
EC_GRAVITY = _c("gravity", 1, "m/s²", "the flight stack's g")
EC_MAG_FIELD = _c("mag_field", 3, "µT", "expected Earth field at home, local ENU (the flight stack's model)")
EC_ORIGIN_ALT = _c("origin_alt", 1, "m", "altitude AMSL of the local origin")
N_ECONFIG = _c.size

STATE = Layout("estimator state")
_e = STATE
E_MODE = _e("mode", 1, "", "MODE_*")
E_T = _e("time", 1, "s", "time of the last frame")
E_Q = _e("q", 4, "", "attitude quaternion, body FLU → local ENU")
E_V = _e("v", 3, "m/s", "velocity, ENU")
E_P = _e("p", 3, "m", "position, ENU")
E_BG = _e("gyr_bias", 3, "rad/s", "gyroscope bias, body")
E_BA = _e("acc_bias", 3, "m/s²", "accelerometer bias, body")
E_BH = _e("baro_bias", 1, "m", "barometer height bias (baro height − height)")
E_BARO_H = _e("baro_h", 1, "m", "last barometer height above the origin")
E_BARO_SEEN = _e("baro_seen", 1, "", "1 once a barometer sample arrived")
E_BARO_RX_T = _e("baro_rx_t", 1, "s", "arrival of the last barometer sample")
E_GPS_HGT_T = _e("gps_hgt_t", 1, "s", "last GPS height fusion")
E_COV = _e("cov", N_ERR * N_ERR, "", "error covariance, row-major")
E_BUF = _e("buffer", N_BUF * BUF_W, "", "past p, v, q for delayed fusion")
E_BUF_HEAD = _e("buffer_head", 1, "", "next slot of the buffer")
E_BUF_N = _e("buffer_n", 1, "", "filled slots of the buffer")
E_ACC = _e("acc", 3, "m/s²", "last accelerometer sample")
E_GYR = _e("gyr", 3, "rad/s", "last gyroscope sample")
E_ACC_T = _e("acc_t", 1, "s", "time of the last accelerometer sample")
E_GYR_T = _e("gyr_t", 1, "s", "time of the last gyroscope sample")
E_ALIGN_N = _e("align_n", 1, "", "accelerometer samples averaged for alignment")
E_ALIGN_ACC = _e("align_acc", 3, "m/s²", "their sum")
E_MAG_LAST = _e("mag_last", 3, "µT", "last magnetometer sample")
E_MAG_SEEN = _e("mag_seen", 1, "", "1 once a magnetometer sample arrived")
E_GPS_RX_T = _e("gps_rx_t", 1, "s", "time the last GPS solution arrived")
E_GPS_RX_OK_T = _e("gps_fix_since", 1, "s", "since when every GPS solution has had a 3D fix")
E_GPS_OK_T = _e("gps_ok_since", 1, "s", "since when the GPS quality checks pass (-1: failing)")
E_AID_T = _e("aided_t", 1, "s", "last time a GPS velocity or position was fused")
E_GPS_REJ_T = _e("gps_rej_since", 1, "s", "since when GPS has been rejected (-1: not)")
E_BARO_T = _e("baro_t", 1, "s", "last barometer fusion")
E_MAG_T = _e("mag_t", 1, "s", "last magnetometer fusion")
E_FAKE_T = _e("fake_t", 1, "s", "last constant-position fusion")
E_NAV_T = _e("nav_since", 1, "s", "when GPS-aided navigation began")
E_HOLD_P = _e("hold_p", 3, "m", "position held while not navigating")
E_HOLD_T = _e("hold_t", 1, "s", "when the position began to be held after aiding was lost")
E_FLAGS = _e("flags", 1, "", "ESTIMATOR_STATUS_FLAGS")
E_VEL_RATIO = _e("vel_ratio", 1, "", "GPS velocity innovation test ratio")
E_POS_RATIO = _e("pos_ratio", 1, "", "GPS horizontal position test ratio")
E_HGT_RATIO = _e("hgt_ratio", 1, "", "height test ratio (barometer, GPS height)")
E_MAG_RATIO = _e("mag_ratio", 1, "", "magnetometer test ratio")
E_RESETS = _e("resets", 1, "", "position resets to GPS after rejection")
E_FAULTS = _e("faults", 1, "", "numerical faults (each re-aligns the filter)")
E_GOOD = _e("good", 12, "SI", "the last estimate that was valid (held when the filter fails)")
E_RATES = _e("rates", 3, "rad/s", "bias-corrected body rates")
N_ESTATE = _e.size
