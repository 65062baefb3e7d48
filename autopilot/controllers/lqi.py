"""LQI (paper §III-C): LQR on the augmented system of eq 15 with integral states for
x, y, z, ψ. Q_aug = diag(Q_x, Q_i), Q_i = diag(300, 300, 600, 300), R = 0.1 I (Table II).

Anti-windup, so that saturation cannot wind the integrators up without bound: (1) the
integrators do not integrate on a step after which the allocation clipped a rotor
(conditional integration, the saturation flag comes from the mixer, as in PX4), and
(2) each integrator is clamped to ``int_limit`` (m·s for x, y, z, rad·s for ψ).
The integrators live in the inertial frame (a constant wind is constant there); x and y
are rotated into the heading frame with the other errors before K_i is applied.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from sim_bridge.jit import jit

from ..linear_model import augmented_model
from ..mathutil import clamp, wrap_pi
from .base import KIND_LQI, Controller, as_weight, check_stabilizing
from .lqr import DEFAULT_Q, G_ACC_FF, G_MASS, check_tilt, finish, outer_terms, pack_common, state_error

DEFAULT_QI = (300.0, 300.0, 600.0, 300.0)
DEFAULT_R_LQI = (0.1, 0.1, 0.1, 0.1)
# Integrator clamp. The 2.5 N wind of scenario 2 settles with |x_i| ≈ 0.19 m·s (per axis),
# so the clamp leaves room for about fifteen times that force before it bites.
DEFAULT_INT_LIMIT = (3.0, 3.0, 3.0, 1.0)

G_KI = 53  # K_i, 4×4 row-major
G_ILIM = 69  # 4 integrator limits
N_LQI_GAINS = 73


@jit
def lqi_law(x, ref, gains, st, saturated, dt, u_out):
    e = np.empty(12)
    state_error(x, ref, gains, e)
    outer_terms(gains, e, u_out)
    c, s = math.cos(x[8]), math.sin(x[8])
    xi_h0 = c * st[0] + s * st[1]
    xi_h1 = -s * st[0] + c * st[1]
    for i in range(4):
        u_out[i] -= (
            gains[G_KI + 4 * i] * xi_h0
            + gains[G_KI + 4 * i + 1] * xi_h1
            + gains[G_KI + 4 * i + 2] * st[2]
            + gains[G_KI + 4 * i + 3] * st[3]
        )
    finish(gains, e, u_out)
    if gains[G_ACC_FF] != 0.0:
        u_out[0] += gains[G_MASS] * ref[8]
    if u_out[0] < 0.0:
        u_out[0] = 0.0
    if not saturated:
        # ẋ_i = r − C x, in the inertial frame.
        st[0] = clamp(st[0] + dt * (ref[0] - x[0]), -gains[G_ILIM], gains[G_ILIM])
        st[1] = clamp(st[1] + dt * (ref[1] - x[1]), -gains[G_ILIM + 1], gains[G_ILIM + 1])
        st[2] = clamp(st[2] + dt * (ref[2] - x[2]), -gains[G_ILIM + 2], gains[G_ILIM + 2])
        st[3] = clamp(st[3] + dt * wrap_pi(ref[9] - x[8]), -gains[G_ILIM + 3], gains[G_ILIM + 3])


class LQIController(Controller):
    """u = −K_x (x − x_ref) − K_i x_i + [m g, 0, 0, 0], [K_x K_i] = lqr(Ã, B̃, Q_aug, R)."""

    kind = KIND_LQI
    name = "lqi"

    def __init__(
        self,
        vehicle,
        q=DEFAULT_Q,
        qi=DEFAULT_QI,
        r=DEFAULT_R_LQI,
        int_limit=DEFAULT_INT_LIMIT,
        max_tilt: float = 0.6,
        accel_ff: bool = False,
    ) -> None:
        super().__init__(vehicle)
        self.q = as_weight(q, 12, "LQI Q_x", definite=False)
        self.qi = as_weight(qi, 4, "LQI Q_i", definite=False)
        self.r = as_weight(r, 4, "LQI R", definite=True)
        lim = np.asarray(int_limit, dtype=float)
        if lim.shape != (4,) or not np.all(np.isfinite(lim)) or np.any(lim <= 0):
            raise ValueError(f"LQI int_limit={list(np.atleast_1d(lim))}: need 4 finite values > 0")
        self.q_aug = np.zeros((16, 16))
        self.q_aug[:12, :12] = self.q
        self.q_aug[12:, 12:] = self.qi
        self.a, self.b = augmented_model(vehicle)
        self.k, self.p, self.cl_eigs = ct.lqr(self.a, self.b, self.q_aug, self.r)
        check_stabilizing(self.cl_eigs, "LQI")
        self.k_x, self.k_i = self.k[:, :12], self.k[:, 12:]
        self.accel_ff = bool(accel_ff)
        self.max_tilt = check_tilt(max_tilt)
        g = pack_common(vehicle, self.k_x, self.accel_ff, self.max_tilt, N_LQI_GAINS)
        g[G_KI : G_KI + 16] = self.k_i.ravel()
        g[G_ILIM : G_ILIM + 4] = lim
        self.gains = g
        self.state = np.zeros(4)

    def reset(self) -> None:
        self.state[:] = 0.0

    def match_output(self, x: np.ndarray, ref: np.ndarray, u_target: np.ndarray) -> None:
        """Set the integrators so that the next output equals ``u_target`` (bumpless transfer).

        u = u₀ − K_i ξ_h with u₀ the output at ξ = 0 and ξ_h the integrators in the heading
        frame, so ξ_h = K_i⁻¹ (u₀ − u_target) (least squares), rotated back to the inertial
        frame and clamped.
        """
        from . import control

        probe = np.zeros(4)
        u0 = np.empty(4)
        control(
            self.kind,
            np.ascontiguousarray(x, float),
            np.ascontiguousarray(ref, float),
            self.gains,
            probe,
            True,
            0.0,
            u0,
        )
        xi_h = np.linalg.lstsq(self.k_i, u0 - np.asarray(u_target, float), rcond=None)[0]
        c, s = math.cos(x[8]), math.sin(x[8])
        xi = np.array([c * xi_h[0] - s * xi_h[1], s * xi_h[0] + c * xi_h[1], xi_h[2], xi_h[3]])
        lim = self.gains[G_ILIM : G_ILIM + 4]
        self.state[:] = np.clip(xi, -lim, lim)

    def info(self) -> dict:
        return {
            "controller": self.name,
            "Q_diag": np.diag(self.q).tolist(),
            "Qi_diag": np.diag(self.qi).tolist(),
            "R_diag": np.diag(self.r).tolist(),
            "int_limit": self.gains[G_ILIM : G_ILIM + 4].tolist(),
            "K_x": self.k_x.tolist(),
            "K_i": self.k_i.tolist(),
            "max_tilt": self.max_tilt,
            "accel_ff": self.accel_ff,
        }
