"""Offboard in-process: a 50 Hz setpoint stream tracks like one at the loop's 200 Hz;
global setpoints convert through the one frame module."""

import math

import numpy as np
import pytest

from autopilot.commander import Mode
from autopilot.geo import Home
from autopilot.mavlink import frames
from autopilot.params import ParamStore
from autopilot.setpoints import Setpoint
from autopilot.trajectories import Helix
from autopilot.vehicle import Vehicle


def track(rate_hz: float) -> float:
    v = Vehicle(ParamStore(None))
    c = v.commander
    c.arm()
    c.takeoff(3.0)
    for _ in range(int(6 / v.core.dt)):
        v.step()
    helix = Helix(radius=3.0, period=10.0, climb=0.05, z0=3.0, duration=40.0)
    t0, nxt, errs = v.core.t, 0.0, []
    while v.core.t - t0 < 40.0:
        tr = v.core.t - t0
        if tr >= nxt - 1e-9:
            r = helix.sample(tr)
            c.offboard_setpoint(Setpoint(v.core.t, tuple(r[0:3]), tuple(r[3:6]), tuple(r[6:9]), r[9], r[10]))
            if c.mode is not Mode.OFFBOARD:
                assert c.set_mode(Mode.OFFBOARD)[0]
            nxt += 1.0 / rate_hz
        v.step()
        if tr > 10.0:
            errs.append(np.linalg.norm(v.core.truth[0:3] - helix.sample(v.core.t - t0)[0:3]))
    return float(np.mean(errs))


def test_a_50hz_stream_tracks_like_the_200hz_loop():
    e200, e50, e10 = track(200.0), track(50.0), track(10.0)
    assert e50 == pytest.approx(e200, rel=0.05, abs=0.002)
    assert e10 == pytest.approx(e200, rel=0.15, abs=0.005)  # even 10 Hz, thanks to the extrapolation


class _G:
    def __init__(self, **kw):
        base = dict(
            coordinate_frame=6,
            type_mask=0b110111111000,
            lat_int=473978320,
            lon_int=85455940,
            alt=5.0,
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


def test_global_setpoint_conversion():
    home = Home()
    sp = frames.setpoint_from_global_int(_G(), 0.0, home)
    assert sp.pos[0] == pytest.approx(0.0, abs=1e-6) and sp.pos[1] == pytest.approx(10.0, abs=0.01)
    assert sp.pos[2] == pytest.approx(5.0)  # relative altitude frame
    sp = frames.setpoint_from_global_int(_G(coordinate_frame=5, alt=500.0), 0.0, home)
    assert sp.pos[2] == pytest.approx(12.0)  # AMSL − 488 m
    with pytest.raises(ValueError, match="lat_int"):
        frames.setpoint_from_global_int(_G(lat_int=999999999), 0.0, home)
    with pytest.raises(ValueError, match="alt"):
        frames.setpoint_from_global_int(_G(alt=math.inf), 0.0, home)
