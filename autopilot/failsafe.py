"""Failsafes, in simulation time: ground-station link loss, manual-control (stick) loss,
geofence, battery, flight envelope. Each watches the vehicle and asks the commander for
hold, return or land (or cuts the motors), once per event, with a STATUSTEXT saying why.
Flight-core frame; no MAVLink.

Fence regions (x east, y north, m, about the local origin): ``("polygon", inclusion, [(x, y), ...])``
and ``("circle", inclusion, (cx, cy, r))``.
"""

from __future__ import annotations

import math

from sim_bridge.state import PHI, THETA, VX, VY, VZ

from .commander import CRITICAL, WARNING, Mode

ACT_OFF, ACT_HOLD, ACT_RETURN, ACT_LAND = 0, 1, 2, 3
ACT_TERMINATE, ACT_DISARM, ACT_HOLD_MODE = 5, 6, 7  # NAV_RCL_ACT only (PX4's values)
ACTION_NAMES = {
    ACT_OFF: "warn only",
    ACT_HOLD: "hold",
    ACT_RETURN: "return",
    ACT_LAND: "land",
    ACT_TERMINATE: "terminate",
    ACT_DISARM: "disarm",
    ACT_HOLD_MODE: "hold",
}
# COM_RCL_EXCEPT bits: the modes in which a loss of manual control is ignored.
RCL_EXCEPT_MISSION, RCL_EXCEPT_AUTO, RCL_EXCEPT_OFFBOARD = 1, 2, 4
_RCL_EXCEPT_MODES = {
    RCL_EXCEPT_MISSION: (Mode.MISSION,),
    RCL_EXCEPT_AUTO: (Mode.LOITER, Mode.TAKEOFF, Mode.LAND, Mode.RTL),
    RCL_EXCEPT_OFFBOARD: (Mode.OFFBOARD,),
}


def inside_polygon(x: float, y: float, pts) -> bool:
    """Even-odd rule."""
    inside = False
    n = len(pts)
    for i in range(n):
        x1, y1 = pts[i]
        x2, y2 = pts[(i + 1) % n]
        if (y1 > y) != (y2 > y) and x < (x2 - x1) * (y - y1) / (y2 - y1) + x1:
            inside = not inside
    return inside


def fence_violation(x: float, y: float, z: float, home, regions, max_hor: float, max_ver: float) -> str:
    """Why (x, y, z) is outside the fence, or '' if it is inside."""
    hx, hy, hz = home
    if max_hor > 0 and math.hypot(x - hx, y - hy) > max_hor:
        return f"more than {max_hor:g} m from home"
    if max_ver > 0 and z - hz > max_ver:
        return f"more than {max_ver:g} m above home"
    inclusions = [r for r in regions if r[1]]
    if inclusions and not any(_in_region(x, y, r) for r in inclusions):
        return "outside the inclusion fence"
    for r in regions:
        if not r[1] and _in_region(x, y, r):
            return "inside an exclusion fence"
    return ""


def _in_region(x, y, region) -> bool:
    kind, _, geo = region
    if kind == "circle":
        cx, cy, r = geo
        return math.hypot(x - cx, y - cy) <= r
    return inside_polygon(x, y, geo)


class Failsafes:
    CHECK_PERIOD = 0.1  # s of simulation time between fence checks

    def __init__(self, commander, params, battery) -> None:
        self.c = commander
        self.params = params
        self.battery = battery
        self.fence: list = []
        self.gcs_heartbeat_t: float | None = None  # set by the MAVLink layer
        self.link_lost_at: float | None = None
        self.link_action_done = False
        self.fence_breached = False
        self.bat_low_done = False
        self.bat_crit_done = False
        self.envelope_done = False
        self.rc_seen = False  # sticks were valid at some point since arming: their loss counts
        self.rc_lost = False
        self._next_fence = 0.0
        self.gps_lost = False
        self.motors_reported = [False] * 4
        self.events: list[tuple[float, str]] = []  # (time, what) for reports and tests

    def _event(self, severity: str, text: str) -> None:
        self.events.append((self.c.t, text))
        self.c.notify(severity, text)

    def _act(self, action: int, why: str) -> None:
        c = self.c
        if action in (ACT_TERMINATE, ACT_DISARM):
            self._event(CRITICAL, f"Failsafe: {why}: {ACTION_NAMES[action]}")
            c.disarm(force=True, reason=why)
            return
        if action == ACT_HOLD_MODE:
            c.set_mode(Mode.LOITER, force=True)
            self._event(WARNING, f"{why}: hold")
            return
        if action == ACT_HOLD:
            c.set_mode(Mode.LOITER, force=True)
        elif action == ACT_RETURN:
            c.set_mode(Mode.RTL, force=True)
        elif action == ACT_LAND:
            c.set_mode(Mode.LAND, force=True)
        self._event(CRITICAL if action else WARNING, f"Failsafe: {why}: {ACTION_NAMES[action]}")

    def outside_fence(self) -> str:
        return self.fence_violation(*self.c.position())

    def fence_violation(self, x: float, y: float, z: float) -> str:
        """Why the point (x, y, z) m would be outside the geofence, or ''."""
        p = self.params
        return fence_violation(
            x, y, z, self.c.home, self.fence, float(p["GF_MAX_HOR_DIST"]), float(p["GF_MAX_VER_DIST"])
        )

    def update(self) -> None:
        c = self.c
        t = c.t
        flying = c.armed and not c.landed
        if not c.armed:
            self.bat_low_done = self.bat_crit_done = self.envelope_done = False
            self.fence_breached = False
        self._link(t, flying)
        self._manual(t, flying)
        self._sensors(flying)
        if flying:
            self._battery()
            self._envelope()
            if t >= self._next_fence:
                self._next_fence = t + self.CHECK_PERIOD
                self._geofence()

    def _link(self, t: float, flying: bool) -> None:
        action = int(self.params["NAV_DLL_ACT"])
        if action == ACT_OFF or self.gcs_heartbeat_t is None:
            return
        lost = t - self.gcs_heartbeat_t > float(self.params["COM_DL_LOSS_T"])
        if not lost:
            if self.link_lost_at is not None:
                self.c.notify("info", "Ground-station link regained")
            self.link_lost_at = None
            self.link_action_done = False
            return
        if self.link_lost_at is None:
            self.link_lost_at = t
            if flying:
                self.c.set_mode(Mode.LOITER, force=True)
                self._event(CRITICAL, "Failsafe: ground-station link lost: hold")
                if action == ACT_HOLD:
                    self.link_action_done = True
        if flying and not self.link_action_done and t - self.link_lost_at >= float(self.params["COM_DLL_HOLD_T"]):
            self.link_action_done = True
            self._act(action, "ground-station link lost")

    def on_arm(self) -> None:
        """PX4: sticks absent at arming do not count as lost until they have been seen."""
        self.rc_seen = self.c.manual_control_valid()
        self.rc_lost = False

    def _manual(self, t: float, flying: bool) -> None:
        c = self.c
        if c.manual_control_valid():
            if self.rc_lost:
                c.notify("info", "Manual control regained")
            self.rc_lost = False
            if c.armed:
                self.rc_seen = True
            return
        if not c.armed or not self.rc_seen or self.rc_lost:
            return
        self.rc_lost = True
        action = int(self.params["NAV_RCL_ACT"])
        excepted = any(
            int(self.params["COM_RCL_EXCEPT"]) & bit and c.mode in modes for bit, modes in _RCL_EXCEPT_MODES.items()
        )
        if not flying or excepted or action == ACT_OFF:
            self._event(WARNING, "Manual control lost")
            return
        self._act(action, "manual control lost")

    def _sensors(self, flying: bool) -> None:
        """GPS loss (dead-reckoning, then the position failsafe), the position estimate, and
        failed motors, as the health checks see them."""
        c, h = self.c, self.c.health
        if h is None:
            return
        for i, failed in enumerate(h.motor_failed):
            if failed and not self.motors_reported[i]:
                self.motors_reported[i] = True
                self._event(CRITICAL, f"Motor {i + 1} failure detected")
        if not c.armed:
            h.clear_motor_failures()
            self.motors_reported = [False] * 4
            c.nav_lost = c.height_lost = False
        if not h.uses_ekf:
            return
        if not h.present("gps") or not h.ok("gps"):
            if not self.gps_lost:
                self.gps_lost = True
                if flying:
                    tout = float(self.params["EKF_NOAID_TOUT"])
                    self._event(WARNING, f"GPS lost: dead-reckoning (up to {tout:g} s)")
        elif self.gps_lost:
            self.gps_lost = False
            c.notify("info", "GPS regained")
        if flying and not h.height_valid() and not c.height_lost:
            self._event(CRITICAL, "Failsafe: height estimate lost: descend")
            c.lose_height()
            return
        if h.position_valid() and h.height_valid():
            if c.nav_lost:
                c.regain_position()
                c.notify("info", "Position estimate regained")
            return
        if flying and not c.nav_lost:
            land = int(self.params["EKF_FAIL_ACT"]) == ACT_LAND
            self._event(CRITICAL, f"Failsafe: position estimate lost: {'land' if land else 'hold altitude'}")
            c.lose_position(land)

    def _battery(self) -> None:
        rem = self.battery.remaining
        if not self.bat_crit_done and rem < float(self.params["BAT_CRIT_THR"]):
            self.bat_crit_done = self.bat_low_done = True
            self._act(ACT_LAND, f"battery critical ({100 * rem:.0f} %)")
        elif not self.bat_low_done and rem < float(self.params["BAT_LOW_THR"]):
            self.bat_low_done = True
            self._act(ACT_RETURN, f"battery low ({100 * rem:.0f} %)")

    def _envelope(self) -> None:
        x = self.c.core.est
        tilt = math.degrees(max(abs(x[PHI]), abs(x[THETA])))
        speed = math.sqrt(x[VX] ** 2 + x[VY] ** 2 + x[VZ] ** 2)
        why = ""
        # Short texts: one STATUSTEXT holds 50 characters.
        if tilt > float(self.params["FD_FAIL_TILT"]):
            why = f"tilt {tilt:.0f} > {float(self.params['FD_FAIL_TILT']):g} deg"
        elif speed > float(self.params["FD_FAIL_SPEED"]):
            why = f"speed {speed:.1f} > {float(self.params['FD_FAIL_SPEED']):g} m/s"
        if not why or self.envelope_done:
            return
        self.envelope_done = True
        if int(self.params["FD_ACT"]) == 0:
            self._event(CRITICAL, f"Failsafe: {why}: motors cut")
            self.c.disarm(force=True, reason="flight envelope")
        else:
            self._act(ACT_LAND, why)

    def _geofence(self) -> None:
        why = self.outside_fence()
        if why and not self.fence_breached:
            self.fence_breached = True
            self._act(int(self.params["GF_ACTION"]), f"fence: {why}")
        elif not why:
            self.fence_breached = False
