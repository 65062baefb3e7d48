"""Metrics on paths with a known answer; the stability analysis against the paper."""

import numpy as np
import pytest

from autopilot.analysis import analyze
from autopilot.metrics import path_distance


def test_path_distance_to_a_line_and_a_circle():
    line = np.array([[0.0, 0, 0], [10.0, 0, 0]])
    pts = np.array([[5.0, 3.0, 4.0], [-3.0, 4.0, 0.0], [12.0, 0.0, 0.0]])
    assert np.allclose(path_distance(pts, line), [5.0, 5.0, 2.0])
    ang = np.linspace(0, 2 * np.pi, 20001)
    circle = np.c_[2 * np.cos(ang), 2 * np.sin(ang), np.zeros_like(ang)]
    pts = np.array([[2.5, 0, 0], [0, 1.2, 0], [0, 0, 1.0]])
    assert np.allclose(path_distance(pts, circle), [0.5, 0.8, np.sqrt(5.0)], atol=1e-6)


def test_pd_margins_reproduce_the_paper():
    rp = analyze()["pd"]["roll_pitch"]
    assert rp["phase_margin_deg"] == pytest.approx(63.6, abs=0.5)
    assert rp["gain_crossover_rad_s"] == pytest.approx(36.4, abs=0.5)
    assert rp["gain_margin"] == "inf"


@pytest.mark.parametrize("key", ["lqr", "lqi"])
def test_lq_designs_are_stable_with_positive_riccati_solution(key):
    r = analyze()[key]
    assert r["all_stable"] and r["max_real_part"] < 0
    assert len(r["closed_loop_eigenvalues"]) == (12 if key == "lqr" else 16)
    assert r["riccati_min_eigenvalue"] > 0
    assert r["lyapunov_residual"] < 1e-8
