"""The onboard EKF (EKF_TYPE 1) in the typical world: consistency (NEES within chi-square
bounds), convergence, delayed-state fusion of the late GPS, gating, and flights that stay
within stated bounds. The truth pass-through (EKF_TYPE 0) is exact."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from autopilot.controllers import make_controller
from autopilot.estimator.layout import ALL_GOOD, E_COV, E_FLAGS, E_MODE, F_GPS_GLITCH, MODE_NAV, N_ERR
from autopilot.simulation import Setup, simulate
from autopilot.trajectories import make_trajectory
from sim_bridge.state import ATT, N_STATE, POS, VEL, Z

# The two error processes this EKF does not model (it estimates no magnetometer bias and
# takes GPS error as white) are off in the consistency test: what is left, it models.
MATCHED = {"SIM_GPS_RW": 0.0, "SIM_MAG_RW": 0.0}


def _hover_setup(seed, figures=None, z=1.0, preroll=None):
    ctl = make_controller("lqr")
    x0 = np.zeros(N_STATE)
    x0[Z] = z
    s = Setup(ctl.vehicle, x0, world="typical", figures={"SIM_SEED": seed, **(figures or {})}, preroll=preroll)
    ctl.reset()
    ref = np.zeros(11)
    ref[2] = z
    return s, ctl, ref


def _nees(seed, seconds=40.0, every=20):
    s, ctl, ref = _hover_setup(seed, MATCHED)
    out = []
    for k in range(int(seconds / 0.005)):
        s.step(ctl, ref)
        if k % every:
            continue
        p = s.estimator.est[E_COV : E_COV + N_ERR * N_ERR].reshape(N_ERR, N_ERR)
        xh, x = s.estimator.xhat, s.world.x
        tilt = xh[ATT][:2] - x[ATT][:2]
        vel = xh[VEL] - x[VEL]
        pos = xh[POS] - x[POS]
        out.append(
            (
                tilt @ np.linalg.solve(p[0:2, 0:2], tilt),
                vel @ np.linalg.solve(p[3:6, 3:6], vel),
                pos @ np.linalg.solve(p[6:9, 6:9], pos),
            )
        )
    return np.array(out)


def test_nees_within_chi_square_bounds_over_a_flight():
    """10 seeded hovers of 40 s: at each sample time the NEES averaged over the runs must lie in
    the two-sided 95 % chi-square interval for tilt (2 dof), velocity (3) and position (3) at
    least 90 % of the time (consistency in Bar-Shalom's sense)."""
    runs = np.array([_nees(seed) for seed in range(1, 11)])
    mean = runs.mean(axis=0)
    n = runs.shape[0]
    for j, (what, dof) in enumerate((("tilt", 2), ("velocity", 3), ("position", 3))):
        lo, hi = chi2.ppf(0.025, n * dof) / n, chi2.ppf(0.975, n * dof) / n
        inside = np.mean((mean[:, j] >= lo) & (mean[:, j] <= hi))
        assert inside >= 0.9, f"{what}: NEES inside [{lo:.2f}, {hi:.2f}] only {100 * inside:.0f} % of the time"


def test_converges_on_the_ground_within_seconds():
    """From power-on at rest on the ground: attitude, then GPS-aided navigation (after the GPS
    checks pass for 1 s) with a horizontal 1σ under 1 m."""
    s, ctl, ref = _hover_setup(1, z=0.0, preroll=0.0)
    ref[:] = 0.0
    converged = None
    for k in range(int(10.0 / 0.005)):
        s.step(ctl, ref, armed=False)
        e = s.estimator
        if int(e.est[E_FLAGS]) & ALL_GOOD == ALL_GOOD and e.est[E_MODE] == MODE_NAV and e.pos_accuracy[0] < 1.0:
            converged = (k + 1) * 0.005
            break
    assert converged is not None and converged < 3.0, f"converged after {converged} s"
    assert np.all(np.isfinite(s.estimator.xhat))


def test_truth_pass_through_is_exact():
    tr = make_trajectory("helix")
    r = simulate(tr, make_controller("lqi"), duration=5.0)
    assert r.info["ekf_type"] == 0
    assert np.array_equal(r.xe[:-1], r.x[:-1])  # row k: the estimate flown at t[k], the state at t[k]


def test_delayed_state_fusion_handles_the_gps_latency():
    """On the helix (3.1 m/s), fusing the 120 ms-late GPS as if it were current (delay 0) makes
    the horizontal estimate ~3× worse than comparing it with the state of when it was taken."""
    tr = make_trajectory("helix")

    def rms(delay):
        r = simulate(
            tr, make_controller("lqr"), world="typical", figures={"SIM_SEED": 2, **MATCHED},
            ekf={"EKF_GPS_DELAY": delay}, duration=30.0,
        )  # fmt: skip
        return float(np.sqrt(np.mean(np.sum((r.xe[:, :2] - r.x[:, :2]) ** 2, axis=1))))

    compensated, naive = rms(0.11), rms(0.0)
    assert compensated < 0.15
    assert naive > 2.0 * compensated


def test_a_gps_jump_is_gated_not_followed():
    """A 'wrong' GPS (a sudden 30 m offset east, a glitch) is rejected: the estimate stays with
    the vehicle and reports a GPS glitch; after EKF_NOAID_TOUT of rejection it resets to GPS."""
    s, ctl, ref = _hover_setup(3, MATCHED)
    for _ in range(400):
        s.step(ctl, ref)
    s.world.inject("gps", 4)  # FAILURE_TYPE_WRONG
    glitch = False
    for _ in range(int(3.0 / 0.005)):
        s.step(ctl, ref)
        err = np.linalg.norm(s.estimator.xhat[0:2] - s.world.x[0:2])
        assert err < 2.0, f"estimate followed the jump ({err:.1f} m)"
        glitch |= bool(int(s.estimator.est[E_FLAGS]) & F_GPS_GLITCH)
    assert glitch


@pytest.mark.parametrize("traj, bound", [("hover", 5.0), ("helix", 6.0)])
@pytest.mark.parametrize("ctl", ["pd", "lqr"])
def test_flights_in_the_typical_world_stay_within_bounds(traj, bound, ctl):
    """Seeds 1–3, the typical world's default figures (the GPS error walk included, from its
    stationary spread: a u-blox M8's 2.5 m CEP, 2.1 m per axis): the true tracking error stays
    under ``bound`` m (about 2.5σ of that error, radially, plus the law's own) and the tilt
    under 45° (the first GPS fix is a step of a few m, met by the raw law). The flight
    stack flies the GPS's idea of where it is; that is the error."""
    tr = make_trajectory(traj)
    for seed in (1, 2, 3):
        r = simulate(
            tr, make_controller(ctl), world="typical", figures={"SIM_SEED": seed}, duration=min(tr.duration, 60)
        )
        assert r.ok, r.reason
        err = np.linalg.norm(r.x[:, :3] - r.ref[:, :3], axis=1)
        assert err.max() < bound, f"seed {seed}: {err.max():.2f} m"
        # Within the laws' 0.6 rad (34°) tilt limit and what LQR's implied limit lets it overshoot.
        assert np.degrees(np.abs(r.x[:, 6:8]).max()) < 45.0
        assert np.all(np.isfinite(r.xe))
