"""Stability analysis (the paper's contribution 2) as plain numbers.

* PD inner loop: L(s) = (K_p + K_d·N s/(s+N)) / (I s²), gain and phase margins with
  their crossover frequencies (python-control ``stability_margins``).
* LQR and LQI: closed-loop eigenvalues of the linear model, the Riccati solution's
  smallest eigenvalue (P > 0) and the Lyapunov residual ‖A_clᵀP + P A_cl + Q + KᵀRK‖.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np

from sim_bridge.vehicle import VehicleParams

from .controllers import LQIController, LQRController, PDController

PAPER_PM_DEG = 63.6
PAPER_WC = 36.4


def pd_loop(kp: float, kd: float, inertia: float, n: float) -> ct.TransferFunction:
    """Open loop of one attitude axis: filtered PD times the double integrator 1/(I s²)."""
    s = ct.tf("s")
    return (kp + kd * n * s / (s + n)) / (inertia * s**2)


def _margins(loop) -> dict:
    gm, pm, _sm, w_pc, w_gc, _ws = ct.stability_margins(loop)
    return {
        "gain_margin_db": None if not math.isfinite(gm) else float(20 * math.log10(gm)),
        "gain_margin": "inf" if not math.isfinite(gm) else float(gm),
        "phase_crossover_rad_s": None if not math.isfinite(w_pc) else float(w_pc),
        "phase_margin_deg": float(pm),
        "gain_crossover_rad_s": float(w_gc),
    }


def lq_report(a, b, k, p, q, r) -> dict:
    a_cl = a - b @ k
    eig = np.linalg.eigvals(a_cl)
    resid = a_cl.T @ p + p @ a_cl + q + k.T @ r @ k
    return {
        "closed_loop_eigenvalues": [[float(z.real), float(z.imag)] for z in sorted(eig, key=lambda z: z.real)],
        "max_real_part": float(eig.real.max()),
        "all_stable": bool(eig.real.max() < 0),
        "riccati_min_eigenvalue": float(np.linalg.eigvalsh(0.5 * (p + p.T)).min()),
        "lyapunov_residual": float(np.linalg.norm(resid)),
    }


def analyze(
    vehicle: VehicleParams | None = None,
    pd: PDController | None = None,
    lqr: LQRController | None = None,
    lqi: LQIController | None = None,
) -> dict:
    vehicle = vehicle or VehicleParams()
    pd = pd or PDController(vehicle)
    lqr = lqr or LQRController(vehicle)
    lqi = lqi or LQIController(vehicle)
    g = pd.params
    roll = _margins(pd_loop(g["kp_att"], g["kd_att"], vehicle.ixx, g["n_filter"]))
    yaw = _margins(pd_loop(g["kp_yaw"], g["kd_yaw"], vehicle.izz, g["n_filter"]))
    return {
        "pd": {
            "roll_pitch": {**roll, "paper_phase_margin_deg": PAPER_PM_DEG, "paper_crossover_rad_s": PAPER_WC},
            "yaw": yaw,
            "gains": g,
        },
        "lqr": {
            **lq_report(lqr.a, lqr.b, lqr.k, lqr.p, lqr.q, lqr.r),
            "Q_diag": np.diag(lqr.q).tolist(),
            "R_diag": np.diag(lqr.r).tolist(),
        },
        "lqi": {
            **lq_report(lqi.a, lqi.b, lqi.k, lqi.p, lqi.q_aug, lqi.r),
            "Q_aug_diag": np.diag(lqi.q_aug).tolist(),
            "R_diag": np.diag(lqi.r).tolist(),
        },
    }


def format_report(rep: dict) -> str:
    rp, yw = rep["pd"]["roll_pitch"], rep["pd"]["yaw"]
    lines = ["Stability analysis (linear models about hover)", ""]
    lines.append("PD inner loop, L(s) = (Kp + Kd N s/(s+N)) / (I s^2):")
    for name, m in (("roll/pitch", rp), ("yaw", yw)):
        gm = (
            "infinite"
            if m["gain_margin"] == "inf"
            else f"{m['gain_margin_db']:.1f} dB at {m['phase_crossover_rad_s']:.2f} rad/s"
        )
        lines.append(
            f"  {name:<10} phase margin {m['phase_margin_deg']:6.2f} deg at {m['gain_crossover_rad_s']:6.2f} rad/s,"
            f" gain margin {gm}"
        )
    lines.append(f"  paper (roll/pitch): phase margin {PAPER_PM_DEG} deg at {PAPER_WC} rad/s, gain margin infinite")
    for key in ("lqr", "lqi"):
        r = rep[key]
        eig = r["closed_loop_eigenvalues"]
        slowest = max(eig, key=lambda z: z[0])
        fastest = min(eig, key=lambda z: z[0])
        pmin = r["riccati_min_eigenvalue"]
        lines += [
            "",
            f"{key.upper()}: {len(eig)} closed-loop eigenvalues, all Re < 0: {r['all_stable']}",
            f"  slowest {slowest[0]:.3f}{slowest[1]:+.3f}j, fastest {fastest[0]:.1f}{fastest[1]:+.1f}j",
            f"  Riccati P: smallest eigenvalue {pmin:.4g} (> 0: {pmin > 0})",
            f"  Lyapunov residual |A_cl'P + P A_cl + Q + K'RK| = {r['lyapunov_residual']:.3g}",
        ]
    return "\n".join(lines)
