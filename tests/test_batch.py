"""The batch path flies exactly what the single-vehicle path flies."""

import numpy as np

from autopilot.batch import simulate_batch
from autopilot.controllers import make_controller
from autopilot.simulation import initial_state, simulate
from autopilot.trajectories import Helix
from sim_bridge.vehicle import VehicleParams
from sim_bridge.wind import ConstantForce


def test_batch_equals_single_path():
    traj = Helix(duration=20.0)
    specs = [
        ("pd", VehicleParams(), (0.0, 0.0, 0.0)),
        ("lqr", VehicleParams(mass=0.7), (1.5, -1.0, 0.0)),
        ("lqi", VehicleParams(ixx=0.008), (2.5, -2.5, 0.0)),
        ("lqi", VehicleParams(), (-1.0, 2.0, 0.5)),
    ]
    x0 = initial_state(traj)
    x0s = np.array([x0 + [0.2 * i, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0] for i in range(len(specs))])
    ctls = [make_controller(name, veh) for name, veh, _ in specs]
    winds = np.array([w for _, _, w in specs])
    windows = np.tile([5.0, 15.0], (len(specs), 1))
    t, pos, status, done = simulate_batch(traj, ctls, [v for _, v, _ in specs], x0s, 20.0, winds=winds, windows=windows)
    assert np.all(status == 0) and np.all(done == 4000)
    for i, (name, veh, w) in enumerate(specs):
        single = simulate(traj, make_controller(name, veh), veh, ConstantForce(w, 5.0, 15.0), duration=20.0, x0=x0s[i])
        assert np.max(np.abs(single.x[:, 0:3] - pos[i])) < 1e-9


def test_batch_records_a_divergence_and_goes_on():
    traj = Helix(duration=10.0)
    bad = make_controller("pd", kp_att=40.0, kd_att=1e-4)
    good = make_controller("lqr")
    x0 = initial_state(traj)
    t, pos, status, done = simulate_batch(traj, [bad, good], [VehicleParams()] * 2, np.array([x0, x0]), 10.0, stride=4)
    assert status[0] != 0 and done[0] < 2000
    assert status[1] == 0 and np.all(np.isfinite(pos[1]))
