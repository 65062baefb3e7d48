"""Newton–Euler quadrotor plant (paper eqs 1–9), fixed-step RK4, ground contact.

The physics is written once, as scalar float code compiled by numba: the single-vehicle
simulation, the benchmark and the MAVLink vehicle all call these same functions.
Frame: inertial, z up. Input: rotor speeds squared Ω_i² (rad²/s²), held over a step.
External force: inertial frame, newtons (wind of scenario 2).
"""

from __future__ import annotations

import math

import numpy as np

from sim_bridge.jit import jit, jit_inline

from .state import PHI, PSI, THETA, VX, VY, VZ, P, Q, R, X, Y, Z
from .vehicle import (
    P_ARM,
    P_GRAVITY,
    P_GYRO,
    P_IXX,
    P_IYY,
    P_IZZ,
    P_JR,
    P_KF,
    P_KM,
    P_MASS,
)

# Status codes returned by plant_step.
PLANT_OK = 0
PLANT_NONFINITE = 1

_COS_THETA_MIN = 1e-6  # guard for the Euler-rate transform at theta = ±90°


@jit
def rotor_inputs(omega_sq, vp, u_out):
    """Eq 9: U1..U4 (N, N m, N m, N m) from rotor speeds squared."""
    kf = vp[P_KF]
    km = vp[P_KM]
    kl = kf * vp[P_ARM]
    w1, w2, w3, w4 = omega_sq[0], omega_sq[1], omega_sq[2], omega_sq[3]
    u_out[0] = kf * (w1 + w2 + w3 + w4)
    u_out[1] = kl * (w2 - w4)
    u_out[2] = kl * (w3 - w1)
    u_out[3] = km * (w1 - w2 + w3 - w4)


@jit
def rigid_body_derivatives(x, u1, u2, u3, u4, omega_r, fext, vp, out):
    """State derivative for inputs U1..U4 (eqs 3–8) and Euler rates (exact inverse of eq 2).

    ``omega_r`` is the signed rotor speed sum Ω1−Ω2+Ω3−Ω4 used by the optional gyroscopic
    term; ``fext`` an inertial force (N).
    """
    _derivatives(x, 0, u1, u2, u3, u4, omega_r, fext[0], fext[1], fext[2], vp, out, 0)


@jit_inline
def _derivatives(x, xa, u1, u2, u3, u4, omega_r, f0, f1, f2, vp, out, oa):
    """:func:`rigid_body_derivatives` on ``x[xa:xa+12]`` into ``out[oa:oa+12]`` (no array slices
    in the hot loop)."""
    m = vp[P_MASS]
    g = vp[P_GRAVITY]
    ixx = vp[P_IXX]
    iyy = vp[P_IYY]
    izz = vp[P_IZZ]
    phi, theta, psi = x[xa + PHI], x[xa + THETA], x[xa + PSI]
    p, q, r = x[xa + P], x[xa + Q], x[xa + R]
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)

    out[oa + X] = x[xa + VX]
    out[oa + Y] = x[xa + VY]
    out[oa + Z] = x[xa + VZ]
    a = u1 / m
    out[oa + VX] = a * (cph * sth * cps + sph * sps) + f0 / m  # eq 3
    out[oa + VY] = a * (cph * sth * sps - sph * cps) + f1 / m  # eq 4
    out[oa + VZ] = a * (cph * cth) - g + f2 / m  # eq 5

    # Inverse of eq 2: Euler rates from body rates (exact, not small-angle).
    if abs(cth) < _COS_THETA_MIN:
        cth = _COS_THETA_MIN if cth >= 0.0 else -_COS_THETA_MIN
    t = q * sph + r * cph
    out[oa + PHI] = p + t * sth / cth
    out[oa + THETA] = q * cph - r * sph
    out[oa + PSI] = t / cth

    pdot = (iyy - izz) / ixx * q * r + u2 / ixx  # eq 6
    qdot = (izz - ixx) / iyy * p * r + u3 / iyy  # eq 7
    rdot = (ixx - iyy) / izz * p * q + u4 / izz  # eq 8
    if vp[P_GYRO] != 0.0:
        jr = vp[P_JR]
        pdot -= jr / ixx * q * omega_r
        qdot += jr / iyy * p * omega_r
    out[oa + P] = pdot
    out[oa + Q] = qdot
    out[oa + R] = rdot


@jit
def plant_step(x, omega_sq, fext, vp, dt):
    """Advance ``x`` in place by one RK4 step of ``dt`` seconds with rotors held at ``omega_sq``.

    Then applies ground contact: the vehicle cannot go below z = 0 and, while the net
    vertical force does not lift it, rests there level and still. Returns PLANT_OK, or
    PLANT_NONFINITE with ``x`` left unchanged when the step would produce NaN/inf.
    """
    work = np.empty(N_WORK)
    return plant_step_in(x, omega_sq, 0, fext[0], fext[1], fext[2], vp, dt, work, 0)


# Work area: k1..k4, the intermediate state, U1..U4, then at CONTACT what ground contact did
# in the last step: the velocity it took away (vx, vy, vz after the RK4 step, m/s) and the
# roll and pitch it levelled (their values at the step's start, rad: with the rates zeroed,
# the net turn of the step). An IMU sees both; without them an estimator would never learn
# the vehicle had landed.
N_WORK = 5 * 12 + 4 + 5
CONTACT = 5 * 12 + 4


@jit
def plant_step_in(x, om, oa, f0, f1, f2, vp, dt, work, wa):
    """:func:`plant_step` with the rotors' Ω² at ``om[oa:oa+4]``, the force as three numbers
    and ``work[wa:wa+N_WORK]`` as scratch (the world's hot path: nothing allocated)."""
    k1, k2, k3, k4, tmp, u = wa, wa + 12, wa + 24, wa + 36, wa + 48, wa + 60
    kf, kl, km = vp[P_KF], vp[P_KF] * vp[P_ARM], vp[P_KM]
    w1, w2, w3, w4 = om[oa], om[oa + 1], om[oa + 2], om[oa + 3]
    u1 = kf * (w1 + w2 + w3 + w4)  # eq 9, as rotor_inputs
    u2 = kl * (w2 - w4)
    u3 = kl * (w3 - w1)
    u4 = km * (w1 - w2 + w3 - w4)
    om_r = 0.0
    if vp[P_GYRO] != 0.0:
        om_r = math.sqrt(w1) - math.sqrt(w2) + math.sqrt(w3) - math.sqrt(w4)
    _derivatives(x, 0, u1, u2, u3, u4, om_r, f0, f1, f2, vp, work, k1)
    for i in range(12):
        work[tmp + i] = x[i] + 0.5 * dt * work[k1 + i]
    _derivatives(work, tmp, u1, u2, u3, u4, om_r, f0, f1, f2, vp, work, k2)
    for i in range(12):
        work[tmp + i] = x[i] + 0.5 * dt * work[k2 + i]
    _derivatives(work, tmp, u1, u2, u3, u4, om_r, f0, f1, f2, vp, work, k3)
    for i in range(12):
        work[tmp + i] = x[i] + dt * work[k3 + i]
    _derivatives(work, tmp, u1, u2, u3, u4, om_r, f0, f1, f2, vp, work, k4)
    for i in range(12):
        work[tmp + i] = x[i] + dt / 6.0 * (work[k1 + i] + 2.0 * work[k2 + i] + 2.0 * work[k3 + i] + work[k4 + i])
        if not math.isfinite(work[tmp + i]):
            return PLANT_NONFINITE
    work[u] = u1
    c = wa + CONTACT
    for i in range(5):
        work[c + i] = 0.0
    if work[tmp + Z] <= 0.0:
        work[tmp + Z] = 0.0
        if work[tmp + VZ] < 0.0:
            work[c + 2] = work[tmp + VZ]
            work[tmp + VZ] = 0.0
        lift = u1 * math.cos(work[tmp + PHI]) * math.cos(work[tmp + THETA]) + f2 - vp[P_MASS] * vp[P_GRAVITY]
        if lift <= 0.0:
            # Resting on the ground: the gear holds it level and still (yaw angle kept).
            work[c], work[c + 1] = work[tmp + VX], work[tmp + VY]
            work[c + 3], work[c + 4] = x[PHI], x[THETA]  # at the step's start: the net turn
            for i in (VX, VY, VZ, PHI, THETA, P, Q, R):
                work[tmp + i] = 0.0
    for i in range(12):
        x[i] = work[tmp + i]
    return PLANT_OK


@jit
def body_from_inertial(phi, theta, psi, vx, vy, vz):
    """An inertial (ENU) vector in the body frame: Rᵀ v, with R of eq 1 (body → inertial)."""
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    bx = cth * cps * vx + cth * sps * vy - sth * vz
    by = (sth * sph * cps - cph * sps) * vx + (sth * sph * sps + cph * cps) * vy + sph * cth * vz
    bz = (cph * sth * cps + sph * sps) * vx + (cph * sth * sps - sph * cps) * vy + cph * cth * vz
    return bx, by, bz


@jit
def inertial_from_body(phi, theta, psi, bx, by, bz):
    """A body vector in the inertial (ENU) frame: R v, with R of eq 1."""
    cph, sph = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    vx = cth * cps * bx + (sth * sph * cps - cph * sps) * by + (cph * sth * cps + sph * sps) * bz
    vy = cth * sps * bx + (sth * sph * sps + cph * cps) * by + (cph * sth * sps - sph * cps) * bz
    vz = -sth * bx + sph * cth * by + cph * cth * bz
    return vx, vy, vz


@jit
def flight_specific_force(x, omega_sq, fext, vp):
    """Thrust and external force per unit mass, body FLU (m/s²): the specific force without
    the ground's part (the sensors add that from what contact did in the step)."""
    m = vp[P_MASS]
    u1 = vp[P_KF] * (omega_sq[0] + omega_sq[1] + omega_sq[2] + omega_sq[3])
    bx, by, bz = body_from_inertial(x[PHI], x[THETA], x[PSI], fext[0] / m, fext[1] / m, fext[2] / m)
    return bx, by, bz + u1 / m


@jit
def specific_force_body(x, omega_sq, fext, vp):
    """What an ideal accelerometer at the centre of mass reads: the non-gravitational force
    per unit mass, in the body frame (x forward, y left, z up), m/s².

    In flight that is the rotors' thrust along body z plus the external force; resting on
    the ground (as :func:`plant_step` holds it) the ground's reaction makes it g straight up.
    """
    m, g = vp[P_MASS], vp[P_GRAVITY]
    u1 = vp[P_KF] * (omega_sq[0] + omega_sq[1] + omega_sq[2] + omega_sq[3])
    phi, theta, psi = x[PHI], x[THETA], x[PSI]
    if x[Z] <= 0.0 and u1 * math.cos(phi) * math.cos(theta) + fext[2] - m * g <= 0.0:
        return body_from_inertial(phi, theta, psi, 0.0, 0.0, g)
    bx, by, bz = body_from_inertial(phi, theta, psi, fext[0] / m, fext[1] / m, fext[2] / m)
    return bx, by, bz + u1 / m


def specific_force(x, omega_sq, fext, vp) -> tuple[float, float, float]:
    """:func:`specific_force_body` for plain sequences (m/s², body FLU)."""
    a = np.asarray
    return specific_force_body(a(x, dtype=float), a(omega_sq, dtype=float), a(fext, dtype=float), a(vp, dtype=float))
