"""The flight stack's estimator: what every controller and the flight logic read as the
vehicle's state. ``EKF_TYPE`` 0 passes the ideal state sensor through (the paper's
assumption); 1 runs the onboard EKF (:mod:`.ekf`) on the IMU, magnetometer, barometer and GPS.

Input: the sensor frame (:mod:`sim_bridge.boundary`). Output: ``xhat``, 12 floats in the
plant's layout (:mod:`sim_bridge.state`), and the status in the state array (``E_FLAGS``:
ESTIMATOR_STATUS_FLAGS, test ratios, accuracies).
"""

from __future__ import annotations

import numpy as np

from sim_bridge.boundary import S_TIME, S_TRUTH
from sim_bridge.jit import jit_inline

from .ekf import N_SCRATCH, ekf_reset, ekf_step
from .layout import (
    ALL_GOOD,
    E_COV,
    E_FLAGS,
    E_GOOD,
    E_MODE,
    E_P,
    E_RATES,
    E_T,
    EC_TYPE,
    I_P,
    I_TH,
    I_V,
    MODE_NAV,
    N_ECONFIG,
    N_ERR,
    N_ESTATE,
)

EKF_TRUTH, EKF_ONBOARD = 0, 1


@jit_inline
def estimate(sens, ec, est, xhat, dt, scratch):
    """Update the estimate from one sensor frame."""
    if ec[EC_TYPE] == EKF_TRUTH:
        for i in range(12):
            xhat[i] = sens[S_TRUTH + i]
        est[E_T] = sens[S_TIME]
        est[E_MODE] = MODE_NAV
        est[E_FLAGS] = ALL_GOOD
        for i in range(3):
            est[E_RATES + i] = sens[S_TRUTH + 9 + i]
        return
    ekf_step(sens, ec, est, xhat, dt, scratch)


class Estimator:
    """The estimator's arrays: configuration ``ec``, state ``est``, estimate ``xhat``."""

    def __init__(self, ec: np.ndarray) -> None:
        if ec.shape != (N_ECONFIG,):
            raise ValueError(f"estimator config: expected shape ({N_ECONFIG},), got {ec.shape}")
        self.ec = ec
        self.est = np.zeros(N_ESTATE)
        self.xhat = np.zeros(12)
        self.scratch = np.zeros(N_SCRATCH)
        self.reset()

    def reset(self, start=(0.0, 0.0, 0.0)) -> None:
        """Forget everything; ``start`` (m, ENU) is where the vehicle is when it aligns (the
        origin for a vehicle on the ground at home, as PX4 assumes): it sets the barometer's
        zero. The horizontal part is held only until GPS navigation starts."""
        self.est[:] = 0.0
        self.xhat[:] = 0.0
        self.est[E_P : E_P + 3] = start
        ekf_reset(self.est)

    @property
    def flags(self) -> int:
        return int(self.est[E_FLAGS])

    def variance(self, index: int) -> float:
        return float(self.est[E_COV + index * N_ERR + index])

    @property
    def pos_accuracy(self) -> tuple[float, float]:
        """1σ horizontal and vertical position accuracy (m); 0 with the ideal sensor."""
        if self.ec[EC_TYPE] == EKF_TRUTH:
            return 0.0, 0.0
        h = (self.variance(I_P) + self.variance(I_P + 1)) ** 0.5
        return h, self.variance(I_P + 2) ** 0.5

    @property
    def vel_accuracy(self) -> float:
        if self.ec[EC_TYPE] == EKF_TRUTH:
            return 0.0
        return (self.variance(I_V) + self.variance(I_V + 1)) ** 0.5

    @property
    def attitude_sd(self) -> tuple[float, float, float]:
        if self.ec[EC_TYPE] == EKF_TRUTH:
            return 0.0, 0.0, 0.0
        return tuple(self.variance(I_TH + i) ** 0.5 for i in range(3))

    @property
    def last_good(self) -> np.ndarray:
        return self.est[E_GOOD : E_GOOD + 12]


__all__ = ["EKF_ONBOARD", "EKF_TRUTH", "Estimator", "estimate"]
