"""Linearisation of eqs 1–9 about hover (φ = θ = ψ = 0, U1 = m g), the model LQR/LQI design on.

State order as :mod:`sim_bridge.state`; input δu = [U1 − m g, U2, U3, U4].
"""

from __future__ import annotations

import numpy as np

from sim_bridge.vehicle import VehicleParams

# Rows of C picking the LQI outputs y = [x, y, z, psi] (eq 15).
LQI_OUTPUTS = (0, 1, 2, 8)


def hover_model(vehicle: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """Return (A, B), shapes (12, 12) and (12, 4), of the hover linearisation."""
    g, m = vehicle.gravity, vehicle.mass
    a = np.zeros((12, 12))
    a[0:3, 3:6] = np.eye(3)
    a[3, 7] = g  # ẍ = g θ
    a[4, 6] = -g  # ÿ = −g φ
    a[6:9, 9:12] = np.eye(3)  # Euler rates = body rates at hover
    b = np.zeros((12, 4))
    b[5, 0] = 1.0 / m
    b[9, 1] = 1.0 / vehicle.ixx
    b[10, 2] = 1.0 / vehicle.iyy
    b[11, 3] = 1.0 / vehicle.izz
    return a, b


def output_matrix() -> np.ndarray:
    """C (4 × 12) selecting x, y, z, ψ."""
    c = np.zeros((4, 12))
    for row, col in enumerate(LQI_OUTPUTS):
        c[row, col] = 1.0
    return c


def augmented_model(vehicle: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """Eq 15: Ã = [[A, 0], [−C, 0]], B̃ = [[B], [0]] with integral states for x, y, z, ψ."""
    a, b = hover_model(vehicle)
    c = output_matrix()
    aa = np.zeros((16, 16))
    aa[:12, :12] = a
    aa[12:, :12] = -c
    bb = np.zeros((16, 4))
    bb[:12] = b
    return aa, bb
