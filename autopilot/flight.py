"""The flight core of the real-time vehicle: its simulated world, the estimator, the three
controllers built from the parameter table, the active one, and one 5 ms step
(:func:`autopilot.loop.sitl_step`, the step every path shares).

The flight logic reads ``est`` (the estimate); ``truth`` is the world's state, for the
ground-truth streams, metrics and tests. A step flies one of two levels: ``POSITION`` (the
position laws on ``ref``, layout :mod:`autopilot.reference`) or ``ATTITUDE`` (the attitude
part of the same law on ``aref``, layout :mod:`autopilot.controllers.attitude`: attitude
offboard, Altitude, Stabilized). Frame: the paper's (x east, y north, z up). No MAVLink here.

A motor test (:class:`MotorTest`, MAV_CMD_DO_MOTOR_TEST) spins rotors while disarmed: its steps
hand the compiled step the rotor command as an external law's U (eq 9 of the tested rotors'
Ω², which the allocation inverts exactly), so the world's rotors, delay and lag turn them.
"""

from __future__ import annotations

import math

import numpy as np

from sim_bridge.figures import FIGURES
from sim_bridge.plant import rotor_inputs
from sim_bridge.vehicle import P_OMEGA_MAX_SQ, VehicleParams
from sim_bridge.world import World

from .controllers import KIND_EXTERNAL, LQIController, PDController
from .controllers.attitude import A_THRUST, N_AREF
from .controllers.registry import by_kind, specs
from .estimator import Estimator
from .estimator.config import ekf_config
from .loop import LEVEL_ATTITUDE, LEVEL_POSITION, REASONS, RUN_OK, sitl_act, sitl_sense, sitl_step
from .params import ParamStore

POSITION, ATTITUDE = "position", "attitude"


class MotorTest:
    """Rotors spun while disarmed (PX4's actuator test): ``share[i]`` of rotor i's full thrust
    (Ω_max², the flight stack's figure; NaN: not under test) until simulation time ``until``.
    As PX4's ``ActuatorTest``, each rotor keeps its own value and every command restarts the one
    timeout."""

    def __init__(self) -> None:
        self.share = np.full(4, np.nan)
        self.until = 0.0

    def running(self) -> list[int]:
        """The rotors (0-based) turning under the test."""
        return [i for i in range(4) if math.isfinite(self.share[i]) and self.share[i] > 0.0]


def build_controllers(vehicle: VehicleParams, p) -> dict:
    """Every registered controller designed from parameter values ``p`` (a ParamStore or a dict
    of every parameter), by kind (:mod:`autopilot.controllers.registry`). Raises ValueError
    naming the controller and the reason if a design fails. With the table's defaults this
    is what :func:`autopilot.controllers.make_controller` builds for ``bench`` and ``sweep``
    (the MPC apart: here it has its real-time solver limit, ``LMPC_TIME_LIM``)."""
    out = {}
    for kind, spec in specs().items():
        try:
            out[kind] = spec.build(vehicle, p)
        except ValueError as exc:
            raise ValueError(f"{spec.name}: {exc}") from None
    return out


def world_figures(p) -> dict:
    """The world's figures from parameter values ``p``."""
    return {f.name: p[f.name] for f in FIGURES}


class FlightCore:
    """World, estimator and controllers, and one step. ``ref``, ``aref`` and ``force`` (the
    disturbance, N, paper frame) are set by the flight logic and the vehicle before ``step``."""

    def __init__(self, vehicle: VehicleParams, params: ParamStore, dt: float = 0.005, origin_alt: float = 0.0) -> None:
        self.vehicle = vehicle
        self.fvp = vehicle.to_array()  # the flight stack's own idea of its airframe
        self.params = params
        self.dt = dt
        self.origin_alt = origin_alt
        self.world = World(vehicle, world_figures(params), origin_alt=origin_alt, sense=True)
        self.estimator = Estimator(ekf_config(params, vehicle.gravity, origin_alt))
        self.ref = np.zeros(11)
        self.aref = np.zeros(N_AREF)
        self.level = POSITION
        self.force = np.zeros(3)
        self.u = np.zeros(4)
        self.omega_sq = np.zeros(4)  # the rotor command (Ω², rad²/s²) of the last step
        self.sat = 0  # the last allocation's saturation mask (autopilot.mixer SAT_*)
        self.motors_on = False
        self.fault = ""  # why the last step was refused, if it was
        self.law_faults = 0  # steps a Python law failed and its compiled fallback flew
        self.law_fault = ""  # the last such failure
        self._retired_fallbacks = 0  # solver fallbacks of controllers since re-designed
        self.controllers = build_controllers(vehicle, params)
        self.kind = int(params["CTL_TYPE"])
        self._match = None
        self._law_flew = None  # the Python law that flew the step being made, if one did
        self.motor_test: MotorTest | None = None  # rotors spun while disarmed (MAV_CMD_DO_MOTOR_TEST)
        self._testing = False  # this step flies the motor test (motors_on only for the compiled call)
        self._test_om = np.zeros(4)

    @property
    def t(self) -> float:
        return self.world.t

    @property
    def truth(self) -> np.ndarray:
        """The world's true state (layout sim_bridge.state); not for the flight logic."""
        return self.world.x

    @property
    def est(self) -> np.ndarray:
        """The estimate everything in the flight stack flies on (layout sim_bridge.state)."""
        return self.estimator.xhat

    @property
    def sens(self) -> np.ndarray:
        """The last sensor frame (sim_bridge.boundary)."""
        return self.world.sens

    @property
    def solver_fallbacks(self) -> int:
        """Steps on which an MPC (any built) flew its LQR gain because the solve failed."""
        return sum(getattr(c, "fallbacks", 0) for c in self.controllers.values()) + self._retired_fallbacks

    @property
    def controller(self):
        return self.controllers[self.kind]

    @property
    def controller_name(self) -> str:
        return by_kind(self.kind).name

    def warm_up(self) -> None:
        """Compile (or load from the cache) every kernel now, not in the first flying step."""
        w = World(self.vehicle, world_figures(self.params), self.origin_alt, x0=self.world.x)
        e = Estimator(self.estimator.ec.copy())
        for ctl in self.controllers.values():
            if not ctl.compiled:  # its attitude level is a compiled law's; its own law is Python
                ctl = _AttitudeOf(ctl)
            st = ctl.state.copy()
            u, om = np.zeros(4), np.zeros(4)
            aref = np.zeros(N_AREF)
            aref[A_THRUST] = -1.0
            for level in (LEVEL_POSITION, LEVEL_ATTITUDE):
                args = (w.x, w.wc, w.ws, w.rng, w.vp, np.zeros(3), w.sens, e.ec, e.est, e.xhat, e.scratch)
                sitl_step(*args, True, level, np.zeros(11), aref, ctl.kind, ctl.gains, st, self.fvp, self.dt, u, om)
            sitl_sense(w.x, w.wc, w.ws, w.rng, w.vp, w.sens, e.ec, e.est, e.xhat, e.scratch, self.dt)
            sitl_act(w.x, w.wc, w.ws, w.rng, w.vp, np.zeros(3), e.xhat, False, LEVEL_POSITION, np.zeros(11), aref,
                     ctl.kind, ctl.gains, st, self.fvp, self.dt, u, om)  # fmt: skip

    # ---- the world's and the estimator's configuration --------------------------------------
    def configure_world(self) -> None:
        """Take the world figures from the parameters (state and random streams carry on;
        a new SIM_SEED re-seeds the world's random processes from now)."""
        seed = self.world.wc[0]
        self.world.configure(world_figures(self.params))
        if self.world.wc[0] != seed:
            from sim_bridge.rng import seed_streams
            from sim_bridge.world_layout import N_STREAMS

            self.world.rng[:] = seed_streams(int(self.params["SIM_SEED"]), N_STREAMS)

    def configure_estimator(self, restart: bool = False) -> None:
        """Take the EKF_* parameters; ``restart`` starts the estimator afresh (EKF_TYPE changed)."""
        self.estimator.ec[:] = ekf_config(self.params, self.vehicle.gravity, self.origin_alt)
        if restart:
            self.estimator.reset()

    # ---- controllers ------------------------------------------------------------------------
    def redesign(self) -> None:
        """Re-build all controllers from the parameters; the active one takes over bumplessly.

        Raises ValueError (and keeps the old designs) if a design fails.
        """
        new = build_controllers(self.vehicle, self.params)
        self._retired_fallbacks = self.solver_fallbacks
        self._hand_over(self.controllers[self.kind], new[self.kind])
        self.controllers = new

    def select(self, kind: int) -> None:
        """Switch the active controller (bumpless)."""
        kind = int(kind)
        if kind not in self.controllers:
            raise ValueError(
                f"CTL_TYPE={kind}: must be one of {', '.join(f'{k} ({c.name})' for k, c in self.controllers.items())}"
            )
        if kind != self.kind:
            self._hand_over(self.controllers[self.kind], self.controllers[kind])
            self.kind = kind

    def _hand_over(self, old, new) -> None:
        new.reset()  # PD: filters start from the current error (no derivative kick)
        # LQI continues from the last command. Matched in the next step, against the estimate
        # and reference that step will use (matching against the previous ones would leave
        # a jump of K_x times one step of motion).
        self._match = new if self.motors_on and isinstance(new, LQIController) else None

    def set_level(self, level: str) -> None:
        """Fly the position laws (POSITION) or their attitude part (ATTITUDE) from the next step."""
        if level == self.level:
            return
        ctl = self.controllers[self.kind]
        if isinstance(ctl, PDController):
            ctl.reset()  # the derivative filter starts from the new error: no kick
        if level == POSITION:
            # The integrators held their value while attitude was flown; from here LQI
            # continues from the last command, as when switching controllers.
            self._match = ctl if self.motors_on and isinstance(ctl, LQIController) else None
        self.level = level

    def engage(self) -> None:
        """Motors on from rest: the controller starts with a clean memory."""
        if not self.motors_on:
            self.motor_test = None  # armed outputs replace a test (PX4 applies its override disarmed only)
            self.controller.reset()
            self.sat = 0
            self.motors_on = True

    def cut(self) -> None:
        self.motors_on = False
        self.motor_test = None
        self.u[:] = 0.0
        self.omega_sq[:] = 0.0

    # ---- motor test (MAV_CMD_DO_MOTOR_TEST) ---------------------------------------------------
    def test_motor(self, rotor: int, share: float, duration: float) -> None:
        """Spin ``rotor`` (0-based) at ``share`` (0..1) of its full thrust, the others under test
        keeping theirs, for ``duration`` s of simulation time from now (0 stops this rotor).
        The caller checks that the vehicle is disarmed and on the ground."""
        test = self.motor_test or MotorTest()
        test.share[rotor] = min(max(float(share), 0.0), 1.0)
        test.until = self.t + float(duration)
        self.motor_test = test if test.running() else None

    def _test_step(self, test: MotorTest) -> tuple:
        """:meth:`prepare` for a motor test's step: the tested rotors' Ω² as U (eq 9, on the flight
        stack's airframe, whose allocation gives them back exactly), flown as an external law's;
        ``motors_on`` is the compiled step's "armed" from here to :meth:`finish`."""
        om = self._test_om
        wmax_sq = self.fvp[P_OMEGA_MAX_SQ]
        for i in range(4):
            s = test.share[i]
            om[i] = s * wmax_sq if math.isfinite(s) and s > 0.0 else 0.0
        rotor_inputs(om, self.fvp, self.u)
        ctl = self.controllers[self.kind]
        gains, cstate = (ctl.gains, ctl.state) if ctl.compiled else (ctl.attitude_gains, ctl.attitude_state)
        self._law_flew = None
        self._testing = True
        self.motors_on = True
        return LEVEL_POSITION, KIND_EXTERNAL, gains, cstate

    def sense(self) -> None:
        """First half of a step: the world's sensors for now, and the estimate from them (what
        the flight logic then reads, before :meth:`act`)."""
        w, e = self.world, self.estimator
        sitl_sense(w.x, w.wc, w.ws, w.rng, w.vp, w.sens, e.ec, e.est, e.xhat, e.scratch, self.dt)

    def act(self) -> bool:
        """Second half: control on the estimate, and the world's step. Returns False (and cuts
        the motors) if the step diverged."""
        w, e = self.world, self.estimator
        level, kind, gains, cstate = self.prepare()
        status, sat = sitl_act(
            w.x, w.wc, w.ws, w.rng, w.vp, self.force, e.xhat, self.motors_on, level, self.ref, self.aref,
            kind, gains, cstate, self.fvp, self.dt, self.u, self.omega_sq,
        )  # fmt: skip
        return self.finish(status, sat)

    def prepare(self) -> tuple:
        """What the compiled half of :meth:`act` flies: (level LEVEL_*, kind, gains, memory).
        A Python law runs here, into ``u`` (the compiled step then only allocates it). The
        batched runtime (:mod:`autopilot.fleet`) calls this, then one compiled call for all."""
        test = self.motor_test
        if test is not None and not self.motors_on:
            if self.t < test.until - 1e-9:
                return self._test_step(test)
            self.motor_test = None  # its time is up (simulation time): the rotors stop
        ctl = self.controllers[self.kind]
        level = LEVEL_ATTITUDE if self.level == ATTITUDE else LEVEL_POSITION
        if level == LEVEL_POSITION:
            if self._match is ctl and self.motors_on:  # bumpless: against the estimate flown now
                ctl.match_output(self.estimator.xhat, self.ref, self.u)
            self._match = None
        kind, gains, cstate = ctl.kind, ctl.gains, ctl.state
        self._law_flew = None
        if not ctl.compiled:
            kind, gains, cstate = ctl.attitude_kind, ctl.attitude_gains, ctl.attitude_state
            if level == LEVEL_POSITION and self.motors_on and self._python_law(ctl):
                kind = ctl.loop_kind
                self._law_flew = ctl
        return level, kind, gains, cstate

    def finish(self, status: int, sat: int) -> bool:
        """After the compiled half: the law sees its allocation; a diverged step cuts the motors."""
        if self._testing:  # disarmed again outside the compiled call
            self._testing = False
            self.motors_on = False
        if self._law_flew is not None and status == RUN_OK:
            self._law_flew.after_allocation(self.u, sat)
        self.sat = sat
        ok = status == RUN_OK
        if not ok:
            self.fault = REASONS[status]
            self.cut()
        return ok

    def _python_law(self, ctl) -> bool:
        """Run a Python law into ``u``; False if it raised or gave a non-finite U: this step then
        flies its compiled fallback (an LQR, ``attitude_gains``), counted in ``law_faults``."""
        try:
            u = np.asarray(ctl.update(self.est, self.ref, self.dt), dtype=float)
            if u.shape == (4,) and np.all(np.isfinite(u)):
                self.u[:] = u
                return True
            why = f"returned {u!r}"
        except Exception as exc:  # a plugin's bug must not take the vehicle down
            why = f"raised {type(exc).__name__}: {exc}"
        self.law_faults += 1
        self.law_fault = f"{ctl.name} law {why}"[:200]
        return False

    def step(self) -> bool:
        """A whole step with no flight logic between its halves (:func:`autopilot.loop.sitl_step`)."""
        self.sense()
        return self.act()


class _AttitudeOf:
    """A Python law's compiled attitude level, in the shape warm_up compiles."""

    def __init__(self, ctl) -> None:
        self.kind, self.gains, self.state = ctl.attitude_kind, ctl.attitude_gains, ctl.attitude_state
