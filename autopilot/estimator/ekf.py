"""The onboard EKF (``EKF_TYPE`` 1): an error-state extended Kalman filter on the IMU.

States (nominal): attitude quaternion (body FLU → local ENU), velocity and position (ENU),
gyroscope and accelerometer biases (body), barometer height bias. Errors (16):
δθ (attitude, in the local frame), δv, δp, δb_g, δb_a, δb_baro.

* **Prediction**, every step with the IMU sample (at the loop rate): the strapdown
  equations for the nominal state; P ← Φ P Φᵀ + Q with Φ = I + F Δt, where
  δθ̇ = −R δb_g, δv̇ = −[R f]× δθ − R δb_a, δṗ = δv, and the noise of the densities
  ``EKF_GYR_NOISE``, ``EKF_ACC_NOISE`` (white) and ``EKF_*_B_NOISE`` (bias walks).
* **Fusion**, sequential scalar updates, each gated (innovation² > gate² × its variance:
  rejected): magnetometer (3 axes against the expected field at home, ``EKF_MAG_*``),
  barometer height (``EKF_BARO_*``), GPS velocity and position (``EKF_GPS_*``).
* **Latency**: each sample is compared with the estimate of when it was taken, kept in a
  buffer of the last N_BUF steps (``EKF_GPS_DELAY``, ``EKF_BARO_DELAY``, ``EKF_MAG_DELAY``),
  and the correction is applied to the current state (delayed-state fusion; the error
  changes little over a 0.1 s delay, which is what makes this sound).
* **Start**: attitude from the averaged accelerometer and the magnetometer; position held
  (constant-position fusion) until the GPS checks (``EKF_REQ_EPH``, ``EKF_REQ_NSATS``, 3D
  fix) pass for GPS_CHECK_T; then position and velocity from GPS, the barometer bias from
  the first barometer sample.
* **Faults**: a non-finite or exploding state re-aligns the filter (the last valid estimate is
  held, flagged invalid); GPS rejected for ``EKF_NOAID_TOUT`` resets position and velocity
  to GPS; with no GPS fused for ``EKF_NOAID_TOUT`` the horizontal estimate is flagged invalid
  (dead-reckoning on the IMU until then).
"""

from __future__ import annotations

import math

from sim_bridge.boundary import (
    GPS_FIX_3D,
    S_ACC,
    S_ACC_NEW,
    S_BARO_NEW,
    S_BARO_P,
    S_GPS_EPH,
    S_GPS_FIX,
    S_GPS_NEW,
    S_GPS_NSATS,
    S_GPS_POS,
    S_GPS_VEL,
    S_GYR,
    S_GYR_NEW,
    S_MAG,
    S_MAG_NEW,
    S_TIME,
)
from sim_bridge.jit import jit

from .layout import (
    BUF_W,
    E_ACC,
    E_ACC_T,
    E_AID_T,
    E_ALIGN_ACC,
    E_ALIGN_N,
    E_BA,
    E_BARO_H,
    E_BARO_RX_T,
    E_BARO_SEEN,
    E_BARO_T,
    E_BG,
    E_BH,
    E_BUF,
    E_BUF_HEAD,
    E_BUF_N,
    E_COV,
    E_FAKE_T,
    E_FAULTS,
    E_FLAGS,
    E_GOOD,
    E_GPS_HGT_T,
    E_GPS_OK_T,
    E_GPS_REJ_T,
    E_GPS_RX_OK_T,
    E_GPS_RX_T,
    E_GYR,
    E_GYR_T,
    E_HGT_RATIO,
    E_HOLD_P,
    E_HOLD_T,
    E_MAG_LAST,
    E_MAG_RATIO,
    E_MAG_SEEN,
    E_MAG_T,
    E_MODE,
    E_NAV_T,
    E_P,
    E_POS_RATIO,
    E_Q,
    E_RATES,
    E_RESETS,
    E_T,
    E_V,
    E_VEL_RATIO,
    EC_ACC_B_NOISE,
    EC_ACC_NOISE,
    EC_BARO_B_NOISE,
    EC_BARO_DELAY,
    EC_BARO_GATE,
    EC_BARO_NOISE,
    EC_GPS_DELAY,
    EC_GPS_GATE,
    EC_GPS_P_NOISE,
    EC_GPS_V_NOISE,
    EC_GPS_Z_NOISE,
    EC_GRAVITY,
    EC_GYR_B_NOISE,
    EC_GYR_NOISE,
    EC_HGT_REF,
    EC_MAG_DELAY,
    EC_MAG_FIELD,
    EC_MAG_GATE,
    EC_MAG_NOISE,
    EC_NOAID_TOUT,
    EC_ORIGIN_ALT,
    EC_REQ_EPH,
    EC_REQ_NSATS,
    F_ACCEL_ERROR,
    F_ATTITUDE,
    F_CONST_POS_MODE,
    F_GPS_GLITCH,
    F_POS_HORIZ_ABS,
    F_POS_HORIZ_REL,
    F_POS_VERT_ABS,
    F_PRED_POS_HORIZ_ABS,
    F_PRED_POS_HORIZ_REL,
    F_VELOCITY_HORIZ,
    F_VELOCITY_VERT,
    I_BA,
    I_BG,
    I_BH,
    I_P,
    I_TH,
    I_V,
    MODE_ATTITUDE,
    MODE_NAV,
    MODE_WAITING,
    N_BUF,
    N_ERR,
)
from .quat import q_from_euler, q_from_rotvec, q_mul, q_normalised, q_to_euler, q_to_r

HGT_REF_BARO, HGT_REF_GPS = 0, 1
ALIGN_SAMPLES = 20  # accelerometer samples averaged for the initial tilt (0.1 s)
GPS_CHECK_T = 1.0  # s the GPS checks must pass before navigation starts
FAKE_PERIOD = 0.2  # s between constant-position fusions while not navigating
FAKE_NOISE = 0.5  # m and m/s
SENSOR_TIMEOUT = 0.1  # s without an IMU half before the estimate it carries is invalid
AID_RECENT = 1.0  # s: aiding counts as active if fused within this
TILT_SD_MAX = 0.1  # rad: attitude flagged valid below this 1σ tilt
ACC_CLIP = 0.95 * 16.0 * 9.80665  # m/s²: near the ±16 g full scale, a sample is clipping
CLIP_EXCESS = 10.0 * 9.80665  # m/s²: how much a clipping accelerometer may miss (1σ)
COV_MAX = 1e8
MAG_RESET_T = 1.0  # s of rejected magnetometer samples before the attitude is opened up
SD_ATT_RESET = 0.5  # rad: the attitude 1σ it is opened up to
N_SCRATCH = N_ERR * N_ERR + 6 * N_ERR + 18
# Initial standard deviations.
SD_TILT0, SD_YAW0 = 0.02, 0.1  # rad
SD_V0, SD_P0 = 0.5, 1.0  # m/s, m (before GPS: constant-position fusion keeps them bounded)
SD_BG0, SD_BA0, SD_BH0 = 0.01, 0.2, 0.05  # rad/s, m/s², m (the bias is defined at alignment)
# ISA, for the barometer's height (the flight stack's own copy of the standard atmosphere).
_P0, _T0, _LAPSE, _G0, _R_AIR = 101325.0, 288.15, 0.0065, 9.80665, 287.05287


@jit
def baro_altitude(p):
    """ISA altitude AMSL (m) of static pressure ``p`` (Pa)."""
    return _T0 / _LAPSE * (1.0 - (max(p, 1.0) / _P0) ** (_R_AIR * _LAPSE / _G0))


# ---- covariance ----------------------------------------------------------------------------
@jit
def _phi_rows(src, transpose, dst, r, s, dt, col):
    """dst = Φ M, M[k, c] = src[k, c] (or src[c, k] if ``transpose``), Φ = I + F Δt."""
    n = N_ERR
    for c in range(n):
        for k in range(n):
            col[k] = src[c * n + k] if transpose else src[k * n + c]
        for i in range(3):
            th = col[I_TH + i]
            v = col[I_V + i]
            for j in range(3):
                th -= dt * r[3 * i + j] * col[I_BG + j]
                v -= dt * (s[3 * i + j] * col[I_TH + j] + r[3 * i + j] * col[I_BA + j])
            dst[(I_TH + i) * n + c] = th
            dst[(I_V + i) * n + c] = v
            dst[(I_P + i) * n + c] = col[I_P + i] + dt * col[I_V + i]
        for k in range(I_BG, n):
            dst[k * n + c] = col[k]


@jit
def _reset_cov(cov):
    for i in range(N_ERR * N_ERR):
        cov[i] = 0.0
    sd = (SD_TILT0, SD_TILT0, SD_YAW0, SD_V0, SD_V0, SD_V0, SD_P0, SD_P0, SD_P0)
    for i in range(9):
        cov[i * N_ERR + i] = sd[i] ** 2
    for i in range(3):
        cov[(I_BG + i) * N_ERR + I_BG + i] = SD_BG0**2
        cov[(I_BA + i) * N_ERR + I_BA + i] = SD_BA0**2
    cov[I_BH * N_ERR + I_BH] = SD_BH0**2


@jit
def _set_block_1(cov, i, sd):
    """Uncorrelate state i from the rest and give it variance sd²."""
    for j in range(N_ERR):
        cov[i * N_ERR + j] = 0.0
        cov[j * N_ERR + i] = 0.0
    cov[i * N_ERR + i] = sd * sd


@jit
def _set_block(cov, first, sd):
    """Uncorrelate states first..first+2 from the rest and give them variance sd²."""
    for k in range(3):
        i = first + k
        for j in range(N_ERR):
            cov[i * N_ERR + j] = 0.0
            cov[j * N_ERR + i] = 0.0
        cov[i * N_ERR + i] = sd * sd


@jit
def _predict(est, ec, acc, gyr, dt, r, s, scratch, col):
    q0, q1, q2, q3 = est[E_Q], est[E_Q + 1], est[E_Q + 2], est[E_Q + 3]
    wx, wy, wz = gyr[0] - est[E_BG], gyr[1] - est[E_BG + 1], gyr[2] - est[E_BG + 2]
    fx, fy, fz = acc[0] - est[E_BA], acc[1] - est[E_BA + 1], acc[2] - est[E_BA + 2]
    d0, d1, d2, d3 = q_from_rotvec(wx * dt, wy * dt, wz * dt)
    n0, n1, n2, n3 = q_mul(q0, q1, q2, q3, d0, d1, d2, d3)
    est[E_Q], est[E_Q + 1], est[E_Q + 2], est[E_Q + 3] = n0, n1, n2, n3
    q_normalised(est, E_Q)
    # Specific force into the local frame at the mid-step attitude.
    h0, h1, h2, h3 = q_from_rotvec(0.5 * wx * dt, 0.5 * wy * dt, 0.5 * wz * dt)
    m0, m1, m2, m3 = q_mul(q0, q1, q2, q3, h0, h1, h2, h3)
    q_to_r(m0, m1, m2, m3, r)
    ax = r[0] * fx + r[1] * fy + r[2] * fz
    ay = r[3] * fx + r[4] * fy + r[5] * fz
    az = r[6] * fx + r[7] * fy + r[8] * fz
    acc_n = (ax, ay, az - ec[EC_GRAVITY])
    for i in range(3):
        est[E_P + i] += est[E_V + i] * dt + 0.5 * acc_n[i] * dt * dt
        est[E_V + i] += acc_n[i] * dt
    s[0], s[1], s[2] = 0.0, -az, ay
    s[3], s[4], s[5] = az, 0.0, -ax
    s[6], s[7], s[8] = -ay, ax, 0.0
    cov = est[E_COV : E_COV + N_ERR * N_ERR]
    _phi_rows(cov, False, scratch, r, s, dt, col)
    _phi_rows(scratch, True, cov, r, s, dt, col)
    qg = ec[EC_GYR_NOISE] ** 2 * dt
    qa = ec[EC_ACC_NOISE] ** 2 * dt
    if abs(acc[0]) >= ACC_CLIP or abs(acc[1]) >= ACC_CLIP or abs(acc[2]) >= ACC_CLIP:
        qa += (CLIP_EXCESS * dt) ** 2  # clipping: the sample says too little, by an unknown amount
    qbg = ec[EC_GYR_B_NOISE] ** 2 * dt
    qba = ec[EC_ACC_B_NOISE] ** 2 * dt
    for i in range(3):
        cov[(I_TH + i) * N_ERR + I_TH + i] += qg
        cov[(I_V + i) * N_ERR + I_V + i] += qa
        cov[(I_BG + i) * N_ERR + I_BG + i] += qbg
        cov[(I_BA + i) * N_ERR + I_BA + i] += qba
    # The barometer's drift: observed against GPS height with EKF_HGT_REF 1; with the barometer
    # as reference it is not observed, and its growing variance is the height's uncertainty.
    cov[I_BH * N_ERR + I_BH] += ec[EC_BARO_B_NOISE] ** 2 * dt


# ---- fusion -----------------------------------------------------------------------------
@jit
def _innov_var(cov, h, r_var):
    """H P Hᵀ + R for a dense row ``h``."""
    s = r_var
    for i in range(N_ERR):
        if h[i] != 0.0:
            acc = 0.0
            for j in range(N_ERR):
                if h[j] != 0.0:
                    acc += cov[i * N_ERR + j] * h[j]
            s += h[i] * acc
    return s


@jit
def _fuse(cov, h, innov, r_var, dx, pht):
    """One scalar update with row ``h``: dx += K y (y net of dx already applied), P -= K H P."""
    n = N_ERR
    y = innov
    for i in range(n):
        if h[i] != 0.0:
            y -= h[i] * dx[i]
    s = r_var
    for i in range(n):
        acc = 0.0
        for j in range(n):
            if h[j] != 0.0:
                acc += cov[i * n + j] * h[j]
        pht[i] = acc
    for i in range(n):
        if h[i] != 0.0:
            s += h[i] * pht[i]
    if not s > 0.0:
        return
    for i in range(n):
        k = pht[i] / s
        dx[i] += k * y
        for j in range(n):
            cov[i * n + j] -= k * pht[j]


@jit
def _inject(est, dx):
    """Move the error estimate ``dx`` into the nominal state and clear it."""
    d0, d1, d2, d3 = q_from_rotvec(dx[I_TH], dx[I_TH + 1], dx[I_TH + 2])
    n = q_mul(d0, d1, d2, d3, est[E_Q], est[E_Q + 1], est[E_Q + 2], est[E_Q + 3])
    for i in range(4):
        est[E_Q + i] = n[i]
    q_normalised(est, E_Q)
    for i in range(3):
        est[E_V + i] += dx[I_V + i]
        est[E_P + i] += dx[I_P + i]
        est[E_BG + i] += dx[I_BG + i]
        est[E_BA + i] += dx[I_BA + i]
    est[E_BH] += dx[I_BH]
    for i in range(N_ERR):
        dx[i] = 0.0


@jit
def _symmetrise(cov):
    for i in range(N_ERR):
        for j in range(i + 1, N_ERR):
            a = 0.5 * (cov[i * N_ERR + j] + cov[j * N_ERR + i])
            cov[i * N_ERR + j] = a
            cov[j * N_ERR + i] = a


@jit
def _past(est, delay, dt):
    """Offset in the buffer of the state ``delay`` seconds ago (the oldest if not that old)."""
    n = int(math.floor(delay / dt + 0.5))
    filled = int(est[E_BUF_N])
    if n > filled - 1:
        n = filled - 1
    if n < 0:
        n = 0
    k = (int(est[E_BUF_HEAD]) - 1 - n) % N_BUF
    return E_BUF + k * BUF_W


@jit
def _push(est):
    k = int(est[E_BUF_HEAD])
    o = E_BUF + k * BUF_W
    for i in range(3):
        est[o + i] = est[E_P + i]
        est[o + 3 + i] = est[E_V + i]
    for i in range(4):
        est[o + 6 + i] = est[E_Q + i]
    est[E_BUF_HEAD] = (k + 1) % N_BUF
    est[E_BUF_N] = min(est[E_BUF_N] + 1.0, float(N_BUF))


@jit
def _axis_row(h, index, value):
    for i in range(N_ERR):
        h[i] = 0.0
    h[index] = value


@jit
def _fuse_group(cov, rows, innovs, rvars, n, gate, dx, pht):
    """Fuse ``n`` scalar measurements as one group: all are rejected if any fails its gate.
    Returns the largest test ratio √(y² / (gate² S))."""
    worst = 0.0
    for k in range(n):
        s = _innov_var(cov, rows[k], rvars[k])
        ratio = math.sqrt(innovs[k] ** 2 / (gate * gate * s)) if s > 0.0 else 1e9
        worst = max(worst, ratio)
    if worst > 1.0:
        return worst
    for k in range(n):
        _fuse(cov, rows[k], innovs[k], rvars[k], dx, pht)
    return worst


@jit
def _fuse_mag(est, ec, sens, dt, rows, dx, pht, r):
    o = _past(est, ec[EC_MAG_DELAY], dt)
    q_to_r(est[o + 6], est[o + 7], est[o + 8], est[o + 9], r)
    mx, my, mz = ec[EC_MAG_FIELD], ec[EC_MAG_FIELD + 1], ec[EC_MAG_FIELD + 2]
    innovs = [0.0, 0.0, 0.0]
    rm = ec[EC_MAG_NOISE] ** 2
    rvars = [rm, rm, rm]
    # [m]× rows.
    mc = ((0.0, -mz, my), (mz, 0.0, -mx), (-my, mx, 0.0))
    for i in range(3):
        pred = r[i] * mx + r[3 + i] * my + r[6 + i] * mz  # (Rᵀ m)_i
        innovs[i] = sens[S_MAG + i] - pred
        row = rows[i]
        for j in range(N_ERR):
            row[j] = 0.0
        for j in range(3):  # H_θ = Rᵀ [m]×
            row[I_TH + j] = r[i] * mc[0][j] + r[3 + i] * mc[1][j] + r[6 + i] * mc[2][j]
    cov = est[E_COV : E_COV + N_ERR * N_ERR]
    ratio = _fuse_group(cov, rows, innovs, rvars, 3, ec[EC_MAG_GATE], dx, pht)
    est[E_MAG_RATIO] = ratio
    if ratio <= 1.0:
        _inject(est, dx)
        est[E_MAG_T] = est[E_T]
    elif est[E_T] - est[E_MAG_T] > MAG_RESET_T:
        # Rejected for too long: the attitude is what is wrong (after a tumble, say), not the
        # field. Widen its uncertainty so the next samples correct it (PX4 resets its yaw).
        _set_block(cov, I_TH, SD_ATT_RESET)
        est[E_MAG_T] = est[E_T]
        est[E_RESETS] += 1.0


@jit
def _fuse_baro(est, ec, sens, dt, rows, dx, pht):
    """Barometer height: the height reference (PX4's default, EKF2_HGT_REF baro), with its
    bias against GPS height estimated slowly (``EKF_BARO_B_NOISE``)."""
    h = est[E_BARO_H]
    o = _past(est, ec[EC_BARO_DELAY], dt)
    row = rows[0]
    _axis_row(row, I_P + 2, 1.0)
    row[I_BH] = 1.0
    innovs = [h - (est[o + 2] + est[E_BH]), 0.0, 0.0]
    rvars = [ec[EC_BARO_NOISE] ** 2, 1.0, 1.0]
    cov = est[E_COV : E_COV + N_ERR * N_ERR]
    ratio = _fuse_group(cov, rows, innovs, rvars, 1, ec[EC_BARO_GATE], dx, pht)
    est[E_HGT_RATIO] = ratio
    if ratio <= 1.0:
        _inject(est, dx)
        est[E_BARO_T] = est[E_T]
    elif est[E_T] - est[E_BARO_T] > ec[EC_NOAID_TOUT]:
        # Rejected for too long: reset the height to the barometer (as PX4 does).
        est[E_P + 2] += h - (est[o + 2] + est[E_BH])
        _set_block_1(cov, I_P + 2, ec[EC_BARO_NOISE])
        est[E_BARO_T] = est[E_T]
        est[E_RESETS] += 1.0


@jit
def _gps_good(ec, sens):
    return (
        sens[S_GPS_FIX] >= GPS_FIX_3D
        and sens[S_GPS_NSATS] >= ec[EC_REQ_NSATS]
        and sens[S_GPS_EPH] <= ec[EC_REQ_EPH]
        and math.isfinite(sens[S_GPS_POS])
        and math.isfinite(sens[S_GPS_VEL])
    )


@jit
def _start_nav(est, ec, sens):
    """Position and velocity from the GPS solution (carried forward over its delay)."""
    d = ec[EC_GPS_DELAY]
    for i in range(3):
        est[E_V + i] = sens[S_GPS_VEL + i]
    for i in range(2):  # the height stays the barometer's
        est[E_P + i] = sens[S_GPS_POS + i] + sens[S_GPS_VEL + i] * d
    cov = est[E_COV : E_COV + N_ERR * N_ERR]
    _set_block(cov, I_V, max(ec[EC_GPS_V_NOISE], 0.05))
    for i in range(2):
        _set_block_1(cov, I_P + i, max(ec[EC_GPS_P_NOISE], 0.1))
    # Re-fill the history with the new position so delayed samples compare against it.
    for k in range(N_BUF):
        o = E_BUF + k * BUF_W
        for i in range(3):
            est[o + i] = est[E_P + i]
            est[o + 3 + i] = est[E_V + i]


@jit
def _fuse_gps(est, ec, sens, dt, rows, dx, pht):
    t = est[E_T]
    est[E_GPS_RX_T] = t
    good = _gps_good(ec, sens)
    if sens[S_GPS_FIX] < GPS_FIX_3D:
        est[E_GPS_RX_OK_T] = t  # (re)starts the fix's count
    if good:
        if est[E_GPS_OK_T] < 0.0:
            est[E_GPS_OK_T] = t
    else:
        est[E_GPS_OK_T] = -1.0
    if est[E_MODE] == MODE_ATTITUDE:
        if good and t - est[E_GPS_OK_T] >= GPS_CHECK_T:
            _start_nav(est, ec, sens)
            est[E_MODE] = MODE_NAV
            est[E_NAV_T] = t
            est[E_AID_T] = t
        return
    if sens[S_GPS_FIX] < GPS_FIX_3D:
        return
    if t - est[E_AID_T] > ec[EC_NOAID_TOUT]:
        # GPS back after the position was lost: the fix suffices in flight (the quality checks,
        # EKF_REQ_*, are for starting to navigate); one solution past its delay, then reset.
        if t - est[E_GPS_RX_OK_T] >= GPS_CHECK_T:
            _start_nav(est, ec, sens)
            est[E_AID_T] = t
            est[E_RESETS] += 1.0
        return
    o = _past(est, ec[EC_GPS_DELAY], dt)
    cov = est[E_COV : E_COV + N_ERR * N_ERR]
    gate = ec[EC_GPS_GATE]
    # Velocity, three axes as one group.
    innovs = [0.0, 0.0, 0.0]
    rv = ec[EC_GPS_V_NOISE] ** 2
    rvars = [rv, rv, rv]
    for i in range(3):
        _axis_row(rows[i], I_V + i, 1.0)
        innovs[i] = sens[S_GPS_VEL + i] - est[o + 3 + i]
    r_vel = _fuse_group(cov, rows, innovs, rvars, 3, gate, dx, pht)
    # Horizontal position as a pair, then height.
    rp = ec[EC_GPS_P_NOISE] ** 2
    for i in range(2):
        _axis_row(rows[i], I_P + i, 1.0)
        innovs[i] = sens[S_GPS_POS + i] - est[o + i]
    r_pos = _fuse_group(cov, rows, innovs, [rp, rp, rp], 2, gate, dx, pht)
    r_hgt = 0.0
    # GPS height: the reference (EKF_HGT_REF 1), or the fallback while the barometer is silent.
    if ec[EC_HGT_REF] == HGT_REF_GPS or t - est[E_BARO_RX_T] > AID_RECENT:
        _axis_row(rows[0], I_P + 2, 1.0)
        innovs[0] = sens[S_GPS_POS + 2] - est[o + 2]
        r_hgt = _fuse_group(cov, rows, innovs, [ec[EC_GPS_Z_NOISE] ** 2, 1.0, 1.0], 1, gate, dx, pht)
        if r_hgt <= 1.0:
            est[E_GPS_HGT_T] = t
    _inject(est, dx)
    est[E_VEL_RATIO] = r_vel
    est[E_POS_RATIO] = r_pos
    if r_hgt > est[E_HGT_RATIO]:  # the barometer's own ratio otherwise
        est[E_HGT_RATIO] = r_hgt
    if r_vel <= 1.0 or r_pos <= 1.0:
        est[E_AID_T] = t
    if r_vel <= 1.0 and r_pos <= 1.0:
        est[E_GPS_REJ_T] = -1.0
    else:
        if est[E_GPS_REJ_T] < 0.0:
            est[E_GPS_REJ_T] = t
        if t - est[E_GPS_REJ_T] > ec[EC_NOAID_TOUT]:
            _start_nav(est, ec, sens)  # rejected for too long: trust the GPS again
            est[E_RESETS] += 1.0
            est[E_GPS_REJ_T] = -1.0
            est[E_AID_T] = t


@jit
def _fuse_fake(est, ec, rows, dx, pht):
    """While not navigating: hold position and zero velocity loosely (PX4's constant position)."""
    cov = est[E_COV : E_COV + N_ERR * N_ERR]
    rv = FAKE_NOISE**2
    innovs = [0.0, 0.0, 0.0]
    for i in range(3):
        _axis_row(rows[i], I_V + i, 1.0)
        innovs[i] = -est[E_V + i]
    _fuse_group(cov, rows, innovs, [rv, rv, rv], 3, 1e6, dx, pht)
    for i in range(2):  # the barometer holds the height
        _axis_row(rows[i], I_P + i, 1.0)
        innovs[i] = est[E_HOLD_P + i] - est[E_P + i]
    _fuse_group(cov, rows, innovs, [rv, rv, rv], 2, 1e6, dx, pht)
    _inject(est, dx)


# ---- the step ---------------------------------------------------------------------------
@jit
def ekf_reset(est):
    """Back to waiting for alignment (the held estimate and counters are kept)."""
    est[E_MODE] = MODE_WAITING
    est[E_ALIGN_N] = 0.0
    for i in range(3):
        est[E_ALIGN_ACC + i] = 0.0
    est[E_BUF_N] = 0.0
    est[E_GPS_OK_T] = -1.0
    est[E_GPS_REJ_T] = -1.0


@jit
def _align(est, ec):
    """Attitude from the mean specific force (tilt) and the last magnetometer sample (heading)."""
    n = est[E_ALIGN_N]
    fx, fy, fz = est[E_ALIGN_ACC] / n, est[E_ALIGN_ACC + 1] / n, est[E_ALIGN_ACC + 2] / n
    phi = math.atan2(fy, fz)
    theta = math.atan2(-fx, math.sqrt(fy * fy + fz * fz))
    # Magnetometer into the level frame: m_l = Ry(θ) Rx(φ) m_b; ψ = angle(m_local) − angle(m_l).
    mx, my, mz = est[E_MAG_LAST], est[E_MAG_LAST + 1], est[E_MAG_LAST + 2]
    cph, sph, cth, sth = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    y1 = cph * my - sph * mz
    z1 = sph * my + cph * mz
    x2 = cth * mx + sth * z1
    psi = math.atan2(ec[EC_MAG_FIELD + 1], ec[EC_MAG_FIELD]) - math.atan2(y1, x2)
    q = q_from_euler(phi, theta, psi)
    for i in range(4):
        est[E_Q + i] = q[i]
    # Height: where the vehicle is told it starts (0: on the ground at the origin, as PX4
    # assumes); the barometer's reading there is its bias.
    est[E_BH] = est[E_BARO_H] - est[E_P + 2]
    est[E_BARO_T] = est[E_T]
    for i in range(3):
        est[E_V + i] = 0.0
        est[E_HOLD_P + i] = est[E_P + i]
        est[E_BG + i] = 0.0
        est[E_BA + i] = 0.0
    cov = est[E_COV : E_COV + N_ERR * N_ERR]
    _reset_cov(cov)
    # The bias is one barometer sample's reading at the start: as uncertain as that sample.
    cov[I_BH * N_ERR + I_BH] = max(SD_BH0, ec[EC_BARO_NOISE]) ** 2
    est[E_MODE] = MODE_ATTITUDE
    est[E_FAKE_T] = est[E_T]


@jit
def _healthy(est):
    for i in range(E_Q, E_BH + 1):
        if not math.isfinite(est[i]):
            return False
    for i in range(N_ERR):
        d = est[E_COV + i * N_ERR + i]
        if not (d >= 0.0 and d < COV_MAX):
            return False
    return True


@jit
def ekf_step(sens, ec, est, xhat, dt, scratch):
    """One step of the filter on the sensor frame ``sens``; the estimate into ``xhat``.

    ``scratch``: work space of N_SCRATCH floats.
    """
    t = sens[S_TIME]
    est[E_T] = t
    if sens[S_ACC_NEW] != 0.0:
        for i in range(3):
            est[E_ACC + i] = sens[S_ACC + i]
        est[E_ACC_T] = t
    if sens[S_GYR_NEW] != 0.0:
        for i in range(3):
            est[E_GYR + i] = sens[S_GYR + i]
        est[E_GYR_T] = t
    if sens[S_MAG_NEW] != 0.0:
        for i in range(3):
            est[E_MAG_LAST + i] = sens[S_MAG + i]
        est[E_MAG_SEEN] = 1.0
    if sens[S_BARO_NEW] != 0.0:
        est[E_BARO_H] = baro_altitude(sens[S_BARO_P]) - ec[EC_ORIGIN_ALT]
        est[E_BARO_SEEN] = 1.0
        est[E_BARO_RX_T] = t
    acc_fresh = t - est[E_ACC_T] <= SENSOR_TIMEOUT
    gyr_fresh = t - est[E_GYR_T] <= SENSOR_TIMEOUT
    n2 = N_ERR * N_ERR
    work = scratch[0:n2]
    dx = scratch[n2 : n2 + N_ERR]
    pht = scratch[n2 + N_ERR : n2 + 2 * N_ERR]
    rows = (
        scratch[n2 + 2 * N_ERR : n2 + 3 * N_ERR],
        scratch[n2 + 3 * N_ERR : n2 + 4 * N_ERR],
        scratch[n2 + 4 * N_ERR : n2 + 5 * N_ERR],
    )
    r = scratch[n2 + 5 * N_ERR : n2 + 5 * N_ERR + 9]
    s = scratch[n2 + 5 * N_ERR + 9 : n2 + 5 * N_ERR + 18]
    col = scratch[n2 + 5 * N_ERR + 18 : n2 + 6 * N_ERR + 18]
    mode = est[E_MODE]
    if mode == MODE_WAITING:
        if sens[S_ACC_NEW] != 0.0 and abs(sens[S_ACC + 2]) < ACC_CLIP:
            for i in range(3):
                est[E_ALIGN_ACC + i] += sens[S_ACC + i]
            est[E_ALIGN_N] += 1.0
        if est[E_ALIGN_N] >= ALIGN_SAMPLES and est[E_MAG_SEEN] != 0.0 and est[E_BARO_SEEN] != 0.0 and gyr_fresh:
            _align(est, ec)
    else:
        if acc_fresh and gyr_fresh:
            _predict(est, ec, est[E_ACC : E_ACC + 3], est[E_GYR : E_GYR + 3], dt, r, s, work, col)
        _push(est)
        if sens[S_MAG_NEW] != 0.0:
            _fuse_mag(est, ec, sens, dt, rows, dx, pht, r)
        if sens[S_BARO_NEW] != 0.0:
            _fuse_baro(est, ec, sens, dt, rows, dx, pht)
        if sens[S_GPS_NEW] != 0.0:
            _fuse_gps(est, ec, sens, dt, rows, dx, pht)
        if est[E_MODE] == MODE_NAV and t - est[E_AID_T] > ec[EC_NOAID_TOUT]:
            # Dead-reckoning past its limit: hold the position where it ended (PX4's fake
            # position fusion), so velocity and tilt stay bounded until GPS returns.
            if est[E_HOLD_T] < est[E_AID_T]:
                est[E_HOLD_T] = t
                for i in range(2):
                    est[E_HOLD_P + i] = est[E_P + i]
            if t - est[E_FAKE_T] >= FAKE_PERIOD:
                _fuse_fake(est, ec, rows, dx, pht)
                est[E_FAKE_T] = t
        if est[E_MODE] == MODE_ATTITUDE and t - est[E_FAKE_T] >= FAKE_PERIOD:
            _fuse_fake(est, ec, rows, dx, pht)
            est[E_FAKE_T] = t
        _symmetrise(est[E_COV : E_COV + n2])
        if not _healthy(est):
            est[E_FAULTS] += 1.0
            ekf_reset(est)
    _output(est, ec, xhat, acc_fresh, gyr_fresh)


@jit
def _output(est, ec, xhat, acc_fresh, gyr_fresh):
    t = est[E_T]
    mode = est[E_MODE]
    flags = 0
    if mode != MODE_WAITING:
        phi, theta, psi = q_to_euler(est[E_Q], est[E_Q + 1], est[E_Q + 2], est[E_Q + 3])
        for i in range(3):
            xhat[i] = est[E_P + i]
            xhat[3 + i] = est[E_V + i]
            est[E_RATES + i] = est[E_GYR + i] - est[E_BG + i]
            xhat[9 + i] = est[E_RATES + i]
        xhat[6], xhat[7], xhat[8] = phi, theta, psi
        tilt_var = est[E_COV] + est[E_COV + N_ERR + 1]
        if gyr_fresh and tilt_var < TILT_SD_MAX**2:
            flags |= F_ATTITUDE
        since_aid = t - est[E_AID_T]
        navigating = mode == MODE_NAV and since_aid <= ec[EC_NOAID_TOUT]
        if not navigating:
            flags |= F_CONST_POS_MODE
        if acc_fresh and flags & F_ATTITUDE:
            if navigating:
                flags |= F_VELOCITY_HORIZ | F_POS_HORIZ_REL | F_POS_HORIZ_ABS
                if since_aid <= AID_RECENT:
                    flags |= F_PRED_POS_HORIZ_REL | F_PRED_POS_HORIZ_ABS
            if t - max(est[E_BARO_T], est[E_GPS_HGT_T]) <= AID_RECENT:  # a height fused lately
                flags |= F_VELOCITY_VERT | F_POS_VERT_ABS
        if est[E_GPS_REJ_T] >= 0.0:
            flags |= F_GPS_GLITCH
    if abs(est[E_ACC]) > ACC_CLIP or abs(est[E_ACC + 1]) > ACC_CLIP or abs(est[E_ACC + 2]) > ACC_CLIP:
        flags |= F_ACCEL_ERROR
    est[E_FLAGS] = flags
    if flags & F_ATTITUDE:
        for i in range(12):
            est[E_GOOD + i] = xhat[i]
    else:
        for i in range(12):
            xhat[i] = est[E_GOOD + i]
