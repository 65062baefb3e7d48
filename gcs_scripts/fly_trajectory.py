"""Fly a named trajectory through offboard setpoints, land, and keep a telemetry log.

    python -m gcs_scripts.fly_trajectory --trajectory helix --controller lqi --rate 50

Arms and takes off if needed, flies to the trajectory's start and settles there, streams
SET_POSITION_TARGET_LOCAL_NED (position, velocity, acceleration, yaw, yaw rate) at the
chosen rate of vehicle time, lands, and writes ``LOGDIR/NAME-*.tlog`` and ``.csv``.
"""

from __future__ import annotations

import argparse
import json

from autopilot.trajectories import TRAJECTORIES

from .flights import fly, metrics, trajectory_by_name
from .link import CONTROLLERS, VehicleLink, add_url_argument, run_main


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gcs_scripts.fly_trajectory", description=__doc__.split("\n\n")[0])
    add_url_argument(ap)
    ap.add_argument("--trajectory", default="helix", choices=sorted(TRAJECTORIES))
    ap.add_argument("--controller", choices=sorted(CONTROLLERS), help="set CTL_TYPE first (default: keep)")
    ap.add_argument("--rate", type=float, default=50.0, help="setpoint rate, Hz of vehicle time (default 50)")
    ap.add_argument("--duration", type=float, help="s of the trajectory to fly (default: all of it)")
    ap.add_argument("--log-dir", default="logs", help="where the .tlog and .csv go (default ./logs)")
    ap.add_argument("--no-land", action="store_true", help="hold at the end instead of landing")
    ap.add_argument("--json", metavar="FILE", help="write the flight's metrics as JSON")
    args = ap.parse_args(argv)
    if not 1.0 <= args.rate <= 200.0:
        ap.error("--rate must be within 1..200 Hz")
    traj = trajectory_by_name(args.trajectory)
    v = VehicleLink(args.url, args.connect_timeout, log_dir=args.log_dir, name=args.trajectory)
    try:
        if args.controller:
            v.set_param("CTL_TYPE", CONTROLLERS[args.controller])
        flight = fly(v, traj, duration=args.duration, rate=args.rate)
        m = metrics(flight, traj, t_transient=min(10.0, 0.2 * (args.duration or traj.duration)))
        te = m["tracking_error"]
        print(
            f"{args.trajectory}: mean distance to the path {te['mean']:.3f} m, max {te['max']:.3f} m, "
            f"mean time error {m['time_error']['mean']:.3f} m ({m['samples']} samples)"
        )
        if args.json:
            with open(args.json, "w", encoding="utf-8") as f:
                json.dump(m, f, indent=1)
        if not args.no_land:
            v.land()
        print(f"log: {v.tlog_path} and {v.csv_path}")
    finally:
        v.close()
    return 0


if __name__ == "__main__":
    run_main(main)
