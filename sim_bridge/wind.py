"""Disturbances: an external force on the vehicle, inertial frame (z up), newtons.

Interface: ``force(t)`` → shape (3,); ``forces(ts)`` → shape (n, 3) for an array of times.
The force is held constant over each simulation step (sampled at the step's start).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np


class Disturbance(ABC):
    name = "disturbance"

    @abstractmethod
    def forces(self, ts) -> np.ndarray:
        """Force (N) at each time of ``ts``, shape (n, 3)."""

    def force(self, t: float) -> np.ndarray:
        return self.forces(np.array([float(t)]))[0]

    def describe(self) -> dict:
        return {"name": self.name}


class NoWind(Disturbance):
    name = "none"

    def forces(self, ts):
        return np.zeros((np.atleast_1d(ts).shape[0], 3))


class ConstantForce(Disturbance):
    """A constant force ``vector`` (N) applied for t_on ≤ t < t_off (the wind of scenario 2)."""

    name = "constant_force"

    def __init__(self, vector, t_on: float = 0.0, t_off: float = math.inf) -> None:
        v = np.asarray(vector, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError(f"wind force vector={vector!r}: need 3 finite numbers (N)")
        if not (t_off > t_on):
            raise ValueError(f"wind window t_on={t_on!r}, t_off={t_off!r}: need t_off > t_on")
        self.vector, self.t_on, self.t_off = v, float(t_on), float(t_off)

    def forces(self, ts):
        ts = np.atleast_1d(np.asarray(ts, dtype=float))
        on = (ts >= self.t_on) & (ts < self.t_off)
        return on[:, None] * self.vector[None, :]

    def describe(self):
        return {
            "name": self.name,
            "force_N": self.vector.tolist(),
            "t_on_s": self.t_on,
            "t_off_s": self.t_off if math.isfinite(self.t_off) else None,
        }
