"""The paper's three scenarios (§IV), with the choices the paper leaves open written down.

* ``helix`` (scenario 1): climbing helix, radius 3 m, 10 s per turn (1.88 m/s), climb
  0.1 m/s from 1 m, yaw along the direction of travel, 5 s smooth start, 60 s. The paper
  gives no numbers; these were chosen before any run as a moderate 3-D path (0.12 g of
  centripetal acceleration) and not tuned afterwards. ``docs/`` shows how the errors
  scale with the helix's speed.
* ``wind`` (scenario 2): the same helix with a constant 2.5 N in +X and −Y (paper frame)
  for 15 s ≤ t < 45 s.
* ``letters`` (scenario 3): the letters "MAV" (2 m tall) flown as one planar polyline
  at 2 m altitude and a constant 1 m/s, with 12 sharp corners; 3 s of hold at its end.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from sim_bridge.wind import ConstantForce, Disturbance, NoWind

from .trajectories import Helix, Trajectory, letters_mav

WIND_FORCE = (2.5, -2.5, 0.0)  # N, paper frame (+X, −Y)
WIND_WINDOW = (15.0, 45.0)  # s


@dataclass
class Scenario:
    name: str
    title: str
    trajectory: Trajectory
    disturbance: Disturbance = field(default_factory=NoWind)
    duration: float = 60.0
    t_transient: float = 10.0  # s, start of the "post-transient" averages
    wind_window: tuple | None = None

    def describe(self) -> dict:
        return {
            "name": self.name,
            "title": self.title,
            "trajectory": self.trajectory.describe(),
            "disturbance": self.disturbance.describe(),
            "duration_s": self.duration,
            "t_transient_s": self.t_transient,
        }


def _helix() -> Scenario:
    return Scenario("helix", "Scenario 1: helix, no disturbance", Helix())


def _wind() -> Scenario:
    return Scenario(
        "wind",
        "Scenario 2: helix, 2.5 N in +X and −Y for 15–45 s",
        Helix(),
        disturbance=ConstantForce(WIND_FORCE, *WIND_WINDOW),
        wind_window=WIND_WINDOW,
    )


def _letters() -> Scenario:
    traj = letters_mav()
    return Scenario(
        "letters", 'Scenario 3: letters "MAV" at 1 m/s', traj, duration=round(traj.duration + 3.0, 3), t_transient=2.0
    )


SCENARIOS = {"helix": _helix, "wind": _wind, "letters": _letters}


def make_scenario(name: str) -> Scenario:
    key = str(name).lower()
    if key not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}: choose one of {', '.join(SCENARIOS)}")
    return SCENARIOS[key]()
