"""Tracking metrics of one run (paper §IV) as plain numbers.

*Tracking error* (the paper's): shortest Euclidean distance from the vehicle to the
reference **path** (the whole geometric curve), blind to lag along it. *Time error*:
‖p(t) − r(t)‖ to the moving reference point.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from sim_bridge.jit import jit


def path_distance(points: np.ndarray, path: np.ndarray, k: int = 6, tree: cKDTree | None = None) -> np.ndarray:
    """Distance (m) from each of ``points`` (n, 3) to the polyline ``path`` (m, 3).

    Exact point-to-segment distances over the segments next to the ``k`` nearest vertices;
    exact whenever the path's vertices are closer together than the distances measured.
    ``tree``: a ``cKDTree(path)`` to reuse when many runs share one path.
    """
    points = np.ascontiguousarray(points, dtype=float)
    path = np.ascontiguousarray(path, dtype=float)
    if points.ndim != 2 or points.shape[1] != 3 or path.ndim != 2 or path.shape[1] != 3:
        raise ValueError(f"path_distance: need (n, 3) points and (m, 3) path, got {points.shape}, {path.shape}")
    if len(path) == 1 or np.allclose(path, path[0]):
        return np.linalg.norm(points - path[0], axis=1)
    k = min(k, len(path))
    _, idx = (tree or cKDTree(path)).query(points, k=k)
    idx = np.ascontiguousarray(np.reshape(idx, (len(points), k)), dtype=np.int64)
    out = np.empty(len(points))
    _segment_distances(points, path, idx, out)
    return out


@jit
def _segment_distances(points, path, idx, out):
    """out[i] = least distance from points[i] to the segments before and after each vertex idx[i, :]."""
    last = path.shape[0] - 2
    for i in range(points.shape[0]):
        best = np.inf
        for c in range(idx.shape[1]):
            for j0 in (idx[i, c] - 1, idx[i, c]):
                j = min(max(j0, 0), last)
                ab0 = path[j + 1, 0] - path[j, 0]
                ab1 = path[j + 1, 1] - path[j, 1]
                ab2 = path[j + 1, 2] - path[j, 2]
                ap0 = points[i, 0] - path[j, 0]
                ap1 = points[i, 1] - path[j, 1]
                ap2 = points[i, 2] - path[j, 2]
                s = (ap0 * ab0 + ap1 * ab1 + ap2 * ab2) / max(ab0 * ab0 + ab1 * ab1 + ab2 * ab2, 1e-18)
                s = min(max(s, 0.0), 1.0)
                d0, d1, d2 = ap0 - s * ab0, ap1 - s * ab1, ap2 - s * ab2
                d = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                if d < best:
                    best = d
        out[i] = best


def _stats(err: np.ndarray, t: np.ndarray, t_transient: float) -> dict:
    post = err[t >= t_transient]
    return {
        "mean": float(err.mean()),
        "max": float(err.max()),
        "post_transient_mean": float(post.mean()) if post.size else None,
        "post_transient_max": float(post.max()) if post.size else None,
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
    """All metrics of one run. ``result`` is a :class:`autopilot.simulation.SimResult`."""
    out = {
        "status": result.reason,
        "ok": result.ok,
        "flown_s": float(result.steps * result.dt),
        "rotor_saturation_s": result.saturation_time,
    }
    if not result.ok:
        return out  # a diverged run reports why, never NaN metrics
    out.update(
        track_metrics(
            result.t,
            result.x[:, 0:3],
            result.ref[:, 0:3],
            path,
            result.dt,
            t_transient,
            wind_window,
            corners,
            corner_window,
            recover_tol,
        )
    )
    return out


def track_metrics(
    t: np.ndarray,
    p: np.ndarray,
    p_ref: np.ndarray,
    path: np.ndarray,
    dt: float,
    t_transient: float = 10.0,
    wind_window=None,
    corners=(),
    corner_window: float = 2.0,
    recover_tol: float = 0.1,
    tree: cKDTree | None = None,
) -> dict:
    """Tracking metrics from positions ``p`` (n, 3) at times ``t`` (n,), references ``p_ref`` (n, 3).

    The one implementation behind the benchmark (:func:`run_metrics`) and the sweeps.
    """
    e_path = path_distance(p, path, tree=tree)
    e_time = np.linalg.norm(p - p_ref, axis=1)
    out = {"tracking_error": _stats(e_path, t, t_transient), "time_error": _stats(e_time, t, t_transient)}
    out["tracking_error"]["final"] = float(e_path[-1])
    out["tracking_error"]["rms"] = float(np.sqrt(np.mean(e_path**2)))
    if wind_window is not None:
        t_on, t_off = wind_window
        during = (t >= t_on) & (t <= t_off)
        last = (t >= t_off - 10.0) & (t <= t_off)
        recovered = None
        above = np.nonzero(during & (e_path >= recover_tol))[0]
        if during.any():
            t_last_above = t[above[-1]] if above.size else t_on
            if t_last_above < t_off - dt:
                recovered = float(t_last_above - t_on)
        out["wind"] = {
            "peak_tracking_error": float(e_path[during].max()) if during.any() else None,
            "last10s_mean_tracking_error": float(e_path[last].mean()) if last.any() else None,
            "peak_time_error": float(e_time[during].max()) if during.any() else None,
            "recovery_s": recovered,  # time after onset from which error stays < recover_tol
            "recover_tol_m": recover_tol,
        }
    if len(corners):
        over = []
        for tc in corners:
            w = (t >= tc) & (t <= tc + corner_window)
            if w.any():
                over.append(float(e_path[w].max()))
        out["corners"] = {  # a flight that ends before the first corner has none to measure
            "count": len(over),
            "max_overshoot": max(over) if over else None,
            "mean_overshoot": float(np.mean(over)) if over else None,
        }
    return out


def error_series(result, path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(path error, time error) arrays of a run, for plots."""
    p = result.x[:, 0:3]
    return path_distance(p, path), np.linalg.norm(p - result.ref[:, 0:3], axis=1)
