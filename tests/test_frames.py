"""The one NED ↔ flight-core (z up) conversion, and the WGS84 projection."""

import math

import numpy as np
import pytest

from autopilot.geo import Home
from autopilot.mavlink import frames


def test_position_and_velocity_round_trip():
    assert frames.enu_to_ned(1.0, 2.0, 3.0) == (2.0, 1.0, -3.0)  # north = y, east = x, down = −z
    assert frames.ned_to_enu(*frames.enu_to_ned(1.0, 2.0, 3.0)) == (1.0, 2.0, 3.0)


@pytest.mark.parametrize("psi", [0.0, 0.3, math.pi / 2, -2.5, 3.1])
def test_yaw_round_trip_and_meaning(psi):
    assert frames.yaw_ned_to_enu(frames.yaw_enu_to_ned(psi)) == pytest.approx(psi)
    # Facing east (ψ = 0 in the flight core) is a heading of 90° in NED.
    assert frames.yaw_enu_to_ned(0.0) == pytest.approx(math.pi / 2)


def test_attitude_signs_follow_the_axes():
    # Flight core: positive pitch tilts the thrust to +x (east, when facing east) = nose down.
    roll, pitch, yaw = frames.attitude_to_ned(0.1, 0.2, 0.0)
    assert roll == 0.1 and pitch == -0.2 and yaw == pytest.approx(math.pi / 2)
    assert frames.rates_to_frd(0.1, 0.2, 0.3) == (0.1, -0.2, -0.3)


def test_quaternion_matches_euler():
    roll, pitch, yaw = 0.2, -0.4, 1.0
    w, x, y, z = frames.quaternion_ned(roll, pitch, yaw)
    assert w * w + x * x + y * y + z * z == pytest.approx(1.0)
    # Back to Euler (ZYX).
    r = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    p = math.asin(2 * (w * y - z * x))
    yw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    assert (r, p, yw) == pytest.approx((roll, pitch, yaw))


def test_wgs84_projection_round_trip():
    h = Home(47.397742, 8.545594, 488.0)
    for east, north in [(0, 0), (100.0, -50.0), (-1234.5, 987.6)]:
        lat, lon = h.to_global(east, north)
        assert h.to_local(lat, lon) == pytest.approx((east, north), abs=1e-6)
    lat, lon = h.to_global(0.0, 111.2)  # ≈ 0.001° of latitude north
    assert lat - h.lat == pytest.approx(0.001, rel=2e-3) and lon == pytest.approx(h.lon)


def test_bad_home_is_refused():
    with pytest.raises(ValueError, match="latitude"):
        Home.parse("95,0,0")
    with pytest.raises(ValueError, match="LAT,LON,ALT"):
        Home.parse("1,2")


class _Msg:
    def __init__(self, **kw):
        base = dict(
            coordinate_frame=1,
            type_mask=0,
            x=0.0,
            y=0.0,
            z=0.0,
            vx=0.0,
            vy=0.0,
            vz=0.0,
            afx=0.0,
            afy=0.0,
            afz=0.0,
            yaw=0.0,
            yaw_rate=0.0,
        )
        base.update(kw)
        self.__dict__.update(base)


def test_local_setpoint_conversion_and_mask():
    mask = frames.IGNORE_AX | frames.IGNORE_AY | frames.IGNORE_AZ | frames.IGNORE_YAW_RATE
    sp = frames.setpoint_from_local_ned(_Msg(x=1.0, y=2.0, z=-3.0, vx=0.5, type_mask=mask, yaw=0.0), 1.0, np.zeros(12))
    assert sp.pos == (2.0, 1.0, 3.0) and sp.vel == (0.0, 0.5, 0.0) and sp.acc == (None, None, None)
    assert sp.yaw == pytest.approx(math.pi / 2) and sp.yaw_rate is None


def test_body_frame_velocity_is_rotated_by_heading():
    state = np.zeros(12)
    state[8] = frames.yaw_ned_to_enu(math.pi / 2)  # heading east
    mask = 0b110111000111  # only velocity
    sp = frames.setpoint_from_local_ned(_Msg(coordinate_frame=8, vx=1.0, type_mask=mask), 0.0, state)
    assert sp.vel == pytest.approx((1.0, 0.0, 0.0), abs=1e-12)  # forward = east = +x


@pytest.mark.parametrize("field", ["x", "vy", "afz", "yaw"])
def test_non_finite_unmasked_fields_are_rejected(field):
    with pytest.raises(ValueError, match=field):
        frames.setpoint_from_local_ned(_Msg(**{field: float("nan")}), 0.0, np.zeros(12))


def test_masked_nan_is_fine_and_bad_frame_is_refused():
    sp = frames.setpoint_from_local_ned(_Msg(x=float("nan"), type_mask=frames.IGNORE_X), 0.0, np.zeros(12))
    assert sp.pos[0] == 0.0 and sp.pos[1] is None  # x (north) masked → flight-core y unset
    with pytest.raises(ValueError, match="coordinate_frame"):
        frames.setpoint_from_local_ned(_Msg(coordinate_frame=3), 0.0, np.zeros(12))
