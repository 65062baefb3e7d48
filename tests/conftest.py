import numpy as np
import pytest

from sim_bridge.vehicle import VehicleParams


@pytest.fixture
def vehicle():
    return VehicleParams()


@pytest.fixture
def vp(vehicle):
    return vehicle.to_array()


def hover_omega_sq(vehicle):
    return np.full(4, vehicle.hover_omega**2)
