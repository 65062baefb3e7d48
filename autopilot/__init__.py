"""quadsim: a simulated quadrotor autopilot (PD / LQR / LQI) speaking MAVLink 2."""

__version__ = "0.2.0"
