"""Controllers: PD cascade, LQR, LQI behind one interface (see :mod:`.base`)."""

from __future__ import annotations

from sim_bridge.jit import jit
from sim_bridge.vehicle import VehicleParams

from .base import KIND_LQI, KIND_LQR, KIND_PD, Controller
from .lqi import LQIController, lqi_law
from .lqr import LQRController, lqr_law
from .pd import PDController, pd_law

CONTROLLERS = {"pd": PDController, "lqr": LQRController, "lqi": LQIController}
BY_KIND = {KIND_PD: "pd", KIND_LQR: "lqr", KIND_LQI: "lqi"}


@jit
def control(kind, x, ref, gains, state, saturated, dt, u_out):
    """Run the law of controller ``kind`` (KIND_PD / KIND_LQR / KIND_LQI)."""
    if kind == KIND_PD:
        pd_law(x, ref, gains, state, saturated, dt, u_out)
    elif kind == KIND_LQR:
        lqr_law(x, ref, gains, state, saturated, dt, u_out)
    else:
        lqi_law(x, ref, gains, state, saturated, dt, u_out)


def make_controller(name: str, vehicle: VehicleParams | None = None, **options) -> Controller:
    """Build a controller by name ('pd', 'lqr', 'lqi') with its default design."""
    key = str(name).lower()
    if key not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}: choose one of {', '.join(CONTROLLERS)}")
    return CONTROLLERS[key](vehicle or VehicleParams(), **options)


__all__ = [
    "BY_KIND",
    "CONTROLLERS",
    "Controller",
    "KIND_LQI",
    "KIND_LQR",
    "KIND_PD",
    "LQIController",
    "LQRController",
    "PDController",
    "control",
    "make_controller",
]
