"""Controllers: PD cascade, LQR, LQI behind one interface (see :mod:`.base`)."""

from __future__ import annotations

from sim_bridge.jit import jit_inline
from sim_bridge.vehicle import VehicleParams

from .base import KIND_LQI, KIND_LQR, KIND_PD, Controller
from .lqi import LQIController, lqi_commit, lqi_law
from .lqr import LQRController, lqr_commit, lqr_law
from .pd import PDController, pd_commit, pd_law

CONTROLLERS = {"pd": PDController, "lqr": LQRController, "lqi": LQIController}
BY_KIND = {KIND_PD: "pd", KIND_LQR: "lqr", KIND_LQI: "lqi"}


@jit_inline
def control(kind, x, ref, gains, state, dt, u_out):
    """Run the law of controller ``kind`` (KIND_PD / KIND_LQR / KIND_LQI): U into ``u_out``."""
    if kind == KIND_PD:
        pd_law(x, ref, gains, state, dt, u_out)
    elif kind == KIND_LQR:
        lqr_law(x, ref, gains, state, dt, u_out)
    else:
        lqi_law(x, ref, gains, state, dt, u_out)


@jit_inline
def commit(kind, gains, state, u, sat):
    """After allocating ``u`` with saturation mask ``sat``: update the law's memory."""
    if kind == KIND_PD:
        pd_commit(gains, state, u, sat)
    elif kind == KIND_LQR:
        lqr_commit(gains, state, u, sat)
    else:
        lqi_commit(gains, state, u, sat)


def make_controller(name: str, vehicle: VehicleParams | None = None, **options) -> Controller:
    """Build a controller by name ('pd', 'lqr', 'lqi'); unset options take the parameter table's defaults."""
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
    "commit",
    "control",
    "make_controller",
]
