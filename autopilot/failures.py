"""Failure injection, as PX4 SITL offers it (``SYS_FAILURE_EN``, ``MAV_CMD_INJECT_FAILURE``):
which units and failure types exist (MAVLink's FAILURE_UNIT and FAILURE_TYPE numbers), which
combinations apply, and where each goes. Sensors and motors fail in the simulated world
(:meth:`sim_bridge.world.World.inject`), so the estimator, the health checks and the failsafes
meet them only through their effects; the battery fails in its readings; the MAVLink link in
what the vehicle sends.
"""

from __future__ import annotations

# FAILURE_TYPE
OK, OFF, STUCK, GARBAGE, WRONG, SLOW, DELAYED, INTERMITTENT = range(8)
TYPE_NAMES = ("ok", "off", "stuck", "garbage", "wrong", "slow", "delayed", "intermittent")
ALL = frozenset(range(8))

# FAILURE_UNIT → (name, what it is called in messages, the types that apply, instances)
UNITS = {
    0: ("gyro", "gyro", ALL, 1),
    1: ("accel", "accelerometer", ALL, 1),
    2: ("mag", "magnetometer", ALL, 1),
    3: ("baro", "barometer", ALL, 1),
    4: ("gps", "GPS", ALL, 1),
    100: ("battery", "battery", frozenset({OK, OFF, WRONG}), 1),
    101: ("motor", "motor", frozenset({OK, OFF, STUCK, WRONG, SLOW, INTERMITTENT}), 4),
    105: ("mavlink", "MAVLink link", frozenset({OK, OFF, INTERMITTENT}), 1),
}
WORLD_UNITS = {"gyro", "accel", "mag", "baro", "gps", "motor"}
SENSOR_UNITS = WORLD_UNITS - {"motor"}  # what only an estimator that reads sensors can feel


def check(unit: int, ftype: int, instance: int) -> str:
    """Why (unit, type, instance) cannot be injected, or '' if it can."""
    if unit not in UNITS:
        return f"unit {unit} not supported (supported: {', '.join(str(u) for u in UNITS)})"
    name, title, types, instances = UNITS[unit]
    if not 0 <= ftype < len(TYPE_NAMES):
        return f"failure type {ftype} unknown"
    if ftype not in types:
        return f"{title}: type '{TYPE_NAMES[ftype]}' not supported"
    if not 0 <= instance <= instances:
        return f"{title}: instance {instance} does not exist (0 = all, 1..{instances})"
    return ""


def describe(unit: int, ftype: int, instance: int) -> str:
    name, title, _, instances = UNITS[unit]
    which = f" {instance}" if instances > 1 and instance else ("s" if instances > 1 else "")
    return f"{title}{which} {TYPE_NAMES[ftype]}"
