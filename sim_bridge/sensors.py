"""The world's sensors: IMU, barometer, magnetometer, GPS, ESC telemetry, and the ideal
state sensor. Each has its own rate, white noise, bias random walk and latency (figures:
:mod:`sim_bridge.figures`); an injected failure (``FAILURE_TYPE``) changes what it delivers.

A sample is made at its sample time from the true state, then waits in its sensor's queue
for its latency before it reaches the sensor frame (:mod:`sim_bridge.boundary`).
Conventions: white noise of density N sampled every Δt has standard deviation N/√Δt; a
bias walk of density B moves by B·√Δt per sample. Frames: body FLU, local ENU.
"""

from __future__ import annotations

import math

from . import earth
from .boundary import (
    GPS_FIX_3D,
    S_ACC,
    S_ACC_NEW,
    S_BARO_NEW,
    S_BARO_P,
    S_BARO_TEMP,
    S_ESC,
    S_GPS_EPH,
    S_GPS_EPV,
    S_GPS_FIX,
    S_GPS_HDOP,
    S_GPS_NEW,
    S_GPS_NSATS,
    S_GPS_POS,
    S_GPS_SACC,
    S_GPS_VDOP,
    S_GPS_VEL,
    S_GYR,
    S_GYR_NEW,
    S_MAG,
    S_MAG_NEW,
    S_TIME,
    S_TRUTH,
)
from .jit import jit, jit_inline
from .plant import CONTACT, body_from_inertial, flight_specific_force
from .rng import normal_pair, uniform
from .state import N_STATE, PHI, PSI, THETA, VX, P, X, Z
from .world_layout import (
    BARO_PAYLOAD,
    C_ACC_B0,
    C_ACC_NOISE,
    C_ACC_RW,
    C_BARO_LATENCY,
    C_BARO_NOISE,
    C_BARO_RATE,
    C_BARO_RW,
    C_GPS_HDOP,
    C_GPS_LATENCY,
    C_GPS_NSATS,
    C_GPS_P_NOISE,
    C_GPS_RATE,
    C_GPS_RW,
    C_GPS_RW_TAU,
    C_GPS_V_NOISE,
    C_GPS_VDOP,
    C_GPS_Z_NOISE,
    C_GYR_B0,
    C_GYR_NOISE,
    C_GYR_RW,
    C_IMU_LATENCY,
    C_MAG_FIELD,
    C_MAG_LATENCY,
    C_MAG_NOISE,
    C_MAG_RATE,
    C_MAG_RW,
    C_ORIGIN_ALT,
    GPS_PAYLOAD,
    IMU_PAYLOAD,
    MAG_PAYLOAD,
    Q_BARO,
    Q_GPS,
    Q_IMU,
    Q_MAG,
    R_ACC,
    R_BARO,
    R_FAIL,
    R_GPS,
    R_GYR,
    R_INIT,
    R_MAG,
    W_ACC_BIAS,
    W_BARO_BIAS,
    W_BARO_NEXT,
    W_FAIL_ACC,
    W_FAIL_BARO,
    W_FAIL_GPS,
    W_FAIL_GYRO,
    W_FAIL_MAG,
    W_FORCE,
    W_GPS_ERR,
    W_GPS_NEXT,
    W_GYR_BIAS,
    W_MAG_BIAS,
    W_MAG_NEXT,
    W_OMEGA,
    W_OMSQ,
    W_QBARO,
    W_QGPS,
    W_QIMU,
    W_QMAG,
    W_SENSE,
    W_SLOW_COUNT,
    W_T,
    W_WORK,
)

# FAILURE_TYPE (MAVLink common.xml).
FAIL_OK, FAIL_OFF, FAIL_STUCK, FAIL_GARBAGE, FAIL_WRONG, FAIL_SLOW, FAIL_DELAYED, FAIL_INTERMITTENT = range(8)
SLOW_DIVIDER = 10  # a slow sensor delivers one sample in this many
DELAYED_EXTRA = 0.2  # s of extra latency of a delayed sensor
INTERMITTENT_DROP = 0.5  # share of a sensor's samples an intermittent fault drops
ACC_RANGE = 16.0 * 9.80665  # m/s²: the accelerometer's full scale (±16 g), where it clips
GYR_RANGE = math.radians(2000.0)  # rad/s: the gyroscope's (±2000 °/s)
# What a "wrong" sensor adds: plausible, persistent and wrong.
WRONG_ACC = 1.5  # m/s² on body x
WRONG_GYRO = 0.05  # rad/s on body z (a 2.9°/s drift)
WRONG_BARO = -600.0  # Pa (reads about 50 m high)
WRONG_GPS = 30.0  # m east
# Ranges garbage is drawn from (a sensor's full scale, or any fix).
GARBAGE_ACC = 16.0 * 9.80665  # m/s²
GARBAGE_GYRO = 35.0  # rad/s (2000°/s)
GARBAGE_MAG = 4900.0  # µT (a ±49 gauss part)
GARBAGE_GPS = 1.0e4  # m
_EPS_T = 1e-9  # s: a sample due at t is due in the step starting at t


@jit
def _latency_steps(latency, dt):
    return math.floor(latency / dt + 0.5) * dt


# ---- queues of samples in flight --------------------------------------------------------
@jit
def q_reset(ws, base):
    ws[base] = 0.0
    ws[base + 1] = 0.0


@jit
def q_slot(ws, base, cap, width, t_deliver):
    """Offset of a new entry's payload (its delivery time written), or -1 if the queue is full."""
    head, count = int(ws[base]), int(ws[base + 1])
    if count >= cap:
        return -1
    i = base + 2 + ((head + count) % cap) * (1 + width)
    ws[i] = t_deliver
    ws[base + 1] = count + 1
    return i + 1


@jit
def q_ready(ws, base, cap, width, t):
    """Offset of the payload of the newest entry due by ``t`` (dropping older due ones), or -1."""
    head, count = int(ws[base]), int(ws[base + 1])
    found = -1
    while count > 0:
        i = base + 2 + head * (1 + width)
        if ws[i] > t + _EPS_T:
            break
        found = i + 1
        head = (head + 1) % cap
        count -= 1
    ws[base] = head
    ws[base + 1] = count
    return found


# ---- helpers ------------------------------------------------------------------------------
@jit
def _walk3(ws, at, rng, stream, density, period):
    if density > 0.0:
        s = density * math.sqrt(period)
        a, b = normal_pair(rng, stream)
        c, _ = normal_pair(rng, stream)
        ws[at] += s * a
        ws[at + 1] += s * b
        ws[at + 2] += s * c


@jit
def _noise3(rng, stream, sd):
    if sd <= 0.0:
        return 0.0, 0.0, 0.0
    a, b = normal_pair(rng, stream)
    c, _ = normal_pair(rng, stream)
    return sd * a, sd * b, sd * c


@jit
def _dropped(ftype, ws, slow_slot, rng):
    """Whether a failure keeps this sample from being delivered at all."""
    if ftype == FAIL_OFF:
        return True
    if ftype == FAIL_SLOW:
        n = ws[W_SLOW_COUNT + slow_slot] + 1.0
        ws[W_SLOW_COUNT + slow_slot] = 0.0 if n >= SLOW_DIVIDER else n
        return n < SLOW_DIVIDER
    if ftype == FAIL_INTERMITTENT:
        return uniform(rng, R_FAIL) < INTERMITTENT_DROP
    return False


@jit_inline
def _clip(v, limit):
    return min(max(v, -limit), limit)


@jit
def _garbage(rng, scale):
    return scale * (2.0 * uniform(rng, R_FAIL) - 1.0)


@jit
def init_biases(wc, ws, rng):
    """Turn-on biases (SIM_*_B0, per axis) drawn once per flight of the world, and the GPS
    error walk drawn from its stationary spread (a receiver that has been on for a while:
    starting it at 0 would make every flight begin with a perfect GPS)."""
    for i in range(3):
        z, _ = normal_pair(rng, R_INIT)
        ws[W_ACC_BIAS + i] = wc[C_ACC_B0] * z
        z, _ = normal_pair(rng, R_INIT)
        ws[W_GYR_BIAS + i] = wc[C_GYR_B0] * z
    sd = wc[C_GPS_RW] * math.sqrt(0.5 * wc[C_GPS_RW_TAU]) if wc[C_GPS_RW_TAU] > 0.0 else 0.0
    for i in range(3):
        z, _ = normal_pair(rng, R_INIT)
        ws[W_GPS_ERR + i] = sd * z


# ---- the sensors ----------------------------------------------------------------------------
@jit
def _imu(x, wc, ws, rng, vp, dt, sens):
    """Accelerometer and gyroscope: one part, one queue; each half can fail on its own."""
    t = ws[W_T]
    fa, fg = int(ws[W_FAIL_ACC]), int(ws[W_FAIL_GYRO])
    # The mean specific force over the last step: thrust and external force, plus what the
    # ground did (holding the vehicle up, or stopping it at touch-down within the step).
    fx, fy, fz = flight_specific_force(x, ws[W_OMSQ : W_OMSQ + 4], ws[W_FORCE : W_FORCE + 3], vp)
    c = W_WORK + CONTACT
    ix, iy, iz = body_from_inertial(x[PHI], x[THETA], x[PSI], -ws[c] / dt, -ws[c + 1] / dt, -ws[c + 2] / dt)
    fx, fy, fz = fx + ix, fy + iy, fz + iz
    na = _noise3(rng, R_ACC, wc[C_ACC_NOISE] / math.sqrt(dt))
    ng = _noise3(rng, R_GYR, wc[C_GYR_NOISE] / math.sqrt(dt))
    acc = (
        _clip(fx + ws[W_ACC_BIAS] + na[0], ACC_RANGE),
        _clip(fy + ws[W_ACC_BIAS + 1] + na[1], ACC_RANGE),
        _clip(fz + ws[W_ACC_BIAS + 2] + na[2], ACC_RANGE),
    )
    # The gear levels the vehicle within one step (the plant's ground model): the gyro reports
    # that turn unclipped, or a tumble on the ground would leave the attitude estimate wrong.
    gyr = (
        _clip(x[P] + ws[W_GYR_BIAS] + ng[0], GYR_RANGE) - ws[c + 3] / dt,
        _clip(x[P + 1] + ws[W_GYR_BIAS + 1] + ng[1], GYR_RANGE) - ws[c + 4] / dt,
        _clip(x[P + 2] + ws[W_GYR_BIAS + 2] + ng[2], GYR_RANGE),
    )
    _walk3(ws, W_ACC_BIAS, rng, R_ACC, wc[C_ACC_RW], dt)
    _walk3(ws, W_GYR_BIAS, rng, R_GYR, wc[C_GYR_RW], dt)
    acc_ok = not _dropped(fa, ws, 0, rng)
    gyr_ok = not _dropped(fg, ws, 4, rng)
    if acc_ok or gyr_ok:
        extra = DELAYED_EXTRA if (fa == FAIL_DELAYED or fg == FAIL_DELAYED) else 0.0
        o = q_slot(ws, W_QIMU, Q_IMU, IMU_PAYLOAD, t + _latency_steps(wc[C_IMU_LATENCY] + extra, dt))
        if o >= 0:
            for i in range(3):
                ws[o + i] = _garbage(rng, GARBAGE_ACC) if fa == FAIL_GARBAGE else acc[i]
                ws[o + 3 + i] = _garbage(rng, GARBAGE_GYRO) if fg == FAIL_GARBAGE else gyr[i]
            if fa == FAIL_WRONG:
                ws[o] += WRONG_ACC
            if fg == FAIL_WRONG:
                ws[o + 5] += WRONG_GYRO
            ws[o + 6] = 1.0 if acc_ok else 0.0
            ws[o + 7] = 1.0 if gyr_ok else 0.0
    o = q_ready(ws, W_QIMU, Q_IMU, IMU_PAYLOAD, t)
    if o >= 0:
        if ws[o + 6] != 0.0:
            sens[S_ACC_NEW] = 1.0
            if fa != FAIL_STUCK:
                for i in range(3):
                    sens[S_ACC + i] = ws[o + i]
        if ws[o + 7] != 0.0:
            sens[S_GYR_NEW] = 1.0
            if fg != FAIL_STUCK:
                for i in range(3):
                    sens[S_GYR + i] = ws[o + 3 + i]


@jit
def _due(ws, slot, rate, t):
    """Whether a sensor of ``rate`` Hz whose next sample is at ``ws[slot]`` samples now."""
    nxt = ws[slot]
    if t + _EPS_T < nxt:
        return False
    period = 1.0 / rate
    nxt += period
    if nxt <= t:  # behind (a rate change): start again from now
        nxt = t + period
    ws[slot] = nxt
    return True


@jit
def _baro(x, wc, ws, rng, dt, sens):
    t = ws[W_T]
    f = int(ws[W_FAIL_BARO])
    if _due(ws, W_BARO_NEXT, wc[C_BARO_RATE], t):
        period = 1.0 / wc[C_BARO_RATE]
        alt = wc[C_ORIGIN_ALT] + x[Z]
        p = earth.pressure(alt) + ws[W_BARO_BIAS]
        if wc[C_BARO_NOISE] > 0.0:
            z, _ = normal_pair(rng, R_BARO)
            p += wc[C_BARO_NOISE] * z
        if wc[C_BARO_RW] > 0.0:
            z, _ = normal_pair(rng, R_BARO)
            ws[W_BARO_BIAS] += wc[C_BARO_RW] * math.sqrt(period) * z
        if not _dropped(f, ws, 2, rng):
            extra = DELAYED_EXTRA if f == FAIL_DELAYED else 0.0
            o = q_slot(ws, W_QBARO, Q_BARO, BARO_PAYLOAD, t + _latency_steps(wc[C_BARO_LATENCY] + extra, dt))
            if o >= 0:
                ws[o] = p + (WRONG_BARO if f == FAIL_WRONG else 0.0)
                if f == FAIL_GARBAGE:
                    ws[o] = 30000.0 + 80000.0 * uniform(rng, R_FAIL)
                ws[o + 1] = earth.temperature(alt)
    o = q_ready(ws, W_QBARO, Q_BARO, BARO_PAYLOAD, t)
    if o >= 0:
        sens[S_BARO_NEW] = 1.0
        if f != FAIL_STUCK:
            sens[S_BARO_P] = ws[o]
            sens[S_BARO_TEMP] = ws[o + 1]


@jit
def _mag(x, wc, ws, rng, dt, sens):
    t = ws[W_T]
    f = int(ws[W_FAIL_MAG])
    if _due(ws, W_MAG_NEXT, wc[C_MAG_RATE], t):
        period = 1.0 / wc[C_MAG_RATE]
        bx, by, bz = body_from_inertial(
            x[PHI], x[THETA], x[PSI], wc[C_MAG_FIELD], wc[C_MAG_FIELD + 1], wc[C_MAG_FIELD + 2]
        )
        n = _noise3(rng, R_MAG, wc[C_MAG_NOISE])
        m = (bx + ws[W_MAG_BIAS] + n[0], by + ws[W_MAG_BIAS + 1] + n[1], bz + ws[W_MAG_BIAS + 2] + n[2])
        _walk3(ws, W_MAG_BIAS, rng, R_MAG, wc[C_MAG_RW], period)
        if not _dropped(f, ws, 1, rng):
            extra = DELAYED_EXTRA if f == FAIL_DELAYED else 0.0
            o = q_slot(ws, W_QMAG, Q_MAG, MAG_PAYLOAD, t + _latency_steps(wc[C_MAG_LATENCY] + extra, dt))
            if o >= 0:
                if f == FAIL_WRONG:  # the field seen 90° off (a compass mounted turned)
                    ws[o], ws[o + 1], ws[o + 2] = -m[1], m[0], m[2]
                else:
                    ws[o], ws[o + 1], ws[o + 2] = m[0], m[1], m[2]
                if f == FAIL_GARBAGE:
                    for i in range(3):
                        ws[o + i] = _garbage(rng, GARBAGE_MAG)
    o = q_ready(ws, W_QMAG, Q_MAG, MAG_PAYLOAD, t)
    if o >= 0:
        sens[S_MAG_NEW] = 1.0
        if f != FAIL_STUCK:
            for i in range(3):
                sens[S_MAG + i] = ws[o + i]


@jit
def gps_accuracy(wc):
    """(eph, epv, sacc): the receiver's 1σ accuracy estimates (m, m, m/s) from its figures."""
    rw = wc[C_GPS_RW]
    tau = wc[C_GPS_RW_TAU]
    walk = rw * math.sqrt(0.5 * tau) if tau > 0.0 else rw * 10.0  # a pure walk: its 100 s spread
    eph = math.sqrt(wc[C_GPS_P_NOISE] ** 2 + walk**2)
    epv = math.sqrt(wc[C_GPS_Z_NOISE] ** 2 + walk**2)
    return max(eph, 0.01), max(epv, 0.01), max(wc[C_GPS_V_NOISE], 0.01)


@jit
def _gps(x, wc, ws, rng, dt, sens):
    t = ws[W_T]
    f = int(ws[W_FAIL_GPS])
    if _due(ws, W_GPS_NEXT, wc[C_GPS_RATE], t):
        period = 1.0 / wc[C_GPS_RATE]
        rw, tau = wc[C_GPS_RW], wc[C_GPS_RW_TAU]
        if rw > 0.0:  # first-order Gauss–Markov walk (a pure random walk when tau = 0)
            if tau > 0.0:
                phi = math.exp(-period / tau)
                s = rw * math.sqrt(0.5 * tau * (1.0 - phi * phi))
            else:
                phi, s = 1.0, rw * math.sqrt(period)
            a, b = normal_pair(rng, R_GPS)
            c, _ = normal_pair(rng, R_GPS)
            ws[W_GPS_ERR] = phi * ws[W_GPS_ERR] + s * a
            ws[W_GPS_ERR + 1] = phi * ws[W_GPS_ERR + 1] + s * b
            ws[W_GPS_ERR + 2] = phi * ws[W_GPS_ERR + 2] + s * c
        npx, npy, _ = _noise3(rng, R_GPS, wc[C_GPS_P_NOISE])
        npz, _, _ = _noise3(rng, R_GPS, wc[C_GPS_Z_NOISE])
        nv = _noise3(rng, R_GPS, wc[C_GPS_V_NOISE])
        if not _dropped(f, ws, 3, rng):
            extra = DELAYED_EXTRA if f == FAIL_DELAYED else 0.0
            o = q_slot(ws, W_QGPS, Q_GPS, GPS_PAYLOAD, t + _latency_steps(wc[C_GPS_LATENCY] + extra, dt))
            if o >= 0:
                ws[o] = x[X] + ws[W_GPS_ERR] + npx + (WRONG_GPS if f == FAIL_WRONG else 0.0)
                ws[o + 1] = x[X + 1] + ws[W_GPS_ERR + 1] + npy
                ws[o + 2] = x[X + 2] + ws[W_GPS_ERR + 2] + npz
                for i in range(3):
                    ws[o + 3 + i] = x[VX + i] + nv[i]
                if f == FAIL_GARBAGE:
                    for i in range(6):
                        ws[o + i] = _garbage(rng, GARBAGE_GPS if i < 3 else 100.0)
                eph, epv, sacc = gps_accuracy(wc)
                ws[o + 6] = GPS_FIX_3D
                ws[o + 7] = wc[C_GPS_NSATS]
                ws[o + 8] = wc[C_GPS_HDOP]
                ws[o + 9] = wc[C_GPS_VDOP]
                ws[o + 10] = eph
                ws[o + 11] = epv
                ws[o + 12] = sacc
    o = q_ready(ws, W_QGPS, Q_GPS, GPS_PAYLOAD, t)
    if o >= 0:
        sens[S_GPS_NEW] = 1.0
        if f != FAIL_STUCK:
            for i in range(3):
                sens[S_GPS_POS + i] = ws[o + i]
                sens[S_GPS_VEL + i] = ws[o + 3 + i]
            sens[S_GPS_FIX] = ws[o + 6]
            sens[S_GPS_NSATS] = ws[o + 7]
            sens[S_GPS_HDOP] = ws[o + 8]
            sens[S_GPS_VDOP] = ws[o + 9]
            sens[S_GPS_EPH] = ws[o + 10]
            sens[S_GPS_EPV] = ws[o + 11]
            sens[S_GPS_SACC] = ws[o + 12]


@jit_inline
def sense(x, wc, ws, rng, vp, dt, sens):
    """Fill the sensor frame ``sens`` for the step starting now (world time ``ws[W_T]``).

    The ideal state sensor always; the others when ``ws[W_SENSE]`` is 1 (an offline run with
    nothing to read them skips their cost, and no other process draws from their streams).
    """
    sens[S_TIME] = ws[W_T]
    for i in range(N_STATE):
        sens[S_TRUTH + i] = x[i]
    sens[S_ACC_NEW] = 0.0
    sens[S_GYR_NEW] = 0.0
    sens[S_BARO_NEW] = 0.0
    sens[S_MAG_NEW] = 0.0
    sens[S_GPS_NEW] = 0.0
    if ws[W_SENSE] == 0.0:
        return
    _imu(x, wc, ws, rng, vp, dt, sens)
    _baro(x, wc, ws, rng, dt, sens)
    _mag(x, wc, ws, rng, dt, sens)
    _gps(x, wc, ws, rng, dt, sens)
    for i in range(4):
        sens[S_ESC + i] = ws[W_OMEGA + i]
