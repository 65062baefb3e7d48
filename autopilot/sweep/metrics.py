"""What a study can measure: one table of per-flight metrics (name, unit, meaning, needs).

Each metric reads one number out of :func:`autopilot.metrics.track_metrics`, the function
behind the benchmark's table, so a sweep flight at the nominal point reports exactly the
benchmark's figures. *Tracking error* is the distance to the path (the paper's metric);
*time error* the distance to the moving reference point.
"""

from __future__ import annotations

from dataclasses import dataclass

NEEDS_WIND = "wind"
NEEDS_CORNERS = "corners"


@dataclass(frozen=True)
class Metric:
    name: str
    unit: str
    path: tuple  # keys into track_metrics' result
    description: str
    needs: str | None = None

    def read(self, m: dict) -> float:
        """The metric's value from a track_metrics result; NaN when it has none (never recovered)."""
        for key in self.path:
            m = m.get(key) if isinstance(m, dict) else None
        return float("nan") if m is None else float(m)


METRICS = {
    m.name: m
    for m in (
        Metric("mean_error", "m", ("tracking_error", "mean"), "mean tracking error over the flight"),
        Metric("rms_error", "m", ("tracking_error", "rms"), "root-mean-square tracking error"),
        Metric("max_error", "m", ("tracking_error", "max"), "largest tracking error"),
        Metric(
            "post_transient_error",
            "m",
            ("tracking_error", "post_transient_mean"),
            "mean tracking error after the scenario's start transient (10 s; 2 s for letters)",
        ),
        Metric("final_error", "m", ("tracking_error", "final"), "tracking error at the end of the flight"),
        Metric("mean_time_error", "m", ("time_error", "mean"), "mean distance to the moving reference point"),
        Metric("max_time_error", "m", ("time_error", "max"), "largest distance to the moving reference point"),
        Metric(
            "wind_peak_error",
            "m",
            ("wind", "peak_tracking_error"),
            "largest tracking error while the force acts",
            NEEDS_WIND,
        ),
        Metric(
            "wind_last10s_error",
            "m",
            ("wind", "last10s_mean_tracking_error"),
            "mean tracking error over the last 10 s of the force",
            NEEDS_WIND,
        ),
        Metric(
            "wind_recovery_s",
            "s",
            ("wind", "recovery_s"),
            "time after the onset from which the error stays below 0.1 m while the force acts (empty: never)",
            NEEDS_WIND,
        ),
        Metric(
            "corner_max_overshoot",
            "m",
            ("corners", "max_overshoot"),
            "largest tracking error within 2 s after a corner",
            NEEDS_CORNERS,
        ),
        Metric(
            "corner_mean_overshoot",
            "m",
            ("corners", "mean_overshoot"),
            "mean over the corners of the largest error within 2 s after each",
            NEEDS_CORNERS,
        ),
    )
}
