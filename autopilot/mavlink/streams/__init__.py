"""Telemetry streams: one class per message, PX4-like default rates, a per-link scheduler.

Rates are in **simulation** time, so a log taken at 20× holds what a 1× log holds. So that
telemetry cannot starve the control loop at high speed-up, each link has a budget of
messages per *wall* second (``WALL_BUDGET``); when speed-up × the sum of the rates exceeds
it, every interval but the heartbeat's is stretched by the same factor (reported in the
benchmark). The heartbeat is sent every simulated second, and at least once per wall
second when the simulation runs slower than real time.
"""

from __future__ import annotations

import heapq

from ..dialect import mavlink as M
from .estimator import EstimatorStatus, HilStateQuaternion, Odometry
from .sensors import GpsRawInt, HighresImu, ScaledImu, ScaledPressure, Vibration
from .state import (
    Altitude,
    Attitude,
    AttitudeQuaternion,
    GlobalPositionInt,
    GpsGlobalOrigin,
    HomePosition,
    LocalPositionNed,
    VfrHud,
)
from .status import (
    BatteryStatus,
    CurrentMode,
    ExtendedSysState,
    FlightInformation,
    Heartbeat,
    MissionCurrent,
    OrbitExecutionStatus,
    ProjectValues,
    SysStatus,
    SystemTime,
)
from .targets import ActuatorOutputStatus, AttitudeTarget, EscStatus, PositionTargetLocalNed, ServoOutputRaw

WALL_BUDGET = 3000.0  # messages per wall second per link, heartbeat excluded
MIN_INTERVAL = 0.001  # s of simulation time: no stream faster than 1 kHz

STREAMS = [
    Heartbeat(),
    SysStatus(),
    Attitude(),
    AttitudeQuaternion(),
    LocalPositionNed(),
    GlobalPositionInt(),
    Altitude(),
    GpsGlobalOrigin(),
    GpsRawInt(),
    HomePosition(),
    ExtendedSysState(),
    VfrHud(),
    BatteryStatus(),
    SystemTime(),
    MissionCurrent(),
    CurrentMode(),
    ProjectValues(),
    HighresImu(),
    ScaledImu(),
    ScaledPressure(),
    Vibration(),
    EstimatorStatus(),
    Odometry(),
    HilStateQuaternion(),
    AttitudeTarget(),
    PositionTargetLocalNed(),
    ServoOutputRaw(),
    ActuatorOutputStatus(),
    EscStatus(),
    OrbitExecutionStatus(),
    FlightInformation(),
]
BY_ID = {s.msg_id: s for s in STREAMS}

# REQUEST_DATA_STREAM groups (ArduPilot's grouping of the same messages).
DATA_STREAM_GROUPS = {
    M.MAV_DATA_STREAM_EXTENDED_STATUS: ["SYS_STATUS", "GPS_RAW_INT", "MISSION_CURRENT", "EXTENDED_SYS_STATE"],
    M.MAV_DATA_STREAM_POSITION: ["GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"],
    M.MAV_DATA_STREAM_EXTRA1: ["ATTITUDE", "ATTITUDE_QUATERNION"],
    M.MAV_DATA_STREAM_EXTRA2: ["VFR_HUD"],
    M.MAV_DATA_STREAM_EXTRA3: ["BATTERY_STATUS", "SYSTEM_TIME", "HOME_POSITION", "NAMED_VALUE_FLOAT", "VIBRATION"],
    M.MAV_DATA_STREAM_RAW_SENSORS: ["HIGHRES_IMU", "SCALED_IMU", "SCALED_PRESSURE"],
    M.MAV_DATA_STREAM_RAW_CONTROLLER: ["ATTITUDE_TARGET", "POSITION_TARGET_LOCAL_NED", "SERVO_OUTPUT_RAW"],
}


class Scheduler:
    """Which stream is due on one link, in simulation time."""

    def __init__(self, profile: str, phase: float = 0.0) -> None:
        col = 0 if profile == "gcs" else 1
        self.default = {s.msg_id: (1.0 / s.rates[col] if s.rates[col] > 0 else 0.0) for s in STREAMS}
        self.interval = dict(self.default)  # s of simulation time; 0 = off
        # Every stream of this vehicle keeps one time offset, ``phase`` (0..1) of a second: its
        # messages still fall due together (one datagram per link and pass), while the vehicles of
        # one process, each with its own phase, take turns instead of all falling due in the same
        # step, which would make that step's MAVLink pass the slow one. Heartbeat at once.
        self.next_due = {
            mid: 0.0 if mid == Heartbeat.msg_id or iv <= 0.0 else phase % iv for mid, iv in self.interval.items()
        }
        self.stretch = 1.0
        self.speedup = 1.0
        # (due time, message id) of every stream that is on; an entry whose time is no longer the
        # stream's next_due is stale and dropped when it comes up. A pass pops only what is due.
        self._heap = [(nd, mid) for mid, nd in self.next_due.items() if self.interval[mid] > 0.0]
        heapq.heapify(self._heap)

    def set_interval(self, msg_id: int, interval_s: float | None) -> None:
        """``None`` = the default rate; 0 = off; anything else at most 1 kHz of simulation time."""
        if interval_s is None:
            self.interval[msg_id] = self.default[msg_id]
        else:
            self.interval[msg_id] = 0.0 if interval_s <= 0.0 else max(MIN_INTERVAL, interval_s)
        self.next_due[msg_id] = 0.0
        if self.interval[msg_id] > 0.0:
            heapq.heappush(self._heap, (0.0, msg_id))
        self.retune(self.speedup)

    def retune(self, speedup: float) -> None:
        self.speedup = speedup
        rate = sum(BY_ID[mid].count / iv for mid, iv in self.interval.items() if iv > 0 and mid != Heartbeat.msg_id)
        self.stretch = max(1.0, speedup * rate / WALL_BUDGET)

    def due(self, t: float) -> list[int]:
        heap = self._heap
        out: list[int] = []
        while heap and heap[0][0] <= t:
            nd, mid = heapq.heappop(heap)
            iv = self.interval[mid]
            if iv <= 0.0 or nd != self.next_due[mid] or mid in out:
                continue  # off, or a stale entry
            step = iv * (min(1.0, self.speedup) if mid == Heartbeat.msg_id else self.stretch)
            nxt = nd + step
            nxt = self.next_due[mid] = nxt if nxt > t else t + step
            heapq.heappush(heap, (nxt, mid))
            out.append(mid)
        return out

    def effective_rate(self, msg_id: int) -> float:
        iv = self.interval.get(msg_id, 0.0)
        return 0.0 if iv <= 0 else 1.0 / (iv * (1.0 if msg_id == Heartbeat.msg_id else self.stretch))
