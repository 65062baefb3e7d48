"""The simulated world's models against their own parameters: sensor white noise and bias
walks (≥ 10⁵ samples, within 10 %), GPS latency in the data, the Dryden spectra against the
analytic forms, ground contact as the IMU sees it, and the motor lag and delay."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import welch

from sim_bridge import turbulence as T
from sim_bridge.boundary import (
    S_ACC,
    S_ACC_NEW,
    S_BARO_NEW,
    S_BARO_P,
    S_GPS_NEW,
    S_GPS_POS,
    S_GPS_VEL,
    S_GYR,
    S_MAG,
    S_MAG_NEW,
)
from sim_bridge.jit import jit
from sim_bridge.rng import seed_streams
from sim_bridge.state import N_STATE, VX, X, Z
from sim_bridge.vehicle import VehicleParams
from sim_bridge.world import World, preset, world_sense
from sim_bridge.world_layout import N_STREAMS, W_OMSQ, W_T

DT = 0.005
N = 200_000  # samples at the loop rate (1000 s of simulated time)


@jit
def _collect(x, wc, ws, rng, vp, dt, sens, n, moving_v, out_imu, out_mag, out_baro, out_gps):
    """Sense ``n`` steps at a fixed state (moving along x at ``moving_v`` m/s if not 0); record
    every delivered sample with its arrival time."""
    nm = nb = ng = 0
    x0 = x[0]
    for k in range(n):
        x[0] = x0 + moving_v * ws[W_T]
        world_sense(x, wc, ws, rng, vp, dt, sens)
        if sens[S_ACC_NEW] != 0.0:
            for i in range(3):
                out_imu[k, i] = sens[S_ACC + i]
                out_imu[k, 3 + i] = sens[S_GYR + i]
        if sens[S_MAG_NEW] != 0.0:
            for i in range(3):
                out_mag[nm, i] = sens[S_MAG + i]
            nm += 1
        if sens[S_BARO_NEW] != 0.0:
            out_baro[nb] = sens[S_BARO_P]
            nb += 1
        if sens[S_GPS_NEW] != 0.0:
            out_gps[ng, 0] = ws[W_T]
            out_gps[ng, 1] = x[0]
            for i in range(3):
                out_gps[ng, 2 + i] = sens[S_GPS_POS + i]
                out_gps[ng, 5 + i] = sens[S_GPS_VEL + i]
            ng += 1
        ws[W_T] += dt
    return nm, nb, ng


def _sense(figures: dict, n: int = N, moving_v: float = 0.0):
    values = preset("typical")
    values.update(figures)
    vp = VehicleParams()
    x0 = np.zeros(N_STATE)
    x0[Z] = 10.0
    x0[VX] = moving_v
    w = World(vp, values, sense=True, x0=x0)
    w.ws[W_OMSQ : W_OMSQ + 4] = vp.mass * vp.gravity / (4 * vp.k_f)
    imu = np.full((n, 6), np.nan)
    mag = np.zeros((n, 3))
    baro = np.zeros(n)
    gps = np.zeros((n, 8))
    nm, nb, ng = _collect(w.x, w.wc, w.ws, w.rng, w.vp, DT, w.sens, n, moving_v, imu, mag, baro, gps)
    return imu[~np.isnan(imu[:, 0])], mag[:nm], baro[:nb], gps[:ng]


def _within(measured, expected, tol=0.10):
    assert abs(measured / expected - 1.0) < tol, f"measured {measured:.4g}, parameter says {expected:.4g}"


def test_imu_white_noise_matches_its_density():
    f = {"SIM_ACC_RW": 0.0, "SIM_GYR_RW": 0.0, "SIM_ACC_NOISE": 6.9e-4, "SIM_GYR_NOISE": 4.9e-5}
    imu, _, _, _ = _sense(f)
    assert len(imu) >= 100_000
    for axis in range(3):
        _within(np.std(imu[:, axis]), 6.9e-4 / math.sqrt(DT))
        _within(np.std(imu[:, 3 + axis]), 4.9e-5 / math.sqrt(DT))


def test_imu_bias_walk_matches_its_density():
    # Noise off: each sample differs from the last by the walk's step, B·√Δt.
    f = {"SIM_ACC_NOISE": 0.0, "SIM_GYR_NOISE": 0.0, "SIM_ACC_RW": 1e-3, "SIM_GYR_RW": 2e-4}
    imu, _, _, _ = _sense(f)
    steps = np.diff(imu, axis=0)
    assert len(steps) >= 100_000
    for axis in range(3):
        _within(np.std(steps[:, axis]), 1e-3 * math.sqrt(DT))
        _within(np.std(steps[:, 3 + axis]), 2e-4 * math.sqrt(DT))


def test_barometer_and_magnetometer_noise_and_walks():
    n = 400_000  # 50 Hz each: 10⁵ samples
    _, mag, baro, _ = _sense({"SIM_BARO_RW": 0.0, "SIM_MAG_RW": 0.0}, n)
    assert len(baro) >= 100_000 and len(mag) >= 100_000
    _within(np.std(baro), 1.2)  # Pa, MS5611 at OSR 4096
    for axis in range(3):
        _within(np.std(mag[:, axis]), 0.6)  # µT
    _, mag, baro, _ = _sense({"SIM_BARO_NOISE": 0.0, "SIM_MAG_NOISE": 0.0, "SIM_BARO_RW": 2.0, "SIM_MAG_RW": 0.05}, n)
    _within(np.std(np.diff(baro)), 2.0 * math.sqrt(1 / 50.0))
    _within(np.std(np.diff(mag[:, 0])), 0.05 * math.sqrt(1 / 50.0))


def test_gps_noise_and_its_error_walk():
    n = 2_000_000  # 10⁴ s at 10 Hz: 10⁵ solutions
    f = {"SIM_GPS_RW": 0.0, "SIM_GPS_P_NOISE": 0.5, "SIM_GPS_Z_NOISE": 0.8, "SIM_GPS_V_NOISE": 0.05}
    _, _, _, gps = _sense(f, n)
    assert len(gps) >= 99_000
    _within(np.std(gps[:, 2]), 0.5)
    _within(np.std(gps[:, 3]), 0.5)
    _within(np.std(gps[:, 4]), 0.8)
    _within(np.std(gps[:, 5]), 0.05)
    # The walk alone, pulled back over SIM_GPS_RW_TAU: a Gauss–Markov process whose steps have
    # std B·√Δt·√((1 − e^(−2Δt/τ)) τ / (2Δt)) ≈ B·√Δt for Δt ≪ τ.
    f = {"SIM_GPS_RW": 0.163, "SIM_GPS_RW_TAU": 300.0, "SIM_GPS_P_NOISE": 0.0, "SIM_GPS_Z_NOISE": 0.0}
    _, _, _, gps = _sense(f, n)
    _within(np.std(np.diff(gps[:, 2])), 0.163 * math.sqrt(0.1))
    # ...and its stationary spread, B·√(τ/2) (2.0 m), over 10⁴ s (≈ 33 correlation times).
    assert 0.6 < np.std(gps[:, 2]) / (0.163 * math.sqrt(150.0)) < 1.5


def test_gps_latency_is_visible_in_the_data():
    """Moving at 2 m/s with a noise-free GPS: each solution shows where the vehicle was one
    latency earlier."""
    v, latency = 2.0, 0.12
    f = {"SIM_GPS_RW": 0.0, "SIM_GPS_P_NOISE": 0.0, "SIM_GPS_Z_NOISE": 0.0, "SIM_GPS_V_NOISE": 0.0}
    f["SIM_GPS_LATENCY"] = latency
    _, _, _, gps = _sense(f, 20_000, moving_v=v)
    lag = (gps[:, 1] - gps[:, 2]) / v  # truth now − reported, over the speed
    assert np.allclose(lag, latency, atol=DT + 1e-9), f"lags {lag.min():.3f}..{lag.max():.3f} s"
    f["SIM_GPS_LATENCY"] = 0.0
    _, _, _, gps0 = _sense(f, 20_000, moving_v=v)
    assert np.allclose((gps0[:, 1] - gps0[:, 2]) / v, 0.0, atol=DT + 1e-9)


@pytest.mark.parametrize("alt, w20", [(10.0, 7.7), (100.0, 15.4)])
def test_dryden_spectra_match_the_analytic_forms(alt, w20):
    """Welch PSDs of the three gust components against MIL-F-8785C's Φ_u, Φ_v, Φ_w, in bands
    from below the break frequency to 10× above it."""
    dt, n, v = 0.01, 2**20, 5.0
    st = np.zeros(5)
    rng = seed_streams(7, N_STREAMS)
    out = np.zeros((n, 3))
    _gusts(st, rng, alt, w20, v, dt, out)
    l_u, l_v, l_w, s_u, s_v, s_w = T.scales(alt, w20)
    # Moving north (+y): u is the y component, the lateral one x, w the vertical.
    for col, sigma, length, psd in (
        (1, s_u, l_u, T.psd_first),
        (0, s_v, l_v, T.psd_second),
        (2, s_w, l_w, T.psd_second),
    ):
        f, pxx = welch(out[:, col], fs=1 / dt, nperseg=2**14)
        omega = 2 * np.pi * f
        phi = pxx / (2 * np.pi)  # one-sided per rad/s
        brk = v / length
        for lo, hi in ((0.1 * brk, 0.5 * brk), (0.5 * brk, 2 * brk), (2 * brk, 10 * brk)):
            band = (omega >= lo) & (omega < hi) & (omega > 0)
            if band.sum() < 3:
                continue
            model = np.mean([psd(w, sigma, length, v) for w in omega[band]])
            ratio = np.mean(phi[band]) / model
            assert 0.85 < ratio < 1.15, f"component {col}, band {lo:.3g}-{hi:.3g} rad/s: PSD ratio {ratio:.3f}"
        assert abs(np.std(out[:, col]) / sigma - 1.0) < 0.1


@jit
def _gusts(st, rng, alt, w20, v, dt, out):
    for k in range(out.shape[0]):
        gx, gy, gz = T.gust(st, rng, 5, alt, w20, 0.0, v, dt)
        out[k, 0], out[k, 1], out[k, 2] = gx, gy, gz


def test_ground_contact_reads_one_g_at_rest_and_an_impulse_at_touch_down():
    vp = VehicleParams()
    values = preset("typical")
    values.update({"SIM_ACC_NOISE": 0.0, "SIM_ACC_RW": 0.0, "SIM_ACC_B0": 0.0})
    x0 = np.zeros(N_STATE)
    w = World(vp, values, sense=True, x0=x0)
    zero = np.zeros(4)
    for _ in range(20):  # resting, rotors off
        w.advance(zero, np.zeros(3), DT)
        s = w.sense(DT)
    assert s[S_ACC + 2] == pytest.approx(vp.gravity, abs=1e-9)
    # Falling at 1 m/s from 1 cm: the step that touches down stops it.
    w.x[Z], w.x[2 + 3] = 0.004, -1.0
    w.advance(zero, np.zeros(3), DT)
    s = w.sense(DT)
    assert s[S_ACC + 2] > vp.gravity + 0.5 / DT  # the impulse: most of 1 m/s within 5 ms


def test_motor_lag_and_fractional_delay():
    vp = VehicleParams()
    values = preset("paper")
    values.update({"SIM_MOT_TAU": 0.05, "SIM_ACT_DELAY": 0.0075})
    x0 = np.zeros(N_STATE)
    x0[Z] = 50.0
    w = World(vp, values, sense=False, x0=x0)
    cmd = np.full(4, 250.0**2)  # within the rotors' 320 rad/s
    speeds = []
    for _ in range(200):
        w.advance(cmd, np.zeros(3), DT)
        speeds.append(float(w.rotor_speeds[0]))
    speeds = np.array(speeds)
    assert speeds[0] == 0.0  # the first step's command is still in the line (1.5 steps of delay)
    # After the delay, ω follows 250 (1 − e^(−t/τ)): at one τ past the delay, 63 %.
    t = (np.arange(200) + 1) * DT - 0.0075
    k = int(np.argmin(np.abs(t - 0.05)))
    assert speeds[k] / 250.0 == pytest.approx(1 - math.exp(-t[k] / 0.05), abs=0.03)
    assert speeds[-1] == pytest.approx(250.0, rel=1e-3)
    assert X == 0  # positions by name
