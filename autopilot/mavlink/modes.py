"""PX4's flight-mode encoding (custom_mode = sub << 24 | main << 16) and the standard modes.

See PX4 ``src/modules/commander/px4_custom_mode.h``; MAV_AUTOPILOT_PX4 makes QGroundControl
and MAVSDK show and command these.
"""

from __future__ import annotations

from ..commander import Mode

MAIN_POSCTL, MAIN_AUTO, MAIN_OFFBOARD = 3, 4, 6
SUB_TAKEOFF, SUB_LOITER, SUB_MISSION, SUB_RTL, SUB_LAND = 2, 3, 4, 5, 6

# mode → (main, sub, name, MAV_STANDARD_MODE)
TABLE = {
    Mode.POSCTL: (MAIN_POSCTL, 0, "Position", 1),  # POSITION_HOLD
    Mode.LOITER: (MAIN_AUTO, SUB_LOITER, "Hold", 1),
    Mode.OFFBOARD: (MAIN_OFFBOARD, 0, "Offboard", 0),
    Mode.TAKEOFF: (MAIN_AUTO, SUB_TAKEOFF, "Takeoff", 5),
    Mode.MISSION: (MAIN_AUTO, SUB_MISSION, "Mission", 4),
    Mode.RTL: (MAIN_AUTO, SUB_RTL, "Return", 3),  # SAFE_RECOVERY
    Mode.LAND: (MAIN_AUTO, SUB_LAND, "Land", 6),
}
ORDER = [Mode.POSCTL, Mode.LOITER, Mode.OFFBOARD, Mode.TAKEOFF, Mode.MISSION, Mode.RTL, Mode.LAND]
STANDARD_TO_MODE = {1: Mode.LOITER, 3: Mode.RTL, 4: Mode.MISSION, 5: Mode.TAKEOFF, 6: Mode.LAND}


def custom_mode(mode: Mode) -> int:
    main, sub, _, _ = TABLE[mode]
    return (sub << 24) | (main << 16)


def from_main_sub(main: int, sub: int) -> Mode | None:
    """The mode for PX4 (main, sub); sub 0 of AUTO means LOITER in PX4's commander."""
    if main == MAIN_AUTO and sub == 0:
        sub = SUB_LOITER
    for mode, (m, s, _, _) in TABLE.items():
        if m == main and (s == sub or main != MAIN_AUTO):
            return mode
    return None


def from_custom_mode(value: int) -> Mode | None:
    value = int(value) & 0xFFFFFFFF
    return from_main_sub((value >> 16) & 0xFF, (value >> 24) & 0xFF)
