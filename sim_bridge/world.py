"""The simulated world of one vehicle: plant, rotors, air, sensors and injected failures.

Two compiled halves of a step, around the flight stack's:

* :func:`world_sense` — the sensor frame for the step starting now (:mod:`sim_bridge.boundary`);
* :func:`world_advance` — the rotor command in; delay, rotor lag, wind and drag, one RK4
  step of the plant (eqs 1–9).

:class:`World` owns the arrays (truth ``x``, configuration ``wc``, state ``ws``, random
streams ``rng``, sensor frame ``sens``) for Python callers. Nothing here knows a controller.
"""

from __future__ import annotations

import math

import numpy as np

from . import earth
from .boundary import N_SENSOR
from .figures import BY_NAME, FIGURES, WORLDS
from .jit import jit_inline
from .motors import delayed, rotors
from .plant import body_from_inertial, inertial_from_body, plant_step_in, specific_force
from .rng import seed_streams
from .sensors import FAIL_OK, FAIL_STUCK, init_biases, q_reset, sense
from .state import N_STATE, PHI, PSI, THETA, VX, VY, VZ, Z
from .turbulence import gust
from .vehicle import VehicleParams
from .world_layout import (
    C_DRAG_CDA,
    C_DRAG_LIN,
    C_MAG_FIELD,
    C_ORIGIN_ALT,
    C_SEED,
    C_WIND_DIR,
    C_WIND_SPD,
    C_WIND_TURB,
    CONFIG,
    N_CONFIG,
    N_STREAMS,
    N_WSTATE,
    R_TURB,
    W_AIRSPEED,
    W_FAIL_ACC,
    W_FAIL_BARO,
    W_FAIL_GPS,
    W_FAIL_GYRO,
    W_FAIL_MAG,
    W_FAIL_MOTOR,
    W_FORCE,
    W_GUST,
    W_OMEGA,
    W_OMSQ,
    W_QBARO,
    W_QGPS,
    W_QIMU,
    W_QMAG,
    W_SENSE,
    W_STUCK_OMEGA,
    W_T,
    W_TURB,
    W_WORK,
)


@jit_inline
def world_sense(x, wc, ws, rng, vp, dt, sens):
    """The sensor frame for the step that starts now."""
    sense(x, wc, ws, rng, vp, dt, sens)


@jit_inline
def _air_force(x, wc, ws, rng, fext, dt):
    """External force over this step: the disturbance ``fext`` plus drag against the air
    (mean wind and turbulence), into ``ws[W_FORCE:]``. Drag: quadratic on the whole body,
    ½ρ·C_dA·|v|·v, and the rotors' linear drag in the rotor plane, −k·v (body x, y)."""
    for i in range(3):
        ws[W_FORCE + i] = fext[i]
    cda, lin, turb = wc[C_DRAG_CDA], wc[C_DRAG_LIN], wc[C_WIND_TURB]
    if cda <= 0.0 and lin <= 0.0 and turb <= 0.0:
        return
    d = math.radians(wc[C_WIND_DIR])
    wx = -wc[C_WIND_SPD] * math.sin(d)  # blowing from d: towards d + 180°
    wy = -wc[C_WIND_SPD] * math.cos(d)
    if turb > 0.0:
        gx, gy, gz = gust(ws[W_TURB : W_TURB + 5], rng, R_TURB, max(x[Z], 0.0), turb, x[VX] - wx, x[VY] - wy, dt)
    else:
        gx, gy, gz = 0.0, 0.0, 0.0
    ws[W_GUST], ws[W_GUST + 1], ws[W_GUST + 2] = gx, gy, gz
    ax, ay, az = x[VX] - wx - gx, x[VY] - wy - gy, x[VZ] - gz
    ws[W_AIRSPEED], ws[W_AIRSPEED + 1], ws[W_AIRSPEED + 2] = ax, ay, az
    if cda > 0.0:
        k = 0.5 * earth.air_density(wc[C_ORIGIN_ALT] + x[Z]) * cda * math.sqrt(ax * ax + ay * ay + az * az)
        ws[W_FORCE] -= k * ax
        ws[W_FORCE + 1] -= k * ay
        ws[W_FORCE + 2] -= k * az
    if lin > 0.0:
        bx, by, _ = body_from_inertial(x[PHI], x[THETA], x[PSI], ax, ay, az)
        fx, fy, fz = inertial_from_body(x[PHI], x[THETA], x[PSI], -lin * bx, -lin * by, 0.0)
        ws[W_FORCE] += fx
        ws[W_FORCE + 1] += fy
        ws[W_FORCE + 2] += fz


@jit_inline
def world_advance(x, wc, ws, rng, vp, fext, cmd, dt):
    """Apply the rotor command ``cmd`` (Ω², rad²/s²) and the disturbance ``fext`` (N, ENU) over
    one step of ``dt``. Returns the plant's status (:mod:`sim_bridge.plant` ``PLANT_*``)."""
    delayed(wc, ws, cmd, dt)
    rotors(wc, ws, rng, vp, dt)
    _air_force(x, wc, ws, rng, fext, dt)
    f = W_FORCE
    status = plant_step_in(x, ws, W_OMSQ, ws[f], ws[f + 1], ws[f + 2], vp, dt, ws, W_WORK)
    ws[W_T] += dt
    return status


# ---- Python side ----------------------------------------------------------------------------
def preset(world: str) -> dict:
    """Every figure's value in ``world`` ('paper' or 'typical')."""
    if world not in WORLDS:
        raise ValueError(f"world {world!r}: choose one of {', '.join(WORLDS)}")
    return {f.name: getattr(f, world) for f in FIGURES}


def check_figure(name: str, value) -> float:
    """``value`` for figure ``name`` if it is in range; else ValueError naming both."""
    f = BY_NAME.get(name)
    if f is None:
        raise ValueError(f"unknown world figure {name!r}")
    v = float(value)
    if not (math.isfinite(v) and f.min <= v <= f.max):
        raise ValueError(f"{name}={value!r}: outside [{f.min:g}, {f.max:g}] {f.unit}".rstrip())
    if f.kind == "int" and v != round(v):
        raise ValueError(f"{name}={value!r}: must be an integer")
    return v


def config_array(values: dict, origin_alt: float = 0.0) -> np.ndarray:
    """Pack figure values (every figure; see :func:`preset`) into the kernels' config array."""
    missing = [f.name for f in FIGURES if f.name not in values]
    if missing:
        raise ValueError(f"world figures missing: {', '.join(missing)}")
    wc = np.zeros(N_CONFIG)
    for slot in CONFIG.slots:
        if slot.name in BY_NAME:
            wc[slot.offset] = check_figure(slot.name, values[slot.name])
    wc[C_ORIGIN_ALT] = float(origin_alt)
    wc[C_MAG_FIELD : C_MAG_FIELD + 3] = earth.mag_field_enu_ut()
    return wc


FAIL_SLOTS = {"gyro": W_FAIL_GYRO, "accel": W_FAIL_ACC, "mag": W_FAIL_MAG, "baro": W_FAIL_BARO, "gps": W_FAIL_GPS}


class World:
    """One world's arrays, seeded and ready: ``x`` is the ground truth (layout sim_bridge.state)."""

    def __init__(
        self,
        vehicle: VehicleParams | None = None,
        values: dict | None = None,
        origin_alt: float = 0.0,
        sense: bool = True,
        x0=None,
    ) -> None:
        self.vehicle = vehicle or VehicleParams()
        self.vp = self.vehicle.to_array()
        self.wc = config_array(values or preset("paper"), origin_alt)
        self.ws = np.zeros(N_WSTATE)
        self.rng = np.zeros((N_STREAMS, 4), dtype=np.uint64)
        self.sens = np.zeros(N_SENSOR)
        self.x = np.zeros(N_STATE)
        self._sense = sense
        self.reset(x0)

    def reset(self, x0=None) -> None:
        """Back to time 0: state ``x0`` (default at rest at the origin), fresh random streams
        from SIM_SEED, new turn-on biases, empty queues, no failures."""
        self.x[:] = 0.0 if x0 is None else np.asarray(x0, dtype=float)
        self.ws[:] = 0.0
        self.ws[W_SENSE] = 1.0 if self._sense else 0.0
        self.rng[:] = seed_streams(int(self.wc[C_SEED]), N_STREAMS)
        for q in (W_QIMU, W_QBARO, W_QMAG, W_QGPS):
            q_reset(self.ws, q)
        init_biases(self.wc, self.ws, self.rng)

    def configure(self, values: dict, origin_alt: float | None = None) -> None:
        """New figure values from now on (the state and the random streams carry on)."""
        alt = self.wc[C_ORIGIN_ALT] if origin_alt is None else origin_alt
        self.wc[:] = config_array(values, alt)

    @property
    def t(self) -> float:
        return float(self.ws[W_T])

    def inject(self, unit: str, ftype: int, instance: int = 0) -> None:
        """Set the failure of ``unit`` ('gyro', 'accel', 'mag', 'baro', 'gps' or 'motor'; motor
        ``instance`` 1–4, 0 = all) to FAILURE_TYPE ``ftype`` (0 = back to normal)."""
        if unit == "motor":
            rotors_hit = range(4) if instance == 0 else [instance - 1]
            for i in rotors_hit:
                self.ws[W_FAIL_MOTOR + i] = ftype
                if ftype == FAIL_STUCK:
                    self.ws[W_STUCK_OMEGA + i] = self.ws[W_OMEGA + i]
            return
        self.ws[FAIL_SLOTS[unit]] = ftype

    def failures(self) -> dict:
        """The failures in force: unit → FAILURE_TYPE (motors as 'motor1'..'motor4')."""
        out = {u: int(self.ws[s]) for u, s in FAIL_SLOTS.items() if self.ws[s] != FAIL_OK}
        out.update({f"motor{i + 1}": int(self.ws[W_FAIL_MOTOR + i]) for i in range(4) if self.ws[W_FAIL_MOTOR + i]})
        return out

    def sense(self, dt: float) -> np.ndarray:
        world_sense(self.x, self.wc, self.ws, self.rng, self.vp, dt, self.sens)
        return self.sens

    def advance(self, cmd, fext, dt: float) -> int:
        return world_advance(self.x, self.wc, self.ws, self.rng, self.vp, fext, cmd, dt)

    @property
    def rotor_speeds(self) -> np.ndarray:
        return self.ws[W_OMEGA : W_OMEGA + 4]

    @property
    def omega_sq(self) -> np.ndarray:
        """Ω² the rotors applied over the last step."""
        return self.ws[W_OMSQ : W_OMSQ + 4]

    @property
    def force(self) -> np.ndarray:
        """External force (disturbance + drag) applied over the last step, N, ENU."""
        return self.ws[W_FORCE : W_FORCE + 3]

    def specific_force(self) -> tuple[float, float, float]:
        """What an ideal accelerometer reads now (m/s², body FLU): ground truth."""
        return specific_force(self.x, self.omega_sq, self.force, self.vp)

    def airspeed(self) -> float:
        """Speed through the air over the last step (m/s; ground speed in still air)."""
        a = self.ws[W_AIRSPEED : W_AIRSPEED + 3]
        if not np.any(a):
            return float(np.linalg.norm(self.x[VX : VZ + 1]))
        return float(np.linalg.norm(a))
