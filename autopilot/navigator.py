"""Mission execution in the flight-core frame: a list of navigation items flown in order.

The MAVLink layer turns uploaded mission items into :class:`NavItem` (positions already in
x east / y north / z up about home); this module only knows what each kind of item means.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum


class Nav(Enum):
    WAYPOINT = "waypoint"
    TAKEOFF = "takeoff"
    LAND = "land"
    RTL = "rtl"
    LOITER_TIME = "loiter_time"
    CHANGE_SPEED = "change_speed"
    ROI = "roi"  # DO_SET_ROI_LOCATION: face this point from now on
    ROI_NONE = "roi_none"  # DO_SET_ROI_NONE


IMMEDIATE = (Nav.CHANGE_SPEED, Nav.ROI, Nav.ROI_NONE)  # DO items: act and go on at once


@dataclass
class NavItem:
    seq: int
    kind: Nav
    target: tuple = (None, None, None)  # m; None = keep the current coordinate
    hold_s: float = 0.0
    radius: float = 0.0  # acceptance radius, 0 = NAV_ACC_RAD
    yaw: float | None = None  # rad, flight-core convention; None = keep
    speed: float | None = None  # CHANGE_SPEED


class MissionRunner:
    """Steps through ``items``. ``fly(t, motion)``-style callbacks come from the commander:

    * ``ctx.goto(target, yaw, t)`` → a Motion to the target at cruise speed;
    * ``ctx.start_takeoff(alt, t)``, ``ctx.start_land(t)``, ``ctx.start_rtl(t)``;
    * ``ctx.position()`` (current x, y, z), ``ctx.reached(seq)``, ``ctx.current(seq)``.
    """

    def __init__(self, items: list[NavItem], ctx, start: int = 0) -> None:
        self.items = items
        self.ctx = ctx
        self.index = start
        self.phase = "start"
        self.motion = None
        self.t_phase = 0.0
        self.finished = False

    @property
    def current_seq(self) -> int:
        if self.index < len(self.items):
            return self.items[self.index].seq
        return self.items[-1].seq if self.items else 0

    def _target(self, item: NavItem) -> tuple[float, float, float]:
        px, py, pz = self.ctx.position()
        tx, ty, tz = item.target
        return (px if tx is None else tx, py if ty is None else ty, pz if tz is None else tz)

    def _start_item(self, t: float) -> None:
        while self.index < len(self.items) and self.items[self.index].kind in IMMEDIATE:
            item = self.items[self.index]
            if item.kind is Nav.CHANGE_SPEED and item.speed is not None and item.speed > 0:
                self.ctx.set_cruise(item.speed)
            elif item.kind is Nav.ROI:
                self.ctx.set_roi(self._target(item))
            elif item.kind is Nav.ROI_NONE:
                self.ctx.set_roi(None)
            self.ctx.reached(item.seq)
            self.index += 1
        if self.index >= len(self.items):
            self.finished = True
            self.motion = self.ctx.hold_here(t)
            self.phase = "done"
            return
        item = self.items[self.index]
        self.ctx.current(item.seq)
        self.t_phase = t
        if item.kind is Nav.TAKEOFF:
            alt = item.target[2] if item.target[2] is not None else self.ctx.takeoff_alt()
            self.motion = self.ctx.start_takeoff(alt, t)
            self.phase = "takeoff"
        elif item.kind is Nav.LAND:
            if item.target[0] is not None and item.target[1] is not None:
                x, y, _ = self.ctx.position()
                if math.hypot(item.target[0] - x, item.target[1] - y) > 0.5:
                    self.motion = self.ctx.goto((item.target[0], item.target[1], self.ctx.position()[2]), None, t)
                    self.phase = "land_approach"
                    return
            self.motion = self.ctx.start_land(t)
            self.phase = "land"
        elif item.kind is Nav.RTL:
            self.motion = self.ctx.start_rtl(t)
            self.phase = "rtl"
        else:  # WAYPOINT, LOITER_TIME
            if self.ctx.landed:
                self.motion = self.ctx.start_takeoff(max(self.ctx.takeoff_alt(), self._target(item)[2]), t)
                self.phase = "auto_takeoff"
                return
            self.motion = self.ctx.goto(self._target(item), item.yaw, t)
            self.phase = "goto"

    def update(self, t: float):
        """Advance the mission; return the Motion to fly now."""
        if self.phase == "start":
            self._start_item(t)
            return self.motion
        if self.finished:
            return self.motion
        item = self.items[self.index]
        if self.phase == "auto_takeoff" and self.motion.done(t) and self._close(self.motion.target(), 0.3):
            self.motion = self.ctx.goto(self._target(item), item.yaw, t)
            self.phase = "goto"
        elif self.phase == "takeoff" and self.motion.done(t) and self._close(self.motion.target(), 0.3):
            self._next(t)
        elif self.phase == "land_approach" and self.motion.done(t) and self._close(self.motion.target(), 0.5):
            self.motion = self.ctx.start_land(t)
            self.phase = "land"
        elif self.phase in ("land", "rtl"):
            if self.phase == "rtl" and self.motion.done(t) and self.ctx.rtl_phase in ("climb", "return"):
                self.motion = self.ctx.continue_rtl(t)  # next leg: climb → return → land
            if self.ctx.landed_and_settled():
                self.ctx.reached(item.seq)
                self.index += 1
                self.finished = True
                self.phase = "done"
        elif self.phase == "goto":
            radius = item.radius if item.radius > 0 else self.ctx.acceptance_radius()
            if self.motion.done(t) and self._close(self.motion.target(), radius):
                hold = item.hold_s if item.kind is Nav.WAYPOINT else max(item.hold_s, 0.0)
                self.phase = "hold"
                self.t_phase = t
                self.hold_for = hold
        elif self.phase == "hold" and t - self.t_phase >= self.hold_for:
            self._next(t)
        return self.motion

    def _close(self, target, radius: float) -> bool:
        px, py, pz = self.ctx.position()
        return math.dist((px, py, pz), target) <= radius

    def _next(self, t: float) -> None:
        self.ctx.reached(self.items[self.index].seq)
        self.index += 1
        self._start_item(t)
