"""Mode logic: arming and pre-arm checks, flight modes, landed detection, auto-disarm,
offboard entry and loss, and what each mode flies. Flight-core frame, simulation time.

Each mode flies either a :class:`~autopilot.motion.Motion` (a position reference for the
position laws) or an :class:`~autopilot.attitude.AttitudeSource` (an attitude reference for
the attitude part of the laws: Altitude, Stabilized, attitude offboard).

The MAVLink layer calls the public methods (each returns ``(ok, reason)``) and reads the
state; the commander tells it what happened through ``notify(severity, text)`` and the
mission callbacks. It knows nothing of messages.
"""

from __future__ import annotations

import math
from enum import Enum

from sim_bridge.state import PSI, R_RATE, VX, VY, VZ, X, Y, Z

from . import shaping
from .attitude import AttitudeSetpoint, AttitudeSource, OffboardAttitude
from .battery import Battery
from .controllers.attitude import A_THRUST, A_VZ
from .flight import ATTITUDE, POSITION, FlightCore
from .follow import FollowMotion, TargetEstimator, TargetFix
from .motion import BrakeHold, Hold, LineMove, Motion, Then, YawTurn
from .navigator import MissionRunner, NavItem
from .orbit import DEFAULT_SPEED as ORBIT_SPEED
from .orbit import RADIUS_MIN, YAW_UNCHANGED, Orbit, OrbitSpec, YawSlew, check_speed, circle_point_nearest
from .orbit import TANGENTIAL_SHARE as ORBIT_TANGENTIAL_SHARE
from .params import ParamStore
from .setpoints import OffboardMotion, Setpoint
from .sticks import FixedSticks, PositionSticks, Sticks, TiltSticks

# Severities (the MAVLink layer maps these to MAV_SEVERITY).
INFO, NOTICE, WARNING, CRITICAL = "info", "notice", "warning", "critical"

LANDED_Z = 0.05  # m: below this, with little speed and no climb asked for, the vehicle is on the ground
LANDED_SPEED = 0.25  # m/s
LANDED_TIME = 0.3  # s the condition must hold
DESCEND_THRUST = 0.85  # share of hover thrust a vehicle with no height estimate descends on
LANDED_THRUST = 0.8  # share of hover thrust: asked down, not moving and below it, it is on the ground
MOVING = 0.3  # m/s: faster than this, an automatic move brakes first


class Mode(Enum):
    POSCTL = "position"
    ALTCTL = "altitude"
    STABILIZED = "stabilized"
    LOITER = "hold"
    OFFBOARD = "offboard"
    TAKEOFF = "takeoff"
    MISSION = "mission"
    RTL = "return"
    LAND = "land"
    ORBIT = "orbit"
    FOLLOW = "follow me"


ARMABLE_MODES = {Mode.POSCTL, Mode.ALTCTL, Mode.STABILIZED, Mode.LOITER, Mode.OFFBOARD, Mode.TAKEOFF, Mode.MISSION}
STICK_MODES = {Mode.POSCTL, Mode.ALTCTL, Mode.STABILIZED}  # need manual control input, as in PX4
ATTITUDE_MODES = {Mode.ALTCTL, Mode.STABILIZED}
NO_POSITION_MODES = {Mode.ALTCTL, Mode.STABILIZED, Mode.LAND}  # what flies with no position estimate
MODE_TITLES = {Mode.POSCTL: "Position", Mode.ALTCTL: "Altitude", Mode.STABILIZED: "Stabilized"}
ROI_MODES = {Mode.LOITER, Mode.MISSION, Mode.ORBIT}  # where a region of interest sets the heading
FLYING_ONLY = {Mode.ORBIT: "Orbit", Mode.FOLLOW: "Follow Me"}  # modes entered in the air only
ROI_MIN_DISTANCE = 1.0  # m: nearer (horizontally) than this to the point of interest, the heading is kept
FENCE_SAMPLES = 36  # points of an orbit's circle checked against the geofence


def _keep_heading(motion: Motion, yaw: float, t: float, rate: float) -> None:
    """Make ``motion`` keep the heading ``yaw`` (rad) from ``t`` on: after an ROI is cleared in
    Hold the vehicle keeps facing where it faces, instead of turning back."""
    if isinstance(motion, Then):
        motion = motion.next if motion.next is not None else motion.first
    if isinstance(motion, (Hold, LineMove)):
        motion.yaw = YawTurn(yaw, yaw, t, rate)
    elif isinstance(motion, BrakeHold):
        motion.shaper.cmd[shaping.C_YAW] = yaw


class Commander:
    def __init__(self, core: FlightCore, params: ParamStore, battery: Battery, notify=None) -> None:
        self.core = core
        self.params = params
        self.battery = battery
        self.notify = notify or (lambda severity, text: None)
        self.on_item_reached = lambda seq: None
        self.on_mission_current = lambda seq: None
        self.armed = False
        self.mode = Mode.LOITER  # PX4 boots in Hold
        self.landed = True
        self._landed_since = 0.0
        self._landed_time = 0.0
        self._took_off = False
        self._armed_at = 0.0
        self.armed_at: float | None = None  # s: the last arming (kept after disarming)
        self.takeoff_at: float | None = None  # s: when this arming's flight left the ground
        self.landed_at: float | None = None  # s: this arming's last landing
        self.motion: Motion = Hold((0.0, 0.0, 0.0), 0.0)
        self.attitude: AttitudeSource | None = None  # set in the modes that fly attitude
        self.limits = shaping.limits_from_params(params)  # updated in place on a parameter change
        self.sticks = Sticks()
        self.cruise = float(params["MPC_XY_CRUISE"])
        self.mission: list[NavItem] = []
        self.mission_start_index = 0
        self.runner: MissionRunner | None = None
        self.mission_finished = False
        self.setpoint: Setpoint | None = None
        self.att_setpoint: AttitudeSetpoint | None = None
        self.follower: OffboardMotion | OffboardAttitude | None = None
        self.rtl_phase = ""
        self.takeoff_target = 0.0
        self.home = (0.0, 0.0, 0.0)  # home point, flight-core frame (set by the vehicle)
        self.failsafes = None  # autopilot.failsafe.Failsafes, attached by the vehicle
        self.health = None  # autopilot.health.Health, attached by the vehicle
        self.sim_checks = None  # the simulator's own arming checks (a callable → reasons), if any
        self.nav_lost = False  # flying without a horizontal position estimate (a failsafe set it)
        self.height_lost = False  # ... and without a height estimate
        self.roi: tuple[float, float, float] | None = None  # region of interest (m), None = none
        self._roi_slew: YawSlew | None = None  # the heading while an ROI sets it, or hands back
        self.target = TargetEstimator()  # Follow Me's target, from FOLLOW_TARGET fixes
        self._follow_had_target = False

    # ---- state for telemetry -------------------------------------------------------
    @property
    def t(self) -> float:
        return self.core.t

    def position(self):
        x = self.core.est
        return float(x[X]), float(x[Y]), float(x[Z])

    @property
    def landed_state(self) -> str:
        """on_ground, takeoff, in_air or landing (EXTENDED_SYS_STATE semantics)."""
        if self.landed:
            return "on_ground"
        if self.mode is Mode.TAKEOFF or (self.runner and self.runner.phase in ("takeoff", "auto_takeoff")):
            return "takeoff"
        if self.mode is Mode.LAND or (self.mode is Mode.RTL and self.rtl_phase == "land"):
            return "landing"
        if self.runner and (self.runner.phase == "land" or (self.runner.phase == "rtl" and self.rtl_phase == "land")):
            return "landing"
        return "in_air"

    def prearm_failures(self) -> list[str]:
        fails = []
        if self.core.fault and not self.landed:
            fails.append(f"flight core fault: {self.core.fault}")
        if not self.landed:
            fails.append("vehicle is not on the ground")
        if self.battery.remaining < float(self.params["BAT_LOW_THR"]):
            fails.append(f"battery low ({100 * self.battery.remaining:.0f} %)")
        if self.mode not in ARMABLE_MODES:
            fails.append(f"cannot arm in {self.mode.value} mode")
        if self.mode is Mode.OFFBOARD and not self.offboard_signal():
            fails.append("offboard mode without a setpoint stream")
        if self.mode in STICK_MODES:
            if not self.manual_control_valid():
                fails.append(f"{MODE_TITLES[self.mode]} mode needs manual control input")
            else:
                thr = self.sticks.throttle
                if self.mode is Mode.STABILIZED and thr > -0.8:
                    fails.append("high throttle (lower it to arm)")
                elif self.mode is not Mode.STABILIZED and thr > 0.2:
                    fails.append("throttle above centre")
        if self.failsafes is not None:
            why = self.failsafes.outside_fence()
            if why:
                fails.append(f"outside the geofence ({why})")
        if self.health is not None:
            fails.extend(self.health.prearm_failures())
        if self.sim_checks is not None:
            fails.extend(self.sim_checks())
        return fails

    # ---- commands -----------------------------------------------------------------
    def arm(self, force: bool = False):
        if self.armed:
            return True, "already armed"
        if not force:
            fails = self.prearm_failures()
            if fails:
                for f in fails:
                    self.notify(CRITICAL, f"PreArm: {f}")
                return False, fails[0]
        self.armed = True
        self._armed_at = self.t
        self._took_off = False
        self.armed_at, self.takeoff_at, self.landed_at = self.t, None, None
        self.core.fault = ""
        if self.failsafes is not None:
            self.failsafes.on_arm()
        self._enter(self.mode)
        self.notify(INFO, "Armed")
        return True, "armed"

    def disarm(self, force: bool = False, reason: str = ""):
        if not self.armed:
            return True, "already disarmed"
        if not self.landed and not force:
            self.notify(WARNING, "Disarming denied: in air")
            return False, "in air"
        self.armed = False
        self._flight_ended()
        self.core.cut()
        self.roi, self._roi_slew = None, None
        self.notify(INFO, f"Disarmed{(' (' + reason + ')') if reason else ''}")
        return True, "disarmed"

    def _flight_ended(self) -> None:
        """Disarmed: an arming that left the ground was a flight; PX4 counts it in COM_FLIGHT_UUID."""
        if self._took_off:
            self.params.values["COM_FLIGHT_UUID"] = (int(self.params["COM_FLIGHT_UUID"]) + 1) % 2**31
            self.params.save()

    def set_mode(self, mode: Mode, force: bool = False):
        """Switch to ``mode``. Asking for the mode it is in changes nothing, as in PX4 (a Hold keeps
        its point, a go-to its target), unless ``force`` (the failsafes: hold *here*)."""
        if mode is Mode.OFFBOARD and not self.offboard_signal():
            self.notify(WARNING, "Offboard: switching denied, no setpoint stream")
            return False, "no offboard setpoints"
        if mode in STICK_MODES and self.armed and mode is not self.mode and not self.manual_control_valid():
            # PX4 allows any mode change while disarmed; armed, a stick mode needs sticks.
            self.notify(WARNING, f"{MODE_TITLES[mode]}: switching denied, no manual control input")
            return False, "no manual control input"
        if mode is Mode.MISSION and not self.mission:
            self.notify(WARNING, "Mission: no mission uploaded")
            return False, "no mission"
        if mode is Mode.ORBIT and self.mode is not Mode.ORBIT:
            self.notify(WARNING, "Orbit: switching denied, send MAV_CMD_DO_ORBIT (centre and radius)")
            return False, "orbit needs MAV_CMD_DO_ORBIT"
        if mode in FLYING_ONLY and (not self.armed or self.landed):
            self.notify(WARNING, f"{FLYING_ONLY[mode]}: switching denied, not flying (take off first)")
            return False, "not flying"
        if self.nav_lost and self.armed and mode not in NO_POSITION_MODES:
            self.notify(WARNING, f"{mode.value}: switching denied, no position estimate")
            return False, "no position estimate"
        if mode is self.mode and not force:
            return True, mode.value
        self._enter(mode)
        return True, mode.value

    def lose_position(self, land: bool) -> None:
        """The horizontal estimate is gone (the failsafes decide): fly level on attitude and
        height, holding the altitude (``land`` False: PX4's Altitude mode) or descending at
        MPC_LAND_SPEED (True: PX4's Descend). Only those modes are allowed until it returns."""
        self.nav_lost = True
        self._enter(Mode.LAND if land else Mode.ALTCTL)

    def _fly_without_position(self, mode: Mode, x) -> None:
        if self.height_lost:
            p = self.params
            hover, low = float(p["MPC_THR_HOVER"]), float(p["MPC_MANTHR_MIN"])
            thr = (DESCEND_THRUST * hover - low) / (hover - low) - 1.0  # Stabilized's throttle curve
            self.attitude = TiltSticks(
                FixedSticks(throttle=thr), p, x, self.core.dt, lambda: self.landed, self.core.vehicle, stabilized=True
            )
            return
        if mode is Mode.ALTCTL and self.manual_control_valid():
            sticks = self.sticks  # a pilot flies it
        else:
            down = float(self.params["MPC_LAND_SPEED"]) / float(self.params["MPC_Z_VEL_MAX_DN"])
            sticks = FixedSticks(throttle=-min(1.0, down) if mode is Mode.LAND else 0.0)
        self.attitude = TiltSticks(
            sticks, self.params, x, self.core.dt, lambda: self.landed, self.core.vehicle, stabilized=False
        )

    def lose_height(self) -> None:
        """No height estimate either: descend level on a fixed thrust below hover (PX4's
        Descend without altitude), in Land."""
        self.nav_lost = self.height_lost = True
        self._enter(Mode.LAND)

    def regain_position(self) -> None:
        self.nav_lost = self.height_lost = False

    def takeoff(self, alt: float | None = None):
        alt = float(self.params["MIS_TAKEOFF_ALT"]) if alt is None or not math.isfinite(alt) else float(alt)
        if not (0.3 <= alt <= 500.0):
            return False, f"takeoff altitude {alt:g} m out of range"
        target = self.home[2] + alt
        if not self.landed and self.armed and self.position()[2] > target:
            return False, "already above the takeoff altitude"
        self.takeoff_target = target
        self._enter(Mode.TAKEOFF, keep_takeoff=True)
        return True, "takeoff"

    def land(self):
        return self.set_mode(Mode.LAND)

    def rtl(self):
        return self.set_mode(Mode.RTL)

    def reposition(self, target, yaw: float | None = None, speed: float | None = None):
        """Go to ``target`` (x, y, z; None keeps a coordinate) and hold there (QGC's go-to)."""
        if not self.armed or self.landed:
            return False, "not flying"
        pos = self.position()
        tgt = tuple(pos[i] if target[i] is None else float(target[i]) for i in range(3))
        if speed is not None and speed > 0:
            self.cruise = speed
        prev = self.mode
        self.mode = Mode.LOITER
        self.runner = None
        self.attitude = None
        self.motion = self._after_braking(
            lambda t: LineMove(
                self._ref_pos(), tgt, self.cruise, self._acc(), t, self._ref_yaw(), yaw, self._yaw_rate(), self._jerk()
            )
        )
        if prev is not Mode.LOITER:
            self.notify(INFO, f"Mode: {Mode.LOITER.value}")
        self.notify(INFO, f"Going to ({tgt[0]:.1f}, {tgt[1]:.1f}, {tgt[2]:.1f}) m")
        return True, "reposition"

    def change_speed(self, speed: float):
        if not (0.1 <= speed <= 20.0):
            return False, f"speed {speed:g} m/s out of range"
        self.cruise = float(speed)
        return True, "speed changed"

    def orbit(self, radius=None, speed=None, yaw_mode=None, center=(None, None), z=None, turns=None):
        """Orbit (MAV_CMD_DO_ORBIT). Each argument None keeps the current orbit's value (or PX4's
        default when not orbiting: 1 m, 1 m/s, MC_ORBIT_YAW_MOD, centred on the vehicle, its
        altitude). ``radius`` m, signed (> 0 clockwise); ``speed`` m/s (a negative one reverses);
        ``center`` (x, y) m; ``z`` m up; ``turns`` rad to fly round (0 = until told otherwise).
        Refused, with nothing changed, for a radius below 1 m or above MC_ORBIT_RAD_MAX, a speed
        beyond MPC_XY_VEL_MAX or the turn MPC_ACC_HOR allows, or a circle outside the geofence."""
        if not self.armed or self.landed:
            return False, "not flying"
        if self.nav_lost:
            return False, "no position estimate"
        p = self.params
        cur = self.motion.spec if self.mode is Mode.ORBIT and isinstance(self.motion, Orbit) else None
        if radius is not None:
            rmax = float(p["MC_ORBIT_RAD_MAX"])
            if not RADIUS_MIN <= abs(radius) <= rmax:
                return False, f"radius {radius:g} m: must be {RADIUS_MIN:g} to {rmax:g} m (MC_ORBIT_RAD_MAX)"
            r, clockwise = abs(float(radius)), radius > 0
        else:
            r, clockwise = (cur.radius, cur.clockwise) if cur else (RADIUS_MIN, True)
        given = speed is not None
        v = float(speed) if given else (abs(cur.speed) if cur else ORBIT_SPEED)
        signed = v if clockwise else -v
        vmax, acc = float(p["MPC_XY_VEL_MAX"]), float(p["MPC_ACC_HOR"])
        why = check_speed(r, signed, vmax, acc)
        if why and given:
            return False, why
        if why:  # a default or kept speed too fast for a smaller circle: slowed, as PX4 does
            signed = math.copysign(min(vmax, 0.99 * math.sqrt(acc * r)), signed)
        if yaw_mode is None or yaw_mode == YAW_UNCHANGED:
            ymode = cur.yaw_mode if cur else int(p["MC_ORBIT_YAW_MOD"])
        elif yaw_mode in (0, 1, 2, 3, 4):
            ymode = int(yaw_mode)
        else:
            return False, f"yaw behaviour {yaw_mode!r}: must be 0-5 (ORBIT_YAW_BEHAVIOUR)"
        rx, ry, rz = self._ref_pos()
        cx, cy = center
        if cx is None or cy is None:
            cx, cy = (cur.cx, cur.cy) if cur else (rx, ry)
        zz = float(z) if z is not None else (cur.z if cur else rz)
        if zz < self.home[2] + 0.5:
            return False, f"altitude {zz - self.home[2]:.1f} m above home: at least 0.5 m"
        if turns is not None and turns < 0:
            return False, f"orbits {turns:g} rad: must be 0 (forever) or more"
        n_turns = float(turns) if turns is not None else (cur.turns if cur else 0.0)
        if self.failsafes is not None:
            for k in range(FENCE_SAMPLES):
                a = 2 * math.pi * k / FENCE_SAMPLES
                out = self.failsafes.fence_violation(cx + r * math.cos(a), cy + r * math.sin(a), zz)
                if out:
                    return False, f"the circle leaves the geofence ({out})"
        spec = OrbitSpec(float(cx), float(cy), zz, r, signed, ymode, n_turns)
        t, yaw = self.t, self._ref_yaw()
        tangential = ORBIT_TANGENTIAL_SHARE * acc
        rate = self._yaw_rate()
        keep = self.motion.state() if cur is not None and isinstance(self.motion, Orbit) else None
        if keep is not None and spec.on_circle(rx, ry, rz):  # round the same circle: speed and heading change smoothly
            self.motion = Orbit(spec, None, t, yaw, tangential, rate, start=keep, stick_yaw_rate=self._stick_yaw_rate)
        else:

            def approach(t0):
                px, py, pz = self._ref_pos()
                tx, ty, tz = circle_point_nearest(spec, px, py)
                face = math.atan2(spec.cy - ty, spec.cx - tx)
                return LineMove(
                    (px, py, pz), (tx, ty, tz), self.cruise, acc, t0, self._ref_yaw(), face, rate, self._jerk()
                )

            self.motion = Orbit(
                spec, self._after_braking(approach), t, yaw, tangential, rate, stick_yaw_rate=self._stick_yaw_rate
            )
        prev = self.mode
        self.mode = Mode.ORBIT
        self.runner = self.follower = self.attitude = None
        self.rtl_phase = ""
        if prev is not Mode.ORBIT:
            self.notify(INFO, f"Mode: {Mode.ORBIT.value}")
        way = "clockwise" if spec.clockwise else "anticlockwise"
        self.notify(INFO, f"Orbit: radius {r:g} m, {abs(signed):.2f} m/s {way}")
        return True, "orbit"

    def orbit_spec(self) -> OrbitSpec | None:
        """The orbit being flown (ORBIT_EXECUTION_STATUS), or None."""
        if self.mode is Mode.ORBIT and isinstance(self.motion, Orbit):
            return self.motion.spec
        return None

    def _stick_yaw_rate(self) -> float:
        p = self.params
        yaw = self.sticks.read(self.t, float(p["COM_RC_LOSS_T"]), float(p["MAN_DEADZONE"]))[3]
        return -yaw * math.radians(float(p["MPC_MAN_Y_MAX"]))  # stick right: clockwise

    def set_roi(self, point) -> tuple[bool, str]:
        """Region of interest (x, y, z m), or None to clear it: in Hold, Mission and Orbit the
        vehicle turns (at MPC_YAWRAUTO_MAX) to keep it in front. Cleared at disarm."""
        self.roi = None if point is None else tuple(float(v) for v in point)
        if point is None and self.mode is Mode.LOITER and not self.landed:
            _keep_heading(self.motion, float(self.core.ref[9]), self.t, self._yaw_rate())
        return True, "roi"

    def _apply_roi(self, t: float, prev_yaw: float) -> None:
        """The heading the ROI asks for, in place of the motion's; after the ROI is cleared (or
        the mode leaves ROI_MODES) it hands back to the motion's heading without a step."""
        active = self.roi is not None and self.mode in ROI_MODES and not self.landed
        if not active and self._roi_slew is None:
            return
        r = self.core.ref
        want, rate = float(r[9]), float(r[10])
        if self._roi_slew is None:
            self._roi_slew = YawSlew(prev_yaw, self._yaw_rate())
            self._roi_slew.t = t - self.core.dt
        if active:
            dx, dy = self.roi[0] - r[0], self.roi[1] - r[1]
            d2 = dx * dx + dy * dy
            if d2 > ROI_MIN_DISTANCE**2:
                want, rate = math.atan2(dy, dx), (dy * r[3] - dx * r[4]) / d2
            else:
                want, rate = self._roi_slew.yaw, 0.0
        r[9], r[10] = self._roi_slew.step(t, want, rate)
        if not active and self._roi_slew.tracking:
            self._roi_slew = None

    def follow_target(self, fix: TargetFix) -> str:
        """A fix of the Follow Me target; '' if taken, else why it was ignored (and counted)."""
        return self.target.offer(fix, float(self.params["FLW_TGT_RS"]))

    def _follow_settings(self):
        p = self.params
        return (
            float(p["FLW_TGT_DST"]),
            float(p["FLW_TGT_HT"]),
            float(p["FLW_TGT_FA"]),
            int(p["FLW_TGT_ALT_M"]),
            float(p["FLW_TGT_MAX_VEL"]),
        )

    def load_mission(self, items: list[NavItem]) -> None:
        self.mission = list(items)
        self.mission_start_index = 0
        self.mission_finished = False
        if self.mode is Mode.MISSION:
            self.runner = MissionRunner(self.mission, self, 0)

    def set_mission_current(self, index: int):
        if not (0 <= index < max(1, len(self.mission))):
            return False, f"item {index} does not exist"
        self.mission_start_index = index
        self.mission_finished = False
        if self.mode is Mode.MISSION:
            self.runner = MissionRunner(self.mission, self, index)
        self.on_mission_current(self.mission[index].seq if self.mission else 0)
        return True, "current set"

    def mission_start(self, first: int = 0):
        if not self.mission:
            return False, "no mission"
        ok, why = self.set_mission_current(first)
        if not ok:
            return ok, why
        return self.set_mode(Mode.MISSION)

    def offboard_setpoint(self, sp: Setpoint) -> None:
        """A position/velocity/acceleration setpoint; in Offboard it is flown from the next step."""
        self.setpoint = sp
        self.att_setpoint = None
        if self.mode is Mode.OFFBOARD:
            if not isinstance(self.follower, OffboardMotion):
                self._start_offboard()
            self.follower.update(sp)

    def offboard_attitude(self, sp: AttitudeSetpoint) -> None:
        """An attitude or body-rate setpoint; in Offboard it is flown from the next step."""
        self.att_setpoint = sp
        self.setpoint = None
        if self.mode is Mode.OFFBOARD:
            if not isinstance(self.follower, OffboardAttitude):
                self._start_offboard()
            self.follower.update(sp)

    def offboard_signal(self) -> bool:
        sp = self.setpoint if self.setpoint is not None else self.att_setpoint
        return sp is not None and self.t - sp.t <= float(self.params["COM_OF_LOSS_T"])

    def manual_input(self, pitch: float, roll: float, throttle: float, yaw: float) -> bool:
        """Sticks over MAVLink, normalised (see :mod:`autopilot.sticks`); False if
        ``COM_RC_IN_MODE`` takes no MAVLink sticks (0: RC only, which this vehicle has not; 4: none)."""
        if int(self.params["COM_RC_IN_MODE"]) in (0, 4):
            return False
        self.sticks.update(self.t, pitch, roll, throttle, yaw)
        return True

    def manual_control_valid(self) -> bool:
        return self.sticks.valid(self.t, float(self.params["COM_RC_LOSS_T"]))

    @property
    def level(self) -> str:
        return ATTITUDE if self.attitude is not None else POSITION

    # ---- mission context (used by MissionRunner) ---------------------------------------
    def goto(self, target, yaw, t):
        def make(t):
            return LineMove(
                self._ref_pos(),
                target,
                self.cruise,
                self._acc(),
                t,
                self._ref_yaw(),
                yaw,
                self._yaw_rate(),
                self._jerk(),
            )

        return self._after_braking(make)

    def start_takeoff(self, alt, t):
        def make(t):
            x, y, z = self._ref_pos()
            v = float(self.params["MPC_Z_VEL_UP"])
            # Off the ground at once (a vertical acceleration step asks for no tilt): a reference
            # that eases upwards leaves the vehicle light on the ground, where the world's
            # contact and sensor noise rock it (the typical world's LQR then did not lift off).
            return LineMove(
                (x, y, max(z, 0.0)), (x, y, alt), v, self._acc(), t, self._ref_yaw(), None, self._yaw_rate()
            )

        return self._after_braking(make)

    def start_land(self, t):
        def make(t):
            x, y, z = self._ref_pos()
            # Aim below the ground: the descent ends on contact, and the landed detector takes over.
            v = float(self.params["MPC_LAND_SPEED"])
            return LineMove(
                (x, y, z), (x, y, -1.0), v, self._acc(), t, self._ref_yaw(), None, self._yaw_rate(), self._jerk()
            )

        return self._after_braking(make)

    def start_rtl(self, t):
        self.rtl_phase = ""
        return self._after_braking(self._rtl_motion)

    def continue_rtl(self, t):
        return self._rtl_motion(t)

    def hold_here(self, t):
        return Hold(self._ref_pos(), self._ref_yaw(), t, yaw_rate=self._yaw_rate())

    def takeoff_alt(self):
        return self.home[2] + float(self.params["MIS_TAKEOFF_ALT"])

    def acceptance_radius(self):
        return float(self.params["NAV_ACC_RAD"])

    def set_cruise(self, v):
        self.cruise = float(v)

    def landed_and_settled(self):
        return self.landed

    def reached(self, seq):
        self.on_item_reached(seq)

    def current(self, seq):
        self.on_mission_current(seq)

    # ---- internals ----------------------------------------------------------------
    def _acc(self) -> float:
        return shaping.horizontal_accel_limit(self.params)

    def _jerk(self) -> float:
        return float(self.params["MPC_JERK_AUTO"])

    def _yaw_rate(self) -> float:
        return math.radians(float(self.params["MPC_YAWRAUTO_MAX"]))

    def _after_braking(self, make) -> Motion:
        """``make(t)``, the motion of an automatic move; if the vehicle is moving, braking first."""
        x = self.core.est
        if self.landed or math.sqrt(x[VX] ** 2 + x[VY] ** 2 + x[VZ] ** 2) < MOVING:
            return make(self.t)
        return Then(BrakeHold(x, float(x[PSI]), self.limits, self.core.dt), make)

    def _start_offboard(self) -> None:
        """The offboard source for the kind of setpoint that came last, from where the vehicle is."""
        x = self.core.est
        horizon = float(self.params["COM_OF_LOSS_T"])
        if self.att_setpoint is not None:
            self.follower = OffboardAttitude(x, float(self.params["MPC_THR_HOVER"]), self.core.vehicle, horizon)
            self.follower.update(self.att_setpoint)
            self.attitude = self.follower
            return
        ref = list(self.core.ref)
        if self.landed or self.attitude is not None:
            ref[0:3] = self.position()
            ref[3:9] = [0.0] * 6
            ref[9], ref[10] = float(x[PSI]), 0.0
        self.follower = OffboardMotion(ref, x, self.limits, self.core.dt, horizon=horizon)
        if self.setpoint is not None:
            self.follower.update(self.setpoint)
        self.attitude = None
        self.motion = self.follower

    def _ref_pos(self):
        r = self.core.ref
        if self.landed:
            return self.position()
        return float(r[0]), float(r[1]), float(r[2])

    def _ref_yaw(self) -> float:
        return float(self.core.est[PSI]) if self.landed else float(self.core.ref[9])

    def _enter(self, mode: Mode, keep_takeoff: bool = False, hold_at=None) -> None:
        prev = self.mode
        self.mode = mode
        t = self.t
        x = self.core.est
        self.runner = None
        self.follower = None
        self.attitude = None
        self.rtl_phase = ""
        if mode is Mode.LOITER:
            if hold_at is not None:
                self.motion = Hold(hold_at, self._ref_yaw(), t, yaw_rate=self._yaw_rate())
            elif self.landed:
                self.motion = Hold(self.position(), float(x[PSI]), t, yaw_rate=self._yaw_rate())
            else:  # brake within the shaping limits, then hold where it stopped
                self.motion = BrakeHold(x, float(x[PSI]), self.limits, self.core.dt)
        elif mode is Mode.POSCTL:
            self.motion = PositionSticks(self.sticks, self.params, x, self.core.dt, lambda: self.landed)
        elif mode in ATTITUDE_MODES:
            self.attitude = TiltSticks(
                self.sticks,
                self.params,
                x,
                self.core.dt,
                lambda: self.landed,
                self.core.vehicle,
                stabilized=mode is Mode.STABILIZED,
            )
        elif mode is Mode.TAKEOFF:
            if not keep_takeoff:
                self.takeoff_target = self.home[2] + float(self.params["MIS_TAKEOFF_ALT"])
            self.motion = self.start_takeoff(self.takeoff_target, t)
        elif mode is Mode.LAND:
            self.motion = self.start_land(t)
        if self.nav_lost and mode in (Mode.ALTCTL, Mode.LAND):
            self._fly_without_position(mode, x)
        elif mode is Mode.RTL:
            self.motion = self.start_rtl(t)
        elif mode is Mode.MISSION:
            self.runner = MissionRunner(self.mission, self, self.mission_start_index)
            self.motion = self.runner.update(t)
        elif mode is Mode.OFFBOARD:
            self._start_offboard()
        elif mode is Mode.FOLLOW:
            if self.target.age(t) > float(self.params["FLW_TGT_LOSS_T"]):
                self.target.reset()  # an old fix is not followed: wait for the target
            self._follow_had_target = False
            self.motion = FollowMotion(
                self.target, self._follow_settings, self.home[2], x, list(self.core.ref), self.limits, self.core.dt
            )
        if prev is not mode:
            self.notify(INFO, f"Mode: {mode.value}")

    def _rtl_motion(self, t):
        x, y, z = self._ref_pos()
        hx, hy, hz = self.home
        ret = hz + float(self.params["RTL_RETURN_ALT"])
        if self.landed:
            self.rtl_phase = "land"
            return Hold((x, y, z), self._ref_yaw(), t)
        yaw, rate = self._ref_yaw(), self._yaw_rate()
        if self.rtl_phase == "" and z < ret - 0.2:
            self.rtl_phase = "climb"
            up = float(self.params["MPC_Z_VEL_UP"])
            return LineMove((x, y, z), (x, y, ret), up, self._acc(), t, yaw, None, rate, self._jerk())
        if self.rtl_phase in ("", "climb") and math.hypot(x - hx, y - hy) > 0.5:
            self.rtl_phase = "return"
            return LineMove((x, y, z), (hx, hy, z), self.cruise, self._acc(), t, yaw, None, rate, self._jerk())
        # Land at home, as PX4's RTL does: from the reference (at home after the return leg), not
        # from wherever the vehicle is (start_land brakes and lands there, a Land command's meaning).
        self.rtl_phase = "land"
        v = float(self.params["MPC_LAND_SPEED"])
        return LineMove((x, y, z), (hx, hy, -1.0), v, self._acc(), t, yaw, None, rate, self._jerk())

    def _wants_up(self) -> bool:
        """Is the flight logic asking to leave (or stay off) the ground?"""
        core = self.core
        if self.attitude is not None:
            a = core.aref
            if a[A_THRUST] >= 0.0:
                veh = core.vehicle
                return a[A_THRUST] > veh.mass * veh.gravity
            return a[A_VZ] > 0.05
        return core.ref[2] > LANDED_Z or core.ref[5] > 0.05

    def _update_landed(self) -> None:
        x = self.core.est
        speed = math.sqrt(x[VX] ** 2 + x[VY] ** 2 + x[VZ] ** 2)
        wants_down = not self._wants_up() or not self.core.motors_on
        # On the ground: low, or (PX4's land detector; the height estimate may be a few dm off)
        # pressing down on it: asked to descend, not moving, thrust well below hover.
        veh, core = self.core.vehicle, self.core
        if self.attitude is None:
            asked_down = core.ref[5] < -0.05
        elif core.aref[A_THRUST] >= 0.0:  # thrust given (Stabilized, Descend): below hover
            asked_down = core.aref[A_THRUST] < veh.mass * veh.gravity
        else:
            asked_down = core.aref[A_VZ] < -0.05
        low_thrust = core.u[0] < LANDED_THRUST * veh.mass * veh.gravity
        pressing = core.motors_on and asked_down and low_thrust and abs(x[VZ]) < 0.1
        on_ground = (x[Z] < LANDED_Z or pressing) and speed < LANDED_SPEED and wants_down
        if self.landed:
            # Off the ground when asked up and rising (the height alone may be a few dm off).
            if x[Z] > 2 * LANDED_Z and (self._wants_up() or x[VZ] > LANDED_SPEED):
                self.landed = False
                self._took_off = True
                if self.takeoff_at is None:
                    self.takeoff_at = self.t
        elif on_ground:
            if self._landed_since == 0.0:
                self._landed_since = self.t
            if self.t - self._landed_since >= LANDED_TIME:
                self.landed = True
                self._landed_since = 0.0
                self._landed_time = self.t
                self.landed_at = self.t
                self.notify(INFO, "Landing detected")
        else:
            self._landed_since = 0.0

    def update(self) -> None:
        """Once per step, before the core steps: mode logic, then the reference."""
        t = self.t
        self._update_landed()
        if self.mode is Mode.OFFBOARD and not self.offboard_signal():
            self.notify(WARNING, "Offboard setpoints lost: holding")
            self._enter(Mode.LOITER)
        if self.mode is Mode.TAKEOFF and self.motion.done(t) and abs(self.position()[2] - self.takeoff_target) < 0.2:
            self.notify(INFO, "Takeoff complete")
            self._enter(Mode.LOITER, hold_at=self.motion.target())
        if self.mode is Mode.RTL and self.rtl_phase in ("climb", "return") and self.motion.done(t):
            self.motion = self._rtl_motion(t)
        if self.mode is Mode.MISSION and self.runner is not None:
            self.motion = self.runner.update(t)
            if self.runner.finished and not self.mission_finished:
                self.mission_finished = True
                self.notify(INFO, "Mission finished")
        if self.mode is Mode.ORBIT and self.motion.done(t):
            self.notify(INFO, "Orbit complete")
            self._enter(Mode.LOITER)
        if self.mode is Mode.FOLLOW:
            if self.target.pos is not None and not self._follow_had_target:
                self._follow_had_target = True
                self.notify(INFO, "Follow Me: following the target")
            lost = float(self.params["FLW_TGT_LOSS_T"])
            if self._follow_had_target and self.target.age(t) > lost:
                self.notify(WARNING, f"Follow Me: no target fix for {lost:g} s: holding")
                self._enter(Mode.LOITER)
        if self.failsafes is not None:
            self.failsafes.update()
        core = self.core
        if self.attitude is not None:
            self.attitude.fill(t, core.aref, core.est)
            # The position reference follows the vehicle (telemetry, landing detection).
            core.ref[0:6] = core.est[0:6]
            core.ref[6:9] = 0.0
            core.ref[9], core.ref[10] = core.est[PSI], core.est[R_RATE]
            self._roi_slew = None
            core.set_level(ATTITUDE)
        else:
            prev_yaw = float(core.ref[9])
            self.motion.fill(t, core.ref, core.est)
            self._apply_roi(t, prev_yaw)
            core.set_level(POSITION)
        if self.armed:
            self._auto_disarm()
        # Motors: on while armed and flying or asked to climb; idle on the ground otherwise.
        if self.armed and (not self.landed or self._wants_up()):
            self.core.engage()
        elif self.core.motors_on:
            self.core.cut()
        # The battery feels the thrust the rotors give (after allocation), not what was asked for.
        veh = self.core.vehicle
        om = self.core.omega_sq
        spinning = self.core.motors_on or self.core.motor_test is not None  # a motor test drains it too
        thrust = veh.k_f * (om[0] + om[1] + om[2] + om[3]) if spinning else 0.0
        self.battery.update(self.core.dt, thrust / (veh.mass * veh.gravity), float(self.params["SIM_BAT_DRAIN"]))

    def _auto_disarm(self) -> None:
        if not self.landed:
            return
        if self._took_off:
            if self.t - self._landed_time >= float(self.params["COM_DISARM_LAND"]):
                self.disarm(reason="landed")
        else:
            limit = float(self.params["COM_DISARM_PRFLT"])
            if limit > 0 and self.t - self._armed_at >= limit and not self._wants_up():
                self.disarm(reason="no takeoff")

    def after_step(self, ok: bool) -> None:
        """After the core stepped: react to a diverged step."""
        if not ok and self.armed:
            self.notify(CRITICAL, f"Emergency: {self.core.fault}: motors cut")
            self.armed = False
            self._flight_ended()
