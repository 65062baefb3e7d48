"""One simulated vehicle: the composition of flight core, commander, battery, home and
parameters. Parameter changes are applied here (re-design, controller switch, wind).

The wind parameters are named in MAVLink's local NED (SIM_WIND_N/E/D), so their value
passes through :mod:`autopilot.mavlink.frames`, the one NED ↔ flight-core conversion.
"""

from __future__ import annotations

import math
import time

from sim_bridge.figures import WORLDS
from sim_bridge.vehicle import VehicleParams

from . import failures as F
from . import params as P
from .battery import Battery
from .commander import Commander
from .controllers.registry import design_groups
from .failsafe import Failsafes
from .flight import FlightCore
from .geo import Home
from .health import Health
from .mavlink import frames

WORLD_NAMES = dict(enumerate(WORLDS))  # SIM_WORLD value → world
DISARMED_ONLY = ("SIM_WORLD", "EKF_TYPE")
MOTOR_TEST_MAX_S = 3.0  # PX4 (Commander::handle_command_motor_test): no motor test runs longer


class Vehicle:
    def __init__(
        self, params: P.ParamStore, home: Home | None = None, sysid: int = 1, airframe: VehicleParams | None = None
    ) -> None:
        self.params = params
        self.home = home or Home()
        self.sysid = sysid
        self.core = FlightCore(airframe or VehicleParams(), params, origin_alt=self.home.origin_alt)
        self.battery = Battery(float(params["BAT_CAPACITY"]), int(params["BAT_N_CELLS"]))
        self.commander = Commander(self.core, params, self.battery)
        self.commander.home = self.home.home_local()
        self.failsafes = Failsafes(self.commander, params, self.battery)
        self.commander.failsafes = self.failsafes
        self.missions = None  # the MAVLink mission service, once attached
        self.flight_log = None  # the onboard ULog (autopilot.flightlog.FlightLog), once the runtime attaches one
        self.boot_unix = time.time()
        self.loop_load = 0.0
        self.inputs_refused = 0  # setpoints and stick inputs refused as invalid (the MAVLink layer counts)
        self.also_changed: list[str] = []  # parameters the last set changed besides its own (SIM_WORLD)
        self.on_speedup = lambda value: None
        self._apply_wind()
        self.failures_injected: dict[str, int] = {}
        self.health = Health(self.core)
        self.commander.health = self.health
        self.commander.sim_checks = self.stability_check
        self._stability: tuple | None = None
        self.core.sense()  # the first sensor frame and estimate, at time 0
        self.health.update()

    # ---- time (simulation time everywhere) ----------------------------------------------
    @property
    def time_boot_ms(self) -> int:
        return int(self.core.t * 1000) & 0xFFFFFFFF

    @property
    def time_usec(self) -> int:
        return int(self.core.t * 1e6)

    @property
    def unix_usec(self) -> int:
        return int((self.boot_unix + self.core.t) * 1e6)

    @property
    def speedup(self) -> float:
        return float(self.params["SIM_SPEEDUP"])

    @property
    def throttle(self) -> float:
        v = self.core.vehicle
        if not self.core.motors_on:  # disarmed or idle (a motor test's rotor is not the flight's thrust)
            return 0.0
        return min(1.0, max(0.0, self.core.u[0] / (4 * v.k_f * v.omega_max**2)))

    # ---- parameters ---------------------------------------------------------------------
    def set_param(self, name: str, value) -> str:
        """Validate and apply one parameter. Returns '' or why it was refused (nothing changed)."""
        try:
            new = P.check(name, value)
        except P.ParamError as exc:
            return str(exc)
        old = self.params[name]
        self.also_changed = []
        if new == old:
            return ""
        if name in DISARMED_ONLY and self.commander.armed:
            return f"{name}: can only be changed while disarmed (it changes what the vehicle flies on)"
        if name == "SIM_WORLD":
            return self._set_world(new)
        self.params.values[name] = new
        try:
            self._apply(name)
        except ValueError as exc:
            self.params.values[name] = old
            try:
                self._apply(name)
            except ValueError:
                pass
            return f"{name}={value!r}: {exc}"
        self.params.save()
        return ""

    def _set_world(self, world: int) -> str:
        """SIM_WORLD: every world figure and EKF_TYPE to that world's values."""
        preset = P.PRESETS[WORLD_NAMES[world]]
        self.params.values["SIM_WORLD"] = world
        self.also_changed = [n for n, v in preset.items() if self.params[n] != v]
        for n, v in preset.items():
            self.params.values[n] = v
        self.core.configure_world()
        self.core.configure_estimator(restart=True)
        self.params.save()
        return ""

    def reset_params(self) -> None:
        for p in P.TABLE:
            self.params.values[p.name] = int(p.default) if p.type == "int" else p.default
        self.core.redesign()
        self.core.select(int(self.params["CTL_TYPE"]))
        self.core.configure_world()
        self.core.configure_estimator(restart=True)
        self._apply("MPC_ACC_HOR")  # the shaping limits
        self._apply_wind()
        self.on_speedup(self.speedup)
        self.params.save()

    def _apply(self, name: str) -> None:
        group = P.BY_NAME[name].group
        if name == "CTL_TYPE":
            self.core.select(int(self.params[name]))
        elif group in design_groups():
            self.core.redesign()
        elif name in ("SIM_WIND_N", "SIM_WIND_E", "SIM_WIND_D"):
            self._apply_wind()
        elif group == "world":
            self.core.configure_world()
        elif group == "ekf":
            self.core.configure_estimator(restart=name == "EKF_TYPE")
        elif name == "SIM_SPEEDUP":
            self.on_speedup(self.speedup)
        elif name == "BAT_CAPACITY":
            self.battery.capacity_mah = float(self.params[name])
        elif name == "BAT_N_CELLS":
            self.battery.cells = int(self.params[name])
        if group == "shape" or name == "CTL_MAX_TILT":  # the tilt limit caps the references' acceleration
            from .shaping import limits_from_params

            self.commander.limits[:] = limits_from_params(self.params)  # every shaper reads this array

    def _apply_wind(self) -> None:
        n, e = float(self.params["SIM_WIND_N"]), float(self.params["SIM_WIND_E"])
        self.core.force[:] = frames.ned_to_enu(n, e, float(self.params["SIM_WIND_D"]))
        veh = self.core.vehicle
        hold = veh.mass * veh.gravity * math.tan(float(self.params["CTL_MAX_TILT"]))
        if math.hypot(n, e) > hold:  # allowed (a study may want it), but the pilot should know
            self.commander.notify(
                "warning",
                f"Wind force {math.hypot(n, e):.1f} N exceeds the {hold:.1f} N that CTL_MAX_TILT can hold: "
                "the vehicle will be blown away",
            )

    def set_home(self, lat: float, lon: float, alt: float) -> None:
        self.home.set_home(lat, lon, alt)
        self.commander.home = self.home.home_local()
        if self.missions is not None:
            self.missions.reload()

    # ---- the simulator's own check: does the selected law survive this world's actuator? ------
    def stability_check(self) -> list[str]:
        """The linearised loop of the selected LQR/LQI with this world's actuator delay and motor
        lag (:func:`autopilot.analysis.lq_spectral_radius_actuated`): arming is refused if it
        is unstable. A simulator's check, not a flight stack's: only it knows both sides."""
        from .analysis import lq_spectral_radius_actuated
        from .controllers import LQIController, LQRController

        ctl = self.core.controller
        delay, tau = float(self.params["SIM_ACT_DELAY"]), float(self.params["SIM_MOT_TAU"])
        if not isinstance(ctl, (LQRController, LQIController)) or (delay <= 0.0 and tau <= 0.0):
            return []
        key = (id(ctl), delay, tau)
        if self._stability is None or self._stability[0] != key:
            n_int = 4 if isinstance(ctl, LQIController) else 0
            rho = lq_spectral_radius_actuated(ctl.a, ctl.b, ctl.k, self.core.dt, n_int, delay, tau)
            self._stability = (key, rho)
        rho = self._stability[1]
        if rho < 1.0:
            return []
        name = self.core.controller_name.upper()
        return [
            f"{name} unstable with this actuator (delay {1000 * delay:g} ms, lag {1000 * tau:g} ms, "
            f"spectral radius {rho:.3f}): raise {name}_R_U2..U4 or change CTL_TYPE"
        ]

    # ---- motor test (MAV_CMD_DO_MOTOR_TEST) --------------------------------------------------
    def motor_test(self, motor: int, percent: float, timeout: float) -> tuple[bool, str]:
        """Spin ``motor`` (1-based, as SERVO_OUTPUT_RAW's outputs) at ``percent`` % of its full
        thrust for ``timeout`` s of simulation time, disarmed (0 % stops it). PX4's checks and
        limits; (False, why) and nothing changed if it cannot."""
        if self.commander.armed:
            return False, "vehicle is armed"
        if not self.commander.landed:
            return False, "vehicle is not on the ground"
        if not 1 <= motor <= 4:
            return False, f"motor {motor}: this quadrotor has motors 1 to 4"
        if not (math.isfinite(percent) and 0.0 <= percent <= 100.0):
            return False, f"throttle {percent:g} % outside 0 to 100 %"
        if not (math.isfinite(timeout) and timeout >= 0.0):
            return False, f"timeout {timeout:g} s is not a duration"
        if timeout == 0.0 or timeout > MOTOR_TEST_MAX_S:  # PX4: 0 or more than 3 s is 3 s
            timeout = MOTOR_TEST_MAX_S
        self.core.test_motor(motor - 1, percent / 100.0, timeout)
        return True, f"motor {motor} at {percent:g} % for {timeout:g} s" if percent > 0 else f"motor {motor} stopped"

    def stop_motor_test(self, why: str = "") -> None:
        if self.core.motor_test is not None:
            self.core.motor_test = None
            if why:
                self.commander.notify("info", f"Motor test stopped ({why})")

    # ---- failure injection ------------------------------------------------------------------
    def inject_failure(self, unit: int, ftype: int, instance: int = 0) -> tuple[bool, str]:
        """MAV_CMD_INJECT_FAILURE's effect (autopilot.failures): (False, why) if it cannot apply."""
        why = F.check(unit, ftype, instance)
        if why:
            return False, why
        name = F.UNITS[unit][0]
        if name in F.WORLD_UNITS:
            self.core.world.inject(name, ftype, instance)
        elif name == "battery":
            self.battery.fault = ftype
        self.failures_injected[name if instance == 0 else f"{name}{instance}"] = ftype
        if ftype == F.OK:
            self.failures_injected = {k: t for k, t in self.failures_injected.items() if t != F.OK}
        said = F.describe(unit, ftype, instance)
        if name in F.SENSOR_UNITS and ftype != F.OK and int(self.params["EKF_TYPE"]) == 0:
            said += " (flight unaffected: EKF_TYPE 0 flies on the true state; sensor telemetry and health show it)"
        return True, said

    # ---- one step ------------------------------------------------------------------------
    def step(self) -> None:
        """One step: the flight logic on the current estimate, control and the world's step, then
        the sensors and the estimate of the new time (so that between steps, when MAVLink is
        served, estimate and truth are of the same instant)."""
        self.begin_step()
        ok = self.core.act()
        self.core.sense()
        self.end_step(ok)

    def begin_step(self) -> None:
        """The flight logic of a step, before control and the world's step (the batched runtime,
        :mod:`autopilot.fleet`, runs these for every vehicle, then one compiled call for all)."""
        if self.core.motor_test is not None and self.commander.armed:
            self.stop_motor_test("armed")  # armed outputs take over, as PX4's (its test applies disarmed only)
        try:
            self.commander.update()
        except Exception as exc:  # a bug in the flight logic must not stop the vehicle
            self._recover(exc)

    def end_step(self, ok: bool) -> None:
        """After control, the world's step and the new sensors/estimate: health, the reaction to
        a diverged step, and fallback reports. ``ok``: the step did not diverge."""
        self.health.update()
        self.commander.after_step(ok)
        if self.flight_log is not None:  # arming/disarming and the snapshot due (no disk here)
            self.flight_log.on_step()
        # Only the controller flying can fall back; the sum over all of them is for the report.
        if self.core.law_faults or getattr(self.core.controller, "fallbacks", 0):
            self._report_fallbacks()

    def _report_fallbacks(self) -> None:
        """Say (at most every 5 s) that steps flew a law's fallback: a Python law that raised or
        returned a non-finite U, or an MPC solve that failed or ran out of time."""
        total = self.core.law_faults + self.core.solver_fallbacks
        seen, said_at = getattr(self, "_fallbacks_said", (0, -1e9))
        if total > seen and self.core.t - said_at >= 5.0:
            why = self.core.law_fault or "MPC solve failed or timed out"
            self.commander.notify("warning", f"{why}: {total - seen} step(s) flew the LQR fallback ({total} in all)")
            self._fallbacks_said = (total, self.core.t)

    def _recover(self, exc: Exception) -> None:
        import logging
        import traceback

        self.internal_errors = getattr(self, "internal_errors", 0) + 1
        if self.internal_errors <= 3:
            logging.getLogger("quadsim").error("flight logic error: %s\n%s", exc, traceback.format_exc())
        self.commander.notify("critical", f"Internal error ({type(exc).__name__}): holding")
        try:
            self.commander.runner = None
            self.commander.set_mode(self.commander.mode.__class__.LOITER, force=True)
            self.commander.motion.fill(self.core.t, self.core.ref, self.core.est)
        except Exception:
            self.core.cut()
