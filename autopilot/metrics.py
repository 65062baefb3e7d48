"""Tracking metrics of one run (paper §IV) as plain numbers.

*Tracking error* (the paper's): shortest Euclidean distance from the vehicle to the
reference **path** (the whole geometric curve), blind to lag along it. *Time error*:
‖p(t) − r(t)‖ to the moving reference point.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def path_distance(points: np.ndarray, path: np.ndarray, k: int = 6) -> np.ndarray:
    """Distance (m) from each of ``points`` (n, 3) to the polyline ``path`` (m, 3).

    Exact point-to-segment distances over the segments next to the ``k`` nearest vertices;
    exact whenever the path's vertices are closer together than the distances measured.
    """
    points = np.asarray(points, dtype=float)
    path = np.asarray(path, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or path.ndim != 2 or path.shape[1] != 3:
        raise ValueError(f"path_distance: need (n, 3) points and (m, 3) path, got {points.shape}, {path.shape}")
    if len(path) == 1 or np.allclose(path, path[0]):
        return np.linalg.norm(points - path[0], axis=1)
    k = min(k, len(path))
    _, idx = cKDTree(path).query(points, k=k)
    idx = np.atleast_2d(idx.T).T if k > 1 else idx[:, None]
    best = np.full(len(points), np.inf)
    for j0 in (idx - 1, idx):  # the segment before and after each near vertex
        j = np.clip(j0, 0, len(path) - 2)
        a, b = path[j], path[j + 1]
        ab = b - a
        denom = np.maximum(np.einsum("...i,...i", ab, ab), 1e-18)
        s = np.clip(np.einsum("...i,...i", points[:, None, :] - a, ab) / denom, 0.0, 1.0)
        d = np.linalg.norm(points[:, None, :] - (a + s[..., None] * ab), axis=-1)
        best = np.minimum(best, d.min(axis=1))
    return best


def _stats(err: np.ndarray, t: np.ndarray, t_transient: float) -> dict:
    post = err[t >= t_transient]
    return {
        "mean": float(err.mean()),
        "max": float(err.max()),
        "post_transient_mean": float(post.mean()) if post.size else None,
    }


def run_metrics(
    result,
    path: np.ndarray,
    t_transient: float = 10.0,
    wind_window=None,
    corners=(),
    corner_window: float = 2.0,
    recover_tol: float = 0.1,
) -> dict:
    """All metrics of one run. ``result`` is a :class:`sim_bridge.simulation.SimResult`."""
    out = {
        "status": result.reason,
        "ok": result.ok,
        "flown_s": float(result.steps * result.dt),
        "rotor_saturation_s": result.saturation_time,
    }
    if not result.ok:
        return out  # a diverged run reports why, never NaN metrics
    t, p = result.t, result.x[:, 0:3]
    e_path = path_distance(p, path)
    e_time = np.linalg.norm(p - result.ref[:, 0:3], axis=1)
    out["tracking_error"] = _stats(e_path, t, t_transient)
    out["time_error"] = _stats(e_time, t, t_transient)
    if wind_window is not None:
        t_on, t_off = wind_window
        during = (t >= t_on) & (t <= t_off)
        last = (t >= t_off - 10.0) & (t <= t_off)
        recovered = None
        above = np.nonzero(during & (e_path >= recover_tol))[0]
        if during.any():
            t_last_above = t[above[-1]] if above.size else t_on
            if t_last_above < t_off - result.dt:
                recovered = float(t_last_above - t_on)
        out["wind"] = {
            "peak_tracking_error": float(e_path[during].max()),
            "last10s_mean_tracking_error": float(e_path[last].mean()),
            "peak_time_error": float(e_time[during].max()),
            "recovery_s": recovered,  # time after onset from which error stays < recover_tol
            "recover_tol_m": recover_tol,
        }
    if len(corners):
        over = []
        for tc in corners:
            w = (t >= tc) & (t <= tc + corner_window)
            if w.any():
                over.append(float(e_path[w].max()))
        out["corners"] = {"count": len(over), "max_overshoot": max(over), "mean_overshoot": float(np.mean(over))}
    return out


def error_series(result, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(path error, time error) arrays of a run, for plots."""
    p = result.x[:, 0:3]
    return path_distance(p, path), np.linalg.norm(p - result.ref[:, 0:3], axis=1)
