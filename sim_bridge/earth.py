"""The world's constants the sensors read: the standard atmosphere (ISA, troposphere)
and the Earth's magnetic field at home, held constant over the flight area."""

from __future__ import annotations

from .jit import jit

P0 = 101325.0  # Pa at sea level
T0 = 288.15  # K at sea level
LAPSE = 0.0065  # K/m
G0, R_AIR = 9.80665, 287.05287  # m/s², J/(kg K)
# North, east, down, gauss: about Zürich (the default home), 48 µT, inclination 63°, declination 3° E.
MAG_FIELD_NED = (0.2177, 0.0114, 0.4283)


@jit
def temperature(alt_amsl: float) -> float:
    """Air temperature (K) at ``alt_amsl`` m."""
    return T0 - LAPSE * alt_amsl


@jit
def pressure(alt_amsl: float) -> float:
    """Static pressure (Pa) at ``alt_amsl`` m (valid below 11 km)."""
    return P0 * (temperature(alt_amsl) / T0) ** (G0 / (R_AIR * LAPSE))


def mag_field_enu_ut() -> tuple[float, float, float]:
    """The field at home in the local ENU frame, µT."""
    n, e, d = MAG_FIELD_NED
    return e * 100.0, n * 100.0, -d * 100.0


@jit
def air_density(alt_amsl: float) -> float:
    """Air density (kg/m³) at ``alt_amsl`` m, ISA."""
    return pressure(alt_amsl) / (R_AIR * temperature(alt_amsl))
