"""The one boundary between the simulated world and the flight stack.

World → flight stack: a **sensor frame**, the samples that reached the flight computer
during one step (layout ``S_*`` below; a ``*_NEW`` slot is 1 in the step a fresh sample
arrived, else 0 and the rest of that sensor's slots hold its last sample).
Flight stack → world: the **rotor command**, four rotor speeds squared Ω_i² (rad²/s²),
held over the step (the paper's input, eq 9).

Nothing else crosses. Frames: body FLU (x forward, y left, z up) and the local inertial
frame of the paper, ENU about the world's origin (x east, y north, z up); MAVLink's NED and
FRD are made from these in one place, :mod:`autopilot.mavlink.frames`.

``S_TRUTH`` is an ideal state sensor (as a motion-capture system would be, with no noise or
delay): what ``EKF_TYPE`` 0, the paper's assumption, flies on. The world's ground truth for
metrics and tests is its own plant state, not this slot.

An external simulator would fill the same frame (PX4's ``HIL_SENSOR``/``HIL_GPS`` carry the
same quantities in FRD/NED, hPa and gauss) and read the same command (``HIL_ACTUATOR_CONTROLS``
normalised by Ω_max, or ArduPilot's JSON PWM); see ``docs/architecture.md``.
"""

from __future__ import annotations

from .layout import Layout

SENSOR_FRAME = Layout("sensor frame")
_s = SENSOR_FRAME

S_TIME = _s("TIME", 1, "s", "world time of the step this frame belongs to")
S_ACC_NEW = _s("ACC_NEW", 1, "", "1: a new accelerometer sample")
S_ACC = _s("ACC", 3, "m/s²", "specific force, body FLU")
S_GYR_NEW = _s("GYR_NEW", 1, "", "1: a new gyroscope sample")
S_GYR = _s("GYR", 3, "rad/s", "angular rate, body FLU")
S_BARO_NEW = _s("BARO_NEW", 1, "", "1: a new barometer sample")
S_BARO_P = _s("BARO_P", 1, "Pa", "static pressure")
S_BARO_TEMP = _s("BARO_TEMP", 1, "K", "air temperature at the sensor")
S_MAG_NEW = _s("MAG_NEW", 1, "", "1: a new magnetometer sample")
S_MAG = _s("MAG", 3, "µT", "magnetic field, body FLU")
S_GPS_NEW = _s("GPS_NEW", 1, "", "1: a new GPS solution")
S_GPS_FIX = _s("GPS_FIX", 1, "", "fix type as GPS_FIX_TYPE: 0/1 none, 3 3D")
S_GPS_POS = _s("GPS_POS", 3, "m", "antenna position, local ENU about the world origin")
S_GPS_VEL = _s("GPS_VEL", 3, "m/s", "velocity, local ENU")
S_GPS_NSATS = _s("GPS_NSATS", 1, "", "satellites used")
S_GPS_HDOP = _s("GPS_HDOP", 1, "", "horizontal dilution of precision")
S_GPS_VDOP = _s("GPS_VDOP", 1, "", "vertical dilution of precision")
S_GPS_EPH = _s("GPS_EPH", 1, "m", "receiver's horizontal accuracy estimate (1 σ)")
S_GPS_EPV = _s("GPS_EPV", 1, "m", "receiver's vertical accuracy estimate (1 σ)")
S_GPS_SACC = _s("GPS_SACC", 1, "m/s", "receiver's speed accuracy estimate (1 σ)")
S_ESC = _s("ESC", 4, "rad/s", "rotor speeds as the ESCs report them")
S_BAT_V = _s("BAT_V", 1, "V", "battery voltage")
S_BAT_A = _s("BAT_A", 1, "A", "battery current")
S_TRUTH = _s("TRUTH", 12, "SI", "ideal state sensor, layout sim_bridge.state (EKF_TYPE 0 only)")
N_SENSOR = _s.size

GPS_FIX_NONE = 1  # GPS_FIX_TYPE_NO_FIX
GPS_FIX_3D = 3
