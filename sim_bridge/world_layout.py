"""Layouts of the world's two flat arrays: its configuration (``C_*``: the figures of
:mod:`sim_bridge.figures` plus what the world derives from home) and its state (``W_*``:
rotors, sensor errors, queues of samples in flight, turbulence, injected failures).

The plant's own state stays the 12-element array of :mod:`sim_bridge.state`.
"""

from __future__ import annotations

from .figures import FIGURES
from .layout import Layout
from .plant import N_WORK

# ---- configuration ------------------------------------------------------------------------
CONFIG = Layout("world config")
_c = CONFIG
C_SEED = _c("SIM_SEED")
C_MOT_TAU = _c("SIM_MOT_TAU", unit="s")
C_ACT_DELAY = _c("SIM_ACT_DELAY", unit="s")
C_ACC_NOISE = _c("SIM_ACC_NOISE")
C_ACC_RW = _c("SIM_ACC_RW")
C_ACC_B0 = _c("SIM_ACC_B0")
C_GYR_NOISE = _c("SIM_GYR_NOISE")
C_GYR_RW = _c("SIM_GYR_RW")
C_GYR_B0 = _c("SIM_GYR_B0")
C_IMU_LATENCY = _c("SIM_IMU_LATENCY")
C_BARO_RATE = _c("SIM_BARO_RATE")
C_BARO_NOISE = _c("SIM_BARO_NOISE")
C_BARO_RW = _c("SIM_BARO_RW")
C_BARO_LATENCY = _c("SIM_BARO_LATENCY")
C_MAG_RATE = _c("SIM_MAG_RATE")
C_MAG_NOISE = _c("SIM_MAG_NOISE")
C_MAG_RW = _c("SIM_MAG_RW")
C_MAG_LATENCY = _c("SIM_MAG_LATENCY")
C_GPS_RATE = _c("SIM_GPS_RATE")
C_GPS_LATENCY = _c("SIM_GPS_LATENCY")
C_GPS_P_NOISE = _c("SIM_GPS_P_NOISE")
C_GPS_Z_NOISE = _c("SIM_GPS_Z_NOISE")
C_GPS_V_NOISE = _c("SIM_GPS_V_NOISE")
C_GPS_RW = _c("SIM_GPS_RW")
C_GPS_RW_TAU = _c("SIM_GPS_RW_TAU")
C_GPS_NSATS = _c("SIM_GPS_NSATS")
C_GPS_HDOP = _c("SIM_GPS_HDOP")
C_GPS_VDOP = _c("SIM_GPS_VDOP")
C_WIND_SPD = _c("SIM_WIND_SPD")
C_WIND_DIR = _c("SIM_WIND_DIR")
C_WIND_TURB = _c("SIM_WIND_TURB")
C_DRAG_CDA = _c("SIM_DRAG_CDA")
C_DRAG_LIN = _c("SIM_DRAG_LIN")
N_FIGURE_SLOTS = _c.size
# Derived, not figures.
C_ORIGIN_ALT = _c("origin_alt", unit="m", doc="altitude AMSL of the local origin (z = 0)")
C_MAG_FIELD = _c("mag_field", 3, "µT", "Earth's field at home, local ENU")
N_CONFIG = _c.size

assert [s.name for s in CONFIG.slots[:N_FIGURE_SLOTS]] == [f.name for f in FIGURES], "one slot per figure, in order"

# ---- state ------------------------------------------------------------------------------
# Capacities of the queues of samples in flight (latency): enough for the largest latency
# each figure allows at its highest rate, plus a failure's extra delay.
Q_IMU, Q_BARO, Q_MAG, Q_GPS = 64, 96, 96, 32
IMU_PAYLOAD, BARO_PAYLOAD, MAG_PAYLOAD, GPS_PAYLOAD = 8, 2, 3, 13  # IMU: accel, gyro, two 'delivered' flags
MAX_DELAY_STEPS = 32  # SIM_ACT_DELAY ≤ 0.1 s at 5 ms, with room for smaller steps

STATE = Layout("world state")
_w = STATE
W_T = _w("time", 1, "s", "world time")
W_SENSE = _w("sense", 1, "", "1: make the IMU, barometer, magnetometer and GPS samples (else only the ideal state)")
W_OMEGA = _w("omega", 4, "rad/s", "rotor speeds")
W_CMD = _w("cmd", 4, "rad²/s²", "rotor command as it reaches the rotors (after SIM_ACT_DELAY)")
W_OMSQ = _w("omega_sq", 4, "rad²/s²", "rotor speeds squared applied over the last step")
W_FORCE = _w("force", 3, "N", "external force (disturbance + drag) applied over the last step, ENU")
W_CMDQ = _w("cmd_queue", 4 * MAX_DELAY_STEPS, "rad²/s²", "rotor commands in flight (SIM_ACT_DELAY)")
W_CMDQ_HEAD = _w("cmd_queue_head")
W_ACC_BIAS = _w("acc_bias", 3, "m/s²", "accelerometer bias, body")
W_GYR_BIAS = _w("gyr_bias", 3, "rad/s", "gyroscope bias, body")
W_BARO_BIAS = _w("baro_bias", 1, "Pa", "barometer bias")
W_MAG_BIAS = _w("mag_bias", 3, "µT", "magnetometer bias, body")
W_GPS_ERR = _w("gps_err", 3, "m", "GPS position error walk, ENU")
W_BARO_NEXT = _w("baro_next", 1, "s", "time of the next barometer sample")
W_MAG_NEXT = _w("mag_next", 1, "s", "time of the next magnetometer sample")
W_GPS_NEXT = _w("gps_next", 1, "s", "time of the next GPS solution")
W_TURB = _w("turb", 5, "", "Dryden filter states: u, v (2), w (2)")
W_GUST = _w("gust", 3, "m/s", "turbulence velocity, ENU")
W_AIRSPEED = _w("airspeed", 3, "m/s", "air-relative velocity of the vehicle, ENU")
W_WORK = _w("work", N_WORK, "", "scratch of the plant's RK4 step; then what ground contact removed")
# Injected failures (FAILURE_TYPE per unit; motor: per rotor).
W_FAIL_GYRO = _w("fail_gyro")
W_FAIL_ACC = _w("fail_accel")
W_FAIL_MAG = _w("fail_mag")
W_FAIL_BARO = _w("fail_baro")
W_FAIL_GPS = _w("fail_gps")
W_FAIL_MOTOR = _w("fail_motor", 4)
W_STUCK_OMEGA = _w("stuck_omega", 4, "rad/s", "speed a stuck rotor holds")
W_SLOW_COUNT = _w("slow_count", 5, "", "samples skipped by a slow sensor: accel, mag, baro, GPS, gyro")
# Queues: head (next to deliver), count, then entries [deliver time, payload...].
W_QIMU = _w("q_imu", 2 + Q_IMU * (1 + IMU_PAYLOAD))
W_QBARO = _w("q_baro", 2 + Q_BARO * (1 + BARO_PAYLOAD))
W_QMAG = _w("q_mag", 2 + Q_MAG * (1 + MAG_PAYLOAD))
W_QGPS = _w("q_gps", 2 + Q_GPS * (1 + GPS_PAYLOAD))
N_WSTATE = _w.size

# Random streams (one per process: adding or skipping one never changes another).
R_ACC, R_GYR, R_BARO, R_MAG, R_GPS, R_TURB, R_FAIL, R_INIT = range(8)
N_STREAMS = 8
