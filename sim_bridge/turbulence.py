"""Dryden turbulence in the MIL-F-8785C form, low altitude, and its exact discretisation.

Spectra (one-sided in ω, rad/s; ∫₀^∞ Φ dω = σ²), airspeed V through frozen turbulence:

* Φ_u(ω) = σ_u² · 2L_u/(πV) · 1 / (1 + (L_u ω/V)²)
* Φ_v(ω) = σ_v² · L_v/(πV) · (1 + 3(L_v ω/V)²) / (1 + (L_v ω/V)²)², and Φ_w likewise.

Low altitude (h in feet, kept within 10–1000 ft): L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2;
σ_w = 0.1 W₂₀, σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4, with W₂₀ the wind speed at 20 ft
(``SIM_WIND_TURB``; MIL-F-8785C: 15 kt light, 30 kt moderate, 45 kt severe).

The shaping filters, driven by white noise of unit intensity, are discretised exactly for
any step, so the sampled processes have the continuous ones' variance and spectrum: u is a
first-order Gauss–Markov process (e^(−VΔt/L) per step); v and w are the double-pole filter
K(1 + √3 a s)/(1 + a s)², a = L/V, K² = σ² a, with its exact transition matrix and the exact
covariance of the noise integrated over the step. L and σ follow the altitude and V the
airspeed as they change, step by step.
"""

from __future__ import annotations

import math

from .jit import jit
from .rng import normal_pair

FT = 0.3048  # m
H_MIN_FT, H_MAX_FT = 10.0, 1000.0
V_MIN = 1.0  # m/s: frozen turbulence needs motion through it; a hover sees the air at least this fast


@jit
def scales(alt_m, w20):
    """(L_u, L_v, L_w) in m and (σ_u, σ_v, σ_w) in m/s at altitude ``alt_m`` for W₂₀ = ``w20`` m/s."""
    h = min(max(alt_m / FT, H_MIN_FT), H_MAX_FT)
    d = 0.177 + 0.000823 * h
    l_uv = h / d**1.2 * FT
    s_w = 0.1 * w20
    s_uv = s_w / d**0.4
    return l_uv, l_uv, h * FT, s_uv, s_uv, s_w


def psd_first(omega, sigma, length, v):
    """Φ_u(ω) (m²/s² per rad/s)."""
    a = length / v
    return sigma**2 * 2.0 * a / math.pi / (1.0 + (a * omega) ** 2)


def psd_second(omega, sigma, length, v):
    """Φ_v(ω) or Φ_w(ω) (m²/s² per rad/s)."""
    a = length / v
    x2 = (a * omega) ** 2
    return sigma**2 * a / math.pi * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2


@jit
def first_order(state, i, sigma, length, v, dt, z):
    """Advance the u filter at ``state[i]`` by ``dt`` with the standard normal ``z``; return u."""
    phi = math.exp(-v * dt / length)
    state[i] = phi * state[i] + sigma * math.sqrt(max(0.0, 1.0 - phi * phi)) * z
    return state[i]


@jit
def _integrals(p, t):
    """∫₀ᵗ sⁿ e^(−2ps) ds for n = 0, 1, 2, without cancellation for small 2pt."""
    x = 2.0 * p * t
    if x < 1e-2:
        g0 = x - x * x / 2.0 + x**3 / 6.0 - x**4 / 24.0
        g1 = x * x / 2.0 - x**3 / 3.0 + x**4 / 8.0 - x**5 / 30.0
        g2 = x**3 / 3.0 - x**4 / 4.0 + x**5 / 10.0 - x**6 / 36.0
    else:
        e = math.exp(-x)
        g0 = 1.0 - e
        g1 = 1.0 - e * (1.0 + x)
        g2 = 2.0 - e * (2.0 + 2.0 * x + x * x)
    return g0 / (2.0 * p), g1 / (4.0 * p * p), g2 / (8.0 * p**3)


@jit
def second_order(state, i, sigma, length, v, dt, z1, z2):
    """Advance the v or w filter (states ``state[i]``, ``state[i+1]``) by ``dt``; return its output."""
    p = v / length  # the double pole, 1/a
    e = math.exp(-p * dt)
    x1, x2 = state[i], state[i + 1]
    n1 = e * ((1.0 + p * dt) * x1 + dt * x2)
    n2 = e * (-p * p * dt * x1 + (1.0 - p * dt) * x2)
    i0, i1, i2 = _integrals(p, dt)
    q11 = i2
    q12 = i1 - p * i2
    q22 = i0 - 2.0 * p * i1 + p * p * i2
    l11 = math.sqrt(max(q11, 0.0))
    l21 = q12 / l11 if l11 > 0.0 else 0.0
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    n1 += l11 * z1
    n2 += l21 * z1 + l22 * z2
    state[i], state[i + 1] = n1, n2
    k = sigma * math.sqrt(length / v)  # K = σ √a
    return k * p * p * n1 + k * math.sqrt(3.0) * p * n2


@jit
def gust(state, rng, stream, alt_m, w20, vel_air_x, vel_air_y, dt):
    """Advance the three filters (``state[0:5]``) and return the gust (east, north, up), m/s.

    ``vel_air_*``: the vehicle's horizontal velocity through the mean air mass (m/s); the
    longitudinal axis is along it (north when it is below V_MIN), the lateral to its left.
    """
    l_u, l_v, l_w, s_u, s_v, s_w = scales(alt_m, w20)
    speed = math.hypot(vel_air_x, vel_air_y)
    v = max(speed, V_MIN)
    z0, z1 = normal_pair(rng, stream)
    z2, z3 = normal_pair(rng, stream)
    z4, _ = normal_pair(rng, stream)
    u = first_order(state, 0, s_u, l_u, v, dt, z0)
    lat = second_order(state, 1, s_v, l_v, v, dt, z1, z2)
    w = second_order(state, 3, s_w, l_w, v, dt, z3, z4)
    if speed < V_MIN:
        ex, ey = 0.0, 1.0
    else:
        ex, ey = vel_air_x / speed, vel_air_y / speed
    # u along ê, v along up × ê (the spectra are even: the sign convention is immaterial).
    return u * ex - lat * ey, u * ey + lat * ex, w
