"""One contract for every trajectory and every disturbance."""

import numpy as np
import pytest

from autopilot.metrics import path_distance
from autopilot.trajectories import TRAJECTORIES, Polyline, make_trajectory
from sim_bridge.wind import ConstantForce, NoWind

NAMES = list(TRAJECTORIES)


@pytest.mark.parametrize("name", NAMES)
def test_contract_shapes(name):
    tr = make_trajectory(name)
    assert tr.duration > 0
    assert tr.sample(0.5).shape == (11,)
    rows = tr.sample(np.linspace(0, tr.duration, 7))
    assert rows.shape == (7, 11) and np.all(np.isfinite(rows))
    path = tr.path(0.05)
    assert path.ndim == 2 and path.shape[1] == 3


@pytest.mark.parametrize("name", NAMES)
def test_contract_derivatives_are_consistent(name):
    tr = make_trajectory(name)
    dt = 1e-4
    t = np.linspace(0.3, tr.duration - 0.3, 400)
    r, r1 = tr.sample(t), tr.sample(t + dt)
    smooth = np.ones(len(t), bool)
    for tc in tr.corners:  # velocity is discontinuous at a polyline's corners
        smooth &= np.abs(t - tc) > 2 * dt
    assert np.allclose(((r1[:, 0:3] - r[:, 0:3]) / dt)[smooth], r[smooth, 3:6], atol=1e-3)
    assert np.allclose(((r1[:, 3:6] - r[:, 3:6]) / dt)[smooth], r[smooth, 6:9], atol=1e-2)
    dyaw = np.angle(np.exp(1j * (r1[:, 9] - r[:, 9]))) / dt
    assert np.allclose(dyaw[smooth], r[smooth, 10], atol=1e-3)
    assert np.all((r[:, 9] > -np.pi) & (r[:, 9] <= np.pi))


@pytest.mark.parametrize("name", NAMES)
def test_contract_reference_lies_on_its_path(name):
    tr = make_trajectory(name)
    pos = tr.sample(np.linspace(0, tr.duration + 2.0, 500))[:, 0:3]
    assert path_distance(pos, tr.path(0.01)).max() < 2e-3


@pytest.mark.parametrize("name", NAMES)
def test_contract_holds_after_its_end(name):
    tr = make_trajectory(name)
    end, later = tr.sample(tr.duration), tr.sample(tr.duration + 5.0)
    assert np.allclose(later[0:3], end[0:3]) and np.allclose(later[3:9], 0.0)


def test_helix_starts_at_rest_and_reaches_its_speed():
    tr = make_trajectory("helix")
    assert np.allclose(tr.sample(0.0)[3:6], 0.0)
    v = tr.sample(20.0)[3:6]
    assert np.linalg.norm(v[:2]) == pytest.approx(tr.radius * tr.omega)
    assert v[2] == pytest.approx(tr.climb)


def test_letters_have_sharp_corners_and_constant_speed():
    tr = make_trajectory("letters")
    assert len(tr.corners) >= 10
    t = np.linspace(0.1, tr.duration - 0.1, 300)
    speeds = np.linalg.norm(tr.sample(t)[:, 3:6], axis=1)
    assert np.allclose(speeds, tr.speed)


def test_bad_trajectory_input():
    with pytest.raises(ValueError, match="unknown trajectory 'spiral'"):
        make_trajectory("spiral")
    with pytest.raises(ValueError, match="radius"):
        make_trajectory("helix", radius=-1)
    with pytest.raises(ValueError, match="coincide"):
        Polyline([[0, 0, 1], [0, 0, 1], [1, 0, 1]])


@pytest.mark.parametrize("dist", [NoWind(), ConstantForce([2.5, -2.5, 0.0], 15.0, 45.0)])
def test_disturbance_contract(dist):
    ts = np.array([0.0, 15.0, 30.0, 44.999, 45.0, 60.0])
    f = dist.forces(ts)
    assert f.shape == (6, 3) and np.all(np.isfinite(f))
    assert np.allclose(dist.force(30.0), f[2])
    assert isinstance(dist.describe(), dict)


def test_constant_force_window():
    f = ConstantForce([2.5, -2.5, 0.0], 15.0, 45.0).forces(np.array([14.99, 15.0, 44.99, 45.0]))
    assert np.allclose(f[[0, 3]], 0.0) and np.allclose(f[[1, 2]], [2.5, -2.5, 0.0])
    with pytest.raises(ValueError, match="vector"):
        ConstantForce([np.nan, 0, 0])
