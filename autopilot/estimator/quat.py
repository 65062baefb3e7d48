"""Quaternion helpers for the estimator (compiled). q = [w, x, y, z], rotating body (FLU)
vectors into the local ENU frame; Euler angles are the paper's ZYX (R = Rz(ψ) Ry(θ) Rx(φ))."""

from __future__ import annotations

import math

from sim_bridge.jit import jit


@jit
def q_mul(a0, a1, a2, a3, b0, b1, b2, b3):
    """a ⊗ b."""
    return (
        a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
        a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
        a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
        a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
    )


@jit
def q_from_rotvec(x, y, z):
    """The rotation by angle |v| about v (rad)."""
    a = math.sqrt(x * x + y * y + z * z)
    if a < 1e-9:
        return 1.0, 0.5 * x, 0.5 * y, 0.5 * z
    s = math.sin(0.5 * a) / a
    return math.cos(0.5 * a), s * x, s * y, s * z


@jit
def q_normalised(q, at):
    """Normalise ``q[at:at+4]`` in place (w ≥ 0)."""
    n = math.sqrt(q[at] ** 2 + q[at + 1] ** 2 + q[at + 2] ** 2 + q[at + 3] ** 2)
    if q[at] < 0.0:
        n = -n
    for i in range(4):
        q[at + i] /= n


@jit
def q_to_r(q0, q1, q2, q3, r):
    """Fill the 3×3 rotation matrix ``r`` (row-major, 9 floats) of unit quaternion q."""
    r[0] = 1.0 - 2.0 * (q2 * q2 + q3 * q3)
    r[1] = 2.0 * (q1 * q2 - q0 * q3)
    r[2] = 2.0 * (q1 * q3 + q0 * q2)
    r[3] = 2.0 * (q1 * q2 + q0 * q3)
    r[4] = 1.0 - 2.0 * (q1 * q1 + q3 * q3)
    r[5] = 2.0 * (q2 * q3 - q0 * q1)
    r[6] = 2.0 * (q1 * q3 - q0 * q2)
    r[7] = 2.0 * (q2 * q3 + q0 * q1)
    r[8] = 1.0 - 2.0 * (q1 * q1 + q2 * q2)


@jit
def q_from_euler(phi, theta, psi):
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (
        cy * cp * cr + sy * sp * sr,
        cy * cp * sr - sy * sp * cr,
        cy * sp * cr + sy * cp * sr,
        sy * cp * cr - cy * sp * sr,
    )


@jit
def q_to_euler(q0, q1, q2, q3):
    """(φ, θ, ψ) of unit quaternion q, ZYX."""
    sinp = 2.0 * (q0 * q2 - q3 * q1)
    sinp = min(1.0, max(-1.0, sinp))
    phi = math.atan2(2.0 * (q0 * q1 + q2 * q3), 1.0 - 2.0 * (q1 * q1 + q2 * q2))
    theta = math.asin(sinp)
    psi = math.atan2(2.0 * (q0 * q3 + q1 * q2), 1.0 - 2.0 * (q2 * q2 + q3 * q3))
    return phi, theta, psi
