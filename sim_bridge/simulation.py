"""Offline closed-loop simulation of one vehicle: a trajectory, a controller, a disturbance."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from autopilot.controllers import Controller
from autopilot.trajectories import Trajectory

from .clock import REASONS, RUN_OK, run_loop
from .vehicle import VehicleParams
from .wind import Disturbance, NoWind

DEFAULT_DT = 0.005  # s, the paper's Ts


@dataclass
class SimResult:
    """Arrays of one run; row k of ``x`` and ``ref`` is time ``t[k]`` (x[0] = initial state)."""

    t: np.ndarray  # (n+1,)
    x: np.ndarray  # (n+1, 12)
    ref: np.ndarray  # (n+1, 11)
    u: np.ndarray  # (n, 4) commanded U1..U4
    omega_sq: np.ndarray  # (n, 4) rotor speeds squared applied
    saturated: np.ndarray  # (n,) bool
    force: np.ndarray  # (n, 3) external force applied
    dt: float
    status: int = RUN_OK
    steps: int = 0
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == RUN_OK

    @property
    def reason(self) -> str:
        return REASONS[self.status]

    @property
    def saturation_time(self) -> float:
        """Seconds during which at least one rotor was clipped."""
        return float(np.count_nonzero(self.saturated[: self.steps]) * self.dt)


def initial_state(trajectory: Trajectory) -> np.ndarray:
    """At rest at the trajectory's start point, facing its start yaw."""
    r0 = trajectory.sample(0.0)
    x0 = np.zeros(12)
    x0[0:3] = r0[0:3]
    x0[8] = r0[9]
    return x0


def simulate(
    trajectory: Trajectory,
    controller: Controller,
    vehicle: VehicleParams | None = None,
    disturbance: Disturbance | None = None,
    duration: float | None = None,
    dt: float = DEFAULT_DT,
    x0: np.ndarray | None = None,
) -> SimResult:
    """Fly ``trajectory`` with ``controller`` on the nonlinear plant; stop early on divergence."""
    vehicle = vehicle or controller.vehicle
    disturbance = disturbance or NoWind()
    duration = trajectory.duration if duration is None else float(duration)
    if not (dt > 0 and np.isfinite(dt)):
        raise ValueError(f"dt={dt!r}: must be a positive step in seconds")
    n = int(round(duration / dt))
    t = np.arange(n + 1) * dt
    refs = np.ascontiguousarray(trajectory.sample(t))
    forces = np.ascontiguousarray(disturbance.forces(t[:-1]))
    x = np.array(initial_state(trajectory) if x0 is None else x0, dtype=float)
    if x.shape != (12,):
        raise ValueError(f"x0: expected shape (12,), got {x.shape}")
    xs = np.full((n + 1, 12), np.nan)
    us = np.zeros((n, 4))
    oms = np.zeros((n, 4))
    sats = np.zeros(n, dtype=np.bool_)
    controller.reset()
    status, steps = run_loop(
        x, refs, forces, controller.kind, controller.gains, controller.state, vehicle.to_array(), dt, xs, us, oms, sats
    )
    k = steps + 1  # rows of xs that were filled
    return SimResult(
        t=t[:k],
        x=xs[:k],
        ref=refs[:k],
        u=us[:steps],
        omega_sq=oms[:steps],
        saturated=sats[:steps],
        force=forces[:steps],
        dt=dt,
        status=int(status),
        steps=int(steps),
    )
