"""LQR on the 12-state hover model (paper §III-B), gains from python-control's ``lqr``.

Q = diag(5, 5, 1, 5, 5, 15, …) and R = I are Table II's; the paper leaves the attitude
and rate weights as "…". We fill them by Bryson's rule, Q_ii = 1 / (largest acceptable
value)²: 0.5 rad for φ, θ, ψ (→ 4) and 2 rad/s for p, q, r (→ 0.25). All are parameters
(``LQR_Q_*``, ``LQR_R_U*``), and their defaults are the parameter table's.

The hover model is linearised at ψ = 0; since the dynamics do not depend on ψ, position
and velocity errors are rotated into the current heading frame before K is applied,
which makes the same gain valid at any yaw.

Tilt limit: read as a cascade, the roll/pitch torque that K makes from the position,
velocity (and, for LQI, integral) errors equals K_φφ·φ_implied (K_θθ·θ_implied): the
linear law asks for an unbounded tilt when the errors are large (a 1.9 m/s velocity step
asks LQI for 70°), and the vehicle flips. That outer part is clamped to what the law
would command for an implied tilt of ``max_tilt`` (``CTL_MAX_TILT``, 0.6 rad, the PD
cascade's limit). In the linear range it changes nothing. With the acceleration feed-forward
(``CTL_ACC_FF``) the reference attitude is clamped to the limit too, and the outer part to
what is left of it, so reference plus outer part stays within ``max_tilt``.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from sim_bridge.jit import jit
from sim_bridge.state import P_RATE, PHI, PSI, Q_RATE, R_RATE, THETA, VX, VY, VZ, X, Y, Z

from ..linear_model import hover_model
from ..mathutil import clamp, wrap_pi
from ..paramdef import fparam
from .base import KIND_LQR, Controller, as_weight, check_stabilizing, declare, default

# Parameters: diagonals of Q and R (Table II; attitude and rates by Bryson's rule). LQI's Q_x = these.
LQR_PARAMS = declare(
    (
        fparam("LQR_Q_X", "1/m²", 0.0, 1e4, 5.0, "LQR/LQI state weight on x (Table II).", "lqr"),
        fparam("LQR_Q_Y", "1/m²", 0.0, 1e4, 5.0, "LQR/LQI state weight on y (Table II).", "lqr"),
        fparam("LQR_Q_Z", "1/m²", 0.0, 1e4, 1.0, "LQR/LQI state weight on z (Table II).", "lqr"),
        fparam("LQR_Q_VX", "s²/m²", 0.0, 1e4, 5.0, "LQR/LQI state weight on x velocity (Table II).", "lqr"),
        fparam("LQR_Q_VY", "s²/m²", 0.0, 1e4, 5.0, "LQR/LQI state weight on y velocity (Table II).", "lqr"),
        fparam("LQR_Q_VZ", "s²/m²", 0.0, 1e4, 15.0, "LQR/LQI state weight on z velocity (Table II, Q66).", "lqr"),
        fparam("LQR_Q_ROLL", "1/rad²", 0.0, 1e4, 4.0, "LQR/LQI weight on roll (Bryson: 0.5 rad).", "lqr"),
        fparam("LQR_Q_PITCH", "1/rad²", 0.0, 1e4, 4.0, "LQR/LQI weight on pitch (Bryson: 0.5 rad).", "lqr"),
        fparam("LQR_Q_YAW", "1/rad²", 0.0, 1e4, 4.0, "LQR/LQI weight on yaw (Bryson: 0.5 rad).", "lqr"),
        fparam("LQR_Q_P", "s²/rad²", 0.0, 1e4, 0.25, "LQR/LQI weight on roll rate (Bryson: 2 rad/s).", "lqr"),
        fparam("LQR_Q_Q", "s²/rad²", 0.0, 1e4, 0.25, "LQR/LQI weight on pitch rate (Bryson: 2 rad/s).", "lqr"),
        fparam("LQR_Q_R", "s²/rad²", 0.0, 1e4, 0.25, "LQR/LQI weight on yaw rate (Bryson: 2 rad/s).", "lqr"),
        fparam("LQR_R_U1", "1/N²", 1e-4, 1e4, 1.0, "LQR input weight on thrust U1 (Table II).", "lqr"),
        fparam("LQR_R_U2", "1/(N m)²", 1e-4, 1e4, 1.0, "LQR input weight on roll torque U2 (Table II).", "lqr"),
        fparam("LQR_R_U3", "1/(N m)²", 1e-4, 1e4, 1.0, "LQR input weight on pitch torque U3 (Table II).", "lqr"),
        fparam("LQR_R_U4", "1/(N m)²", 1e-4, 1e4, 1.0, "LQR input weight on yaw torque U4 (Table II).", "lqr"),
    )
)

# The weights' parameter names, in state order; their defaults are the table's.
Q_PARAMS = tuple(f"LQR_Q_{n}" for n in ("X", "Y", "Z", "VX", "VY", "VZ", "ROLL", "PITCH", "YAW", "P", "Q", "R"))
R_PARAMS = tuple(f"LQR_R_U{i}" for i in range(1, 5))
DEFAULT_Q = tuple(default(n) for n in Q_PARAMS)
DEFAULT_R = tuple(default(n) for n in R_PARAMS)

# Gains layout shared by LQR and LQI: K_x (4×12, row-major), then these.
G_K = 0
G_MG = 48
G_ACC_FF = 49
G_G = 50
G_MASS = 51
G_MAX_TILT = 52
N_LQR_GAINS = 53
# State: the roll/pitch set-points the law implies (telemetry); LQI keeps the same two first.
S_PHI_D, S_THETA_D = 0, 1
N_LQR_STATE = 2


@jit
def state_error(x, ref, gains, e):
    """e = x − x_ref (12,), positions and velocities in the heading frame.

    With ``accel_ff`` the reference attitude is the tilt that produces the reference
    acceleration (small angle), as it would be at the reference's equilibrium.
    """
    psi = x[PSI]
    c, s = math.cos(psi), math.sin(psi)
    dx, dy = x[X] - ref[0], x[Y] - ref[1]
    dvx, dvy = x[VX] - ref[3], x[VY] - ref[4]
    e[0] = c * dx + s * dy
    e[1] = -s * dx + c * dy
    e[2] = x[Z] - ref[2]
    e[3] = c * dvx + s * dvy
    e[4] = -s * dvx + c * dvy
    e[5] = x[VZ] - ref[5]
    phi_r = 0.0
    theta_r = 0.0
    if gains[G_ACC_FF] != 0.0:
        g = gains[G_G]
        tilt = gains[G_MAX_TILT]
        theta_r = clamp((c * ref[6] + s * ref[7]) / g, -tilt, tilt)
        phi_r = clamp(-(-s * ref[6] + c * ref[7]) / g, -tilt, tilt)
    e[6] = x[PHI] - phi_r
    e[7] = x[THETA] - theta_r
    e[8] = wrap_pi(psi - ref[9])
    e[9] = x[P_RATE]
    e[10] = x[Q_RATE]
    e[11] = x[R_RATE] - ref[10]


@jit
def outer_terms(gains, e, u_out):
    """u_out = −K[:, 0:6] e[0:6]: the part of −K e made by position and velocity errors."""
    for i in range(4):
        acc = 0.0
        for j in range(6):
            acc -= gains[G_K + 12 * i + j] * e[j]
        u_out[i] = acc


@jit
def finish(gains, x, e, u_out, st):
    """Clamp the outer roll/pitch torques to the tilt limit, add −K[:, 6:12] e[6:12] and m g.

    The clamp bounds the set-point the law implies, reference attitude (the acceleration
    feed-forward's, itself within the limit) plus outer part, to ±``max_tilt``.
    Writes the roll/pitch set-points the law implies to ``st[S_PHI_D]``, ``st[S_THETA_D]``
    and returns the side each clamp bound on for U2 and U3 (+1, −1, or 0 where it did not).
    """
    tilt = gains[G_MAX_TILT]
    sides = [0.0, 0.0]
    for i, col in ((1, 6), (2, 7)):
        k = gains[G_K + 12 * i + col]
        att_ref = x[col] - e[col]
        a, b = k * (-tilt - att_ref), k * (tilt - att_ref)  # the outer torque for set-points ∓tilt
        lo, hi = min(a, b), max(a, b)
        if u_out[i] > hi:
            sides[i - 1] = 1.0
        elif u_out[i] < lo:
            sides[i - 1] = -1.0
        u_out[i] = clamp(u_out[i], lo, hi)
        # −K_ii (x_i − x_i,ref) + outer = −K_ii (x_i − set-point): set-point = x_i,ref + outer / K_ii
        st[S_PHI_D + i - 1] = (x[col] - e[col]) + (u_out[i] / k if k != 0.0 else 0.0)
    for i in range(4):
        acc = 0.0
        for j in range(6, 12):
            acc -= gains[G_K + 12 * i + j] * e[j]
        u_out[i] += acc
    u_out[0] += gains[G_MG]
    return sides[0], sides[1]


@jit
def lqr_law(x, ref, gains, st, dt, u_out):
    e = np.empty(12)
    state_error(x, ref, gains, e)
    outer_terms(gains, e, u_out)
    finish(gains, x, e, u_out, st)
    if gains[G_ACC_FF] != 0.0:
        u_out[0] += gains[G_MASS] * ref[8]
    if u_out[0] < 0.0:
        u_out[0] = 0.0


@jit
def lqr_commit(gains, st, u, sat):
    """No memory: nothing to update."""
    return


def pack_common(vehicle, k_x: np.ndarray, accel_ff: bool, max_tilt: float, size: int) -> np.ndarray:
    g = np.zeros(size)
    g[G_K : G_K + 48] = k_x.ravel()
    g[G_MG] = vehicle.mass * vehicle.gravity
    g[G_ACC_FF] = 1.0 if accel_ff else 0.0
    g[G_G] = vehicle.gravity
    g[G_MASS] = vehicle.mass
    g[G_MAX_TILT] = max_tilt
    return g


def check_tilt(max_tilt: float) -> float:
    if not (isinstance(max_tilt, (int, float)) and 0.0 < max_tilt < math.pi / 2):
        raise ValueError(f"max_tilt={max_tilt!r}: must be in (0, π/2) rad")
    return float(max_tilt)


class LQRController(Controller):
    """u = −K (x − x_ref) + [m g, 0, 0, 0] with K = lqr(A, B, Q, R)."""

    kind = KIND_LQR
    name = "lqr"
    target_slots = (S_PHI_D, S_THETA_D)

    def __init__(
        self,
        vehicle,
        q=DEFAULT_Q,
        r=DEFAULT_R,
        max_tilt: float = default("CTL_MAX_TILT"),
        accel_ff: bool = bool(default("CTL_ACC_FF")),
    ) -> None:
        super().__init__(vehicle)
        self.q = as_weight(q, 12, "LQR Q", definite=False)
        self.r = as_weight(r, 4, "LQR R", definite=True)
        self.a, self.b = hover_model(vehicle)
        self.k, self.p, self.cl_eigs = ct.lqr(self.a, self.b, self.q, self.r)
        check_stabilizing(self.cl_eigs, "LQR")
        self.accel_ff = bool(accel_ff)
        self.max_tilt = check_tilt(max_tilt)
        self.gains = pack_common(vehicle, self.k, self.accel_ff, self.max_tilt, N_LQR_GAINS)
        self.state = np.zeros(N_LQR_STATE)

    def reset(self) -> None:
        self.state[:] = 0.0

    def info(self) -> dict:
        return {
            "controller": self.name,
            "Q_diag": np.diag(self.q).tolist(),
            "R_diag": np.diag(self.r).tolist(),
            "K": self.k.tolist(),
            "max_tilt": self.max_tilt,
            "accel_ff": self.accel_ff,
        }
