"""PX4's flight-mode encoding (custom_mode = sub << 24 | main << 16) and the standard modes.

See PX4 ``src/modules/commander/px4_custom_mode.h``; MAV_AUTOPILOT_PX4 makes QGroundControl
and MAVSDK show and command these. Standard modes (MAV_STANDARD_MODE, the standard-modes
protocol) as PX4 maps them for a multicopter: Position ↔ POSITION_HOLD, Altitude ↔
ALTITUDE_HOLD, Return ↔ SAFE_RECOVERY, Mission, Land, Takeoff; Hold, Offboard and
Stabilized are not standard modes (QGroundControl renames a mode by its standard mode, so
tagging Hold as POSITION_HOLD would show two "Position" entries).
"""

from __future__ import annotations

from ..commander import Mode
from .dialect import mavlink as M

MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_OFFBOARD, MAIN_STABILIZED = 2, 3, 4, 6, 7
SUB_TAKEOFF, SUB_LOITER, SUB_MISSION, SUB_RTL, SUB_LAND, SUB_FOLLOW_TARGET = 2, 3, 4, 5, 6, 8
SUB_POSCTL_ORBIT = 1  # PX4_CUSTOM_SUB_MODE_POSCTL_ORBIT: Orbit is a sub-mode of Position

# mode → (main, sub, name, MAV_STANDARD_MODE)
TABLE = {
    Mode.POSCTL: (MAIN_POSCTL, 0, "Position", M.MAV_STANDARD_MODE_POSITION_HOLD),
    Mode.ALTCTL: (MAIN_ALTCTL, 0, "Altitude", M.MAV_STANDARD_MODE_ALTITUDE_HOLD),
    Mode.STABILIZED: (MAIN_STABILIZED, 0, "Stabilized", M.MAV_STANDARD_MODE_NON_STANDARD),
    Mode.LOITER: (MAIN_AUTO, SUB_LOITER, "Hold", M.MAV_STANDARD_MODE_NON_STANDARD),
    Mode.OFFBOARD: (MAIN_OFFBOARD, 0, "Offboard", M.MAV_STANDARD_MODE_NON_STANDARD),
    Mode.TAKEOFF: (MAIN_AUTO, SUB_TAKEOFF, "Takeoff", M.MAV_STANDARD_MODE_TAKEOFF),
    Mode.MISSION: (MAIN_AUTO, SUB_MISSION, "Mission", M.MAV_STANDARD_MODE_MISSION),
    Mode.RTL: (MAIN_AUTO, SUB_RTL, "Return", M.MAV_STANDARD_MODE_SAFE_RECOVERY),
    Mode.LAND: (MAIN_AUTO, SUB_LAND, "Land", M.MAV_STANDARD_MODE_LAND),
    Mode.ORBIT: (MAIN_POSCTL, SUB_POSCTL_ORBIT, "Orbit", M.MAV_STANDARD_MODE_ORBIT),
    Mode.FOLLOW: (MAIN_AUTO, SUB_FOLLOW_TARGET, "Follow Me", M.MAV_STANDARD_MODE_NON_STANDARD),
}
# Listed in AVAILABLE_MODES but not offered in a mode menu: Orbit is entered by MAV_CMD_DO_ORBIT.
NOT_USER_SELECTABLE = {Mode.ORBIT}
ORDER = [
    Mode.POSCTL,
    Mode.ALTCTL,
    Mode.STABILIZED,
    Mode.LOITER,
    Mode.OFFBOARD,
    Mode.TAKEOFF,
    Mode.MISSION,
    Mode.RTL,
    Mode.LAND,
    Mode.ORBIT,
    Mode.FOLLOW,
]
STANDARD_TO_MODE = {std: mode for mode, (_, _, _, std) in TABLE.items() if std != M.MAV_STANDARD_MODE_NON_STANDARD}


def custom_mode(mode: Mode) -> int:
    main, sub, _, _ = TABLE[mode]
    return (sub << 24) | (main << 16)


def from_main_sub(main: int, sub: int) -> Mode | None:
    """The mode for PX4 (main, sub); sub 0 of AUTO means LOITER in PX4's commander, and a
    main mode without sub-modes ignores the sub."""
    if main == MAIN_AUTO and sub == 0:
        sub = SUB_LOITER
    if main == MAIN_POSCTL and sub not in (0, SUB_POSCTL_ORBIT):
        sub = 0
    subs = {s for m, s, _, _ in TABLE.values() if m == main}
    for mode, (m, s, _, _) in TABLE.items():
        if m == main and (s == sub or len(subs) == 1):
            return mode
    return None


def from_custom_mode(value: int) -> Mode | None:
    value = int(value) & 0xFFFFFFFF
    return from_main_sub((value >> 16) & 0xFF, (value >> 24) & 0xFF)
