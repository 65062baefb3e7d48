"""The world's figures: every number of the simulated world beyond the airframe, with its
unit, range, and its value in each world (``paper``: the paper's ideal world, exact;
``typical``: the datasheets of named real parts, ``docs/world.md``).

This is the one table of them: the vehicle's parameter table exposes each as a parameter
of the same name (:mod:`autopilot.params`), the world packs the values into the flat array
its kernels read (:func:`config_array`, slots ``C_*``), and ``docs/parameters.md`` lists them.

Noise densities follow the convention of Kalibr, RotorPy and the Gazebo IMU plugin: a
white noise of density N (unit/√Hz) sampled every Δt has the per-sample standard deviation
N/√Δt, and a bias random walk of density B moves by B·√Δt per sample (standard deviation).
Latencies are rounded to whole simulation steps.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Figure:
    name: str  # the parameter's name (≤ 16 characters)
    unit: str
    min: float
    max: float
    paper: float
    typical: float
    description: str
    kind: str = "float"  # or "int"


WORLDS = ("paper", "typical")

FIGURES: tuple[Figure, ...] = (
    Figure("SIM_SEED", "", 0, 2_000_000_000, 1, 1, "Seed of every random process of the world.", "int"),
    # Motors and ESCs.
    Figure("SIM_MOT_TAU", "s", 0.0, 0.5, 0.0, 0.03, "Rotor speed time constant (first-order lag)."),
    Figure(
        "SIM_ACT_DELAY",
        "s",
        0.0,
        0.1,
        0.0,
        0.002,
        "Delay from rotor command to rotor response (a fraction of a step: exact in the mean).",
    ),
    # IMU (TDK InvenSense ICM-42688-P), at the loop rate.
    Figure("SIM_ACC_NOISE", "m/s²/√Hz", 0.0, 0.1, 0.0, 6.9e-4, "Accelerometer white-noise density."),
    Figure("SIM_ACC_RW", "m/s³/√Hz", 0.0, 0.01, 0.0, 1.0e-4, "Accelerometer bias random walk."),
    Figure("SIM_ACC_B0", "m/s²", 0.0, 1.0, 0.0, 0.05, "Accelerometer turn-on bias (standard deviation per axis)."),
    Figure("SIM_GYR_NOISE", "rad/s/√Hz", 0.0, 0.01, 0.0, 4.9e-5, "Gyroscope white-noise density."),
    Figure("SIM_GYR_RW", "rad/s²/√Hz", 0.0, 0.001, 0.0, 2.0e-5, "Gyroscope bias random walk."),
    Figure("SIM_GYR_B0", "rad/s", 0.0, 0.1, 0.0, 0.002, "Gyroscope turn-on bias (standard deviation per axis)."),
    Figure("SIM_IMU_LATENCY", "s", 0.0, 0.05, 0.0, 0.0, "IMU latency."),
    # Barometer (TE MS5611-01BA03, oversampling 4096).
    Figure("SIM_BARO_RATE", "Hz", 1.0, 200.0, 50.0, 50.0, "Barometer sample rate."),
    Figure("SIM_BARO_NOISE", "Pa", 0.0, 100.0, 0.0, 1.2, "Barometer white noise (standard deviation per sample)."),
    Figure("SIM_BARO_RW", "Pa/√s", 0.0, 10.0, 0.0, 0.1, "Barometer bias random walk."),
    Figure("SIM_BARO_LATENCY", "s", 0.0, 0.2, 0.0, 0.01, "Barometer latency."),
    # Magnetometer (Bosch BMM150, regular preset).
    Figure("SIM_MAG_RATE", "Hz", 1.0, 200.0, 50.0, 50.0, "Magnetometer sample rate."),
    Figure("SIM_MAG_NOISE", "µT", 0.0, 50.0, 0.0, 0.6, "Magnetometer white noise (per sample and axis)."),
    Figure("SIM_MAG_RW", "µT/√s", 0.0, 10.0, 0.0, 0.005, "Magnetometer bias random walk."),
    Figure("SIM_MAG_LATENCY", "s", 0.0, 0.2, 0.0, 0.005, "Magnetometer latency."),
    # GPS (u-blox NEO-M8N).
    Figure("SIM_GPS_RATE", "Hz", 1.0, 20.0, 10.0, 10.0, "GPS solution rate."),
    Figure("SIM_GPS_LATENCY", "s", 0.0, 0.5, 0.0, 0.12, "GPS latency (solution time to arrival)."),
    Figure("SIM_GPS_P_NOISE", "m", 0.0, 50.0, 0.0, 0.5, "GPS horizontal position white noise (per axis)."),
    Figure("SIM_GPS_Z_NOISE", "m", 0.0, 50.0, 0.0, 0.8, "GPS vertical position white noise."),
    Figure("SIM_GPS_V_NOISE", "m/s", 0.0, 10.0, 0.0, 0.05, "GPS velocity white noise (per axis)."),
    Figure("SIM_GPS_RW", "m/√s", 0.0, 5.0, 0.0, 0.163, "GPS position error random walk (per axis)."),
    Figure("SIM_GPS_RW_TAU", "s", 0.0, 1e4, 0.0, 300.0, "Pull-back time of the GPS error walk (0: pure walk)."),
    Figure("SIM_GPS_NSATS", "", 0, 50, 20, 12, "Satellites the receiver reports.", "int"),
    Figure("SIM_GPS_HDOP", "", 0.5, 50.0, 0.5, 0.9, "Horizontal dilution of precision the receiver reports."),
    Figure("SIM_GPS_VDOP", "", 0.5, 50.0, 0.5, 1.4, "Vertical dilution of precision the receiver reports."),
    # Air.
    Figure("SIM_WIND_SPD", "m/s", 0.0, 30.0, 0.0, 0.0, "Mean wind speed (acts through the drag figures)."),
    Figure("SIM_WIND_DIR", "deg", 0.0, 360.0, 0.0, 0.0, "Direction the mean wind blows from (0 north, 90 east)."),
    Figure("SIM_WIND_TURB", "m/s", 0.0, 30.0, 0.0, 0.0, "Dryden turbulence: wind speed at 20 ft, W20 (0 = none)."),
    Figure("SIM_DRAG_CDA", "m²", 0.0, 1.0, 0.0, 0.012, "Bluff-body drag coefficient × area (quadratic drag)."),
    Figure("SIM_DRAG_LIN", "N s/m", 0.0, 10.0, 0.0, 0.2, "Rotor drag against the air in the rotor plane (linear)."),
)

BY_NAME = {f.name: f for f in FIGURES}
