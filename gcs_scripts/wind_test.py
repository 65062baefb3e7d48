"""Fly a trajectory while SIM_WIND_N/E/D follow a schedule; report the offset and recovery.

    python -m gcs_scripts.wind_test --controller pd      # the paper's 2.5 N in +X and −Y, 15–45 s

The default schedule is the paper's scenario 2: a force of 2.5 N in +X (east) and −Y
(south), i.e. SIM_WIND_N = −2.5, SIM_WIND_E = +2.5, from 15 s to 45 s of the flight.
``--schedule "T:N,E,D;T:N,E,D"`` gives any other (times in s of the flight, forces in N, NED).
"""

from __future__ import annotations

import argparse
import json

from autopilot.trajectories import TRAJECTORIES

from .flights import fly, metrics, trajectory_by_name
from .link import CONTROLLERS, ScriptError, VehicleLink, add_url_argument, run_main


def parse_schedule(text: str) -> list[tuple[float, tuple[float, float, float]]]:
    out = []
    for part in filter(None, (p.strip() for p in text.split(";"))):
        try:
            t, forces = part.split(":")
            n, e, d = (float(f) for f in forces.split(","))
            out.append((float(t), (n, e, d)))
        except ValueError:
            raise ScriptError(f"--schedule entry {part!r}: expected T:N,E,D (seconds: newtons)") from None
    return sorted(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gcs_scripts.wind_test", description=__doc__.split("\n\n")[0])
    add_url_argument(ap)
    ap.add_argument("--trajectory", default="helix", choices=sorted(TRAJECTORIES))
    ap.add_argument("--controller", choices=sorted(CONTROLLERS), help="set CTL_TYPE first (default: keep)")
    ap.add_argument("--schedule", help='wind schedule "T:N,E,D;..." (default: the paper\'s, 15–45 s)')
    ap.add_argument("--duration", type=float, help="s to fly (default: the trajectory's duration)")
    ap.add_argument("--rate", type=float, default=50.0, help="setpoint rate, Hz of vehicle time")
    ap.add_argument("--log-dir", default="logs")
    ap.add_argument("--json", metavar="FILE", help="write the metrics as JSON")
    ap.add_argument("--no-land", action="store_true")
    args = ap.parse_args(argv)
    schedule = parse_schedule(args.schedule) if args.schedule else [(15.0, (-2.5, 2.5, 0.0)), (45.0, (0.0, 0.0, 0.0))]
    traj = trajectory_by_name(args.trajectory)
    on = next((t for t, f in schedule if any(f)), None)
    off = next((t for t, f in schedule if on is not None and t > on and not any(f)), None)
    v = VehicleLink(args.url, args.connect_timeout, log_dir=args.log_dir, name=f"wind-{args.trajectory}")
    try:
        v.set_wind(0.0, 0.0, 0.0)
        if args.controller:
            v.set_param("CTL_TYPE", CONTROLLERS[args.controller])
        events = [(t, (lambda f=f: v.set_wind(*f, wait=False))) for t, f in schedule]
        flight = fly(v, traj, duration=args.duration, rate=args.rate, events=events)
        v.confirm_pending()
        v.set_wind(0.0, 0.0, 0.0)
        window = (on, off if off is not None else flight["t"][-1]) if on is not None else None
        m = metrics(flight, traj, t_transient=10.0, wind_window=window)
        print(f"mean distance to the path {m['tracking_error']['mean']:.3f} m")
        if "wind" in m:
            w = m["wind"]
            rec = f"{w['recovery_s']:.1f} s after the onset" if w["recovery_s"] is not None else "never"
            print(
                f"wind {window[0]:g}–{window[1]:g} s: peak {w['peak_tracking_error']:.3f} m, "
                f"mean over its last 10 s {w['last10s_mean_tracking_error']:.3f} m, back within 0.1 m: {rec}"
            )
        if args.json:
            with open(args.json, "w", encoding="utf-8") as f:
                json.dump(m, f, indent=1)
        if not args.no_land:
            v.land()
    finally:
        v.close()
    return 0


if __name__ == "__main__":
    run_main(main)
