"""Cascaded PD (paper §III-A): position PD → desired acceleration → thrust and roll/pitch
set-points; attitude PD with the derivative filtered as K_d·N s/(s + N).

Defaults are Table II's gains. Table II's roll/pitch pair (1.17, 0.277) is not what
K_p = I_xx ω_n² gives for ω_n = 6 rad/s (0.27, 0.064); it is the pair for which the
paper's Bode claim (phase margin 63.6° at 36.4 rad/s) holds, so it is kept as the default.
Yaw, altitude and position gains do follow the paper's formulas.
"""

from __future__ import annotations

import math

import numpy as np

from sim_bridge.jit import jit

from ..mathutil import clamp, wrap_pi
from .base import KIND_PD, Controller

# Gains layout.
G_KP_ATT, G_KD_ATT, G_KP_YAW, G_KD_YAW, G_KP_Z, G_KD_Z, G_KP_XY, G_KD_XY = range(8)
G_N, G_MASS, G_G, G_MAX_TILT, G_ACC_FF = range(8, 13)
N_GAINS = 13
# State layout: low-passed attitude errors (for the filtered derivative), init flag.
S_W_PHI, S_W_THETA, S_W_PSI, S_INIT = range(4)
N_STATE = 4


@jit
def pd_law(x, ref, gains, st, saturated, dt, u_out):
    m = gains[G_MASS]
    g = gains[G_G]
    kp, kd = gains[G_KP_XY], gains[G_KD_XY]
    # Outer loop: position PD gives a force, hence a desired acceleration.
    ax = (kp * (ref[0] - x[0]) + kd * (ref[3] - x[3])) / m
    ay = (kp * (ref[1] - x[1]) + kd * (ref[4] - x[4])) / m
    fz = gains[G_KP_Z] * (ref[2] - x[2]) + gains[G_KD_Z] * (ref[5] - x[5])
    if gains[G_ACC_FF] != 0.0:
        ax += ref[6]
        ay += ref[7]
        fz += m * ref[8]
    psi = x[8]
    cps, sps = math.cos(psi), math.sin(psi)
    tilt = gains[G_MAX_TILT]
    # Small-angle inverse of eqs 3–4 in the heading frame.
    theta_d = clamp((ax * cps + ay * sps) / g, -tilt, tilt)
    phi_d = clamp((ax * sps - ay * cps) / g, -tilt, tilt)
    cc = math.cos(x[6]) * math.cos(x[7])
    if cc < 0.2:
        cc = 0.2
    u_out[0] = max(0.0, (m * g + fz) / cc)

    # Inner loop: PD with derivative K_d·N s/(s+N), discretised exactly for a held error.
    e_phi = phi_d - x[6]
    e_theta = theta_d - x[7]
    e_psi = wrap_pi(ref[9] - psi)
    n = gains[G_N]
    if st[S_INIT] == 0.0:  # no derivative kick on the first step
        st[S_W_PHI], st[S_W_THETA], st[S_W_PSI], st[S_INIT] = e_phi, e_theta, e_psi, 1.0
    d_phi = e_phi - st[S_W_PHI]
    d_theta = e_theta - st[S_W_THETA]
    d_psi = wrap_pi(e_psi - st[S_W_PSI])
    u_out[1] = gains[G_KP_ATT] * e_phi + gains[G_KD_ATT] * n * d_phi
    u_out[2] = gains[G_KP_ATT] * e_theta + gains[G_KD_ATT] * n * d_theta
    u_out[3] = gains[G_KP_YAW] * e_psi + gains[G_KD_YAW] * n * d_psi
    alpha = 1.0 - math.exp(-n * dt)
    st[S_W_PHI] += alpha * d_phi
    st[S_W_THETA] += alpha * d_theta
    st[S_W_PSI] = wrap_pi(st[S_W_PSI] + alpha * d_psi)


class PDController(Controller):
    """Cascaded PD with Table II's gains by default (units: N/m, N s/m, N m/rad, N m s/rad)."""

    kind = KIND_PD
    name = "pd"

    def __init__(
        self,
        vehicle,
        kp_att: float = 1.17,
        kd_att: float = 0.277,
        kp_yaw: float = 0.208,
        kd_yaw: float = 0.074,
        kp_z: float = 10.40,
        kd_z: float = 3.68,
        kp_xy: float = 1.46,
        kd_xy: float = 1.56,
        n_filter: float = 100.0,
        max_tilt: float = 0.6,
        accel_ff: bool = False,
    ) -> None:
        super().__init__(vehicle)
        values = dict(
            kp_att=kp_att,
            kd_att=kd_att,
            kp_yaw=kp_yaw,
            kd_yaw=kd_yaw,
            kp_z=kp_z,
            kd_z=kd_z,
            kp_xy=kp_xy,
            kd_xy=kd_xy,
            n_filter=n_filter,
            max_tilt=max_tilt,
        )
        for key, val in values.items():
            if not (isinstance(val, (int, float)) and math.isfinite(val) and val > 0.0):
                raise ValueError(f"PD gain {key}={val!r}: must be a finite number > 0")
        if max_tilt >= math.pi / 2:
            raise ValueError(f"PD gain max_tilt={max_tilt!r}: must be below π/2 rad")
        self.params = {**values, "accel_ff": bool(accel_ff)}
        g = np.zeros(N_GAINS)
        g[G_KP_ATT], g[G_KD_ATT] = kp_att, kd_att
        g[G_KP_YAW], g[G_KD_YAW] = kp_yaw, kd_yaw
        g[G_KP_Z], g[G_KD_Z] = kp_z, kd_z
        g[G_KP_XY], g[G_KD_XY] = kp_xy, kd_xy
        g[G_N], g[G_MASS], g[G_G] = n_filter, vehicle.mass, vehicle.gravity
        g[G_MAX_TILT], g[G_ACC_FF] = max_tilt, 1.0 if accel_ff else 0.0
        self.gains = g
        self.state = np.zeros(N_STATE)

    def reset(self) -> None:
        self.state[:] = 0.0

    def info(self) -> dict:
        return {"controller": self.name, **self.params}
