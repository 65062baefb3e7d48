"""Local tangent plane ↔ WGS84 about a home point (azimuthal equidistant, as PX4's
MapProjection). Local coordinates here are the flight core's: x east, y north, z up (m)."""

from __future__ import annotations

import math

EARTH_RADIUS = 6371000.0  # m (PX4's CONSTANTS_RADIUS_OF_EARTH)


def _check(lat, lon, alt):
    if not (
        math.isfinite(lat)
        and math.isfinite(lon)
        and -90 <= lat <= 90
        and -180 <= lon <= 180
        and math.isfinite(alt)
        and abs(alt) < 1e5
    ):
        raise ValueError(
            f"home {lat!r},{lon!r},{alt!r}: need latitude in [-90, 90], longitude in [-180, 180], a finite altitude"
        )


class Home:
    """The local frame's origin (fixed at start) and the home point (movable, DO_SET_HOME).

    Degrees and m AMSL. The origin is where local (0, 0, 0) is; the home point is where the
    vehicle returns to and what relative altitudes are measured from.
    """

    def __init__(self, lat: float = 47.397742, lon: float = 8.545594, alt: float = 488.0) -> None:
        _check(lat, lon, alt)
        self.origin_lat, self.origin_lon, self.origin_alt = float(lat), float(lon), float(alt)
        self.lat, self.lon, self.alt = self.origin_lat, self.origin_lon, self.origin_alt
        self._lat_r = math.radians(self.origin_lat)
        self._lon_r = math.radians(self.origin_lon)
        self._sin_lat = math.sin(self._lat_r)
        self._cos_lat = math.cos(self._lat_r)

    def set_home(self, lat: float, lon: float, alt: float) -> None:
        _check(lat, lon, alt)
        self.lat, self.lon, self.alt = float(lat), float(lon), float(alt)

    def home_local(self) -> tuple[float, float, float]:
        """The home point in the local frame (x east, y north, z up), m."""
        x, y = self.to_local(self.lat, self.lon)
        return x, y, self.alt - self.origin_alt

    def amsl_to_local_z(self, alt: float) -> float:
        return alt - self.origin_alt

    def rel_to_local_z(self, rel: float) -> float:
        return rel + self.alt - self.origin_alt

    def local_z_to_amsl(self, z: float) -> float:
        return z + self.origin_alt

    def to_local(self, lat: float, lon: float) -> tuple[float, float]:
        """(east, north) in m of a WGS84 point."""
        lat_r, lon_r = math.radians(lat), math.radians(lon)
        sin_lat, cos_lat = math.sin(lat_r), math.cos(lat_r)
        cos_d_lon = math.cos(lon_r - self._lon_r)
        arg = min(1.0, max(-1.0, self._sin_lat * sin_lat + self._cos_lat * cos_lat * cos_d_lon))
        c = math.acos(arg)
        k = 1.0 if abs(c) < 1e-12 else c / math.sin(c)
        north = k * (self._cos_lat * sin_lat - self._sin_lat * cos_lat * cos_d_lon) * EARTH_RADIUS
        east = k * cos_lat * math.sin(lon_r - self._lon_r) * EARTH_RADIUS
        return east, north

    def to_global(self, east: float, north: float) -> tuple[float, float]:
        """(lat, lon) in degrees of a local point."""
        x_rad, y_rad = north / EARTH_RADIUS, east / EARTH_RADIUS
        c = math.hypot(x_rad, y_rad)
        if c < 1e-15:
            return self.lat, self.lon
        sin_c, cos_c = math.sin(c), math.cos(c)
        lat_r = math.asin(cos_c * self._sin_lat + (x_rad * sin_c * self._cos_lat) / c)
        lon_r = self._lon_r + math.atan2(y_rad * sin_c, c * self._cos_lat * cos_c - x_rad * self._sin_lat * sin_c)
        return math.degrees(lat_r), math.degrees(lon_r)

    @classmethod
    def parse(cls, text: str) -> Home:
        """From 'LAT,LON,ALT' (degrees, degrees, m AMSL)."""
        parts = text.split(",")
        if len(parts) != 3:
            raise ValueError(f"--home {text!r}: expected LAT,LON,ALT")
        try:
            lat, lon, alt = (float(p) for p in parts)
        except ValueError:
            raise ValueError(f"--home {text!r}: LAT,LON,ALT must be numbers") from None
        return cls(lat, lon, alt)


# The Earth's field the flight stack expects near the default home (Zürich), as PX4 looks it up
# in its world magnetic model tables: north, east, down in µT (48 µT, inclination 63°,
# declination 3° E). The simulated world has its own field (sim_bridge.earth); the flight stack
# never reads it.
EXPECTED_FIELD_NED_UT = (21.77, 1.14, 42.83)
