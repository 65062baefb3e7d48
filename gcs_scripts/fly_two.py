"""Two vehicles at once, PX4-style instances: each flies its own trajectory, side by side.

    python -m autopilot --instance 0 --params p0.json &   # system 1, API port 14540
    python -m autopilot --instance 1 --params p1.json &   # system 2, API port 14541
    python -m gcs_scripts.fly_two

Each vehicle is reached on its own API port; the script checks that every message on each
link comes from the expected system and that each flew its own path (no crosstalk).
"""

from __future__ import annotations

import argparse
import threading

from autopilot.trajectories import Helix

from .flights import fly, metrics, warm_up_metrics
from .link import ScriptError, VehicleLink, run_main


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gcs_scripts.fly_two", description=__doc__.split("\n\n")[0])
    ap.add_argument("--url1", default="udpin:127.0.0.1:14540", help="vehicle 1 (default: instance 0's API port)")
    ap.add_argument("--url2", default="udpin:127.0.0.1:14541", help="vehicle 2 (default: instance 1's API port)")
    ap.add_argument("--duration", type=float, default=30.0, help="s of vehicle time to fly (default 30)")
    ap.add_argument("--connect-timeout", type=float, default=15.0)
    args = ap.parse_args(argv)
    links = [VehicleLink(args.url1, args.connect_timeout), VehicleLink(args.url2, args.connect_timeout)]
    if links[0].target == links[1].target:
        raise ScriptError(f"both URLs reach system {links[0].target}: start two instances (--instance 0 and 1)")
    trajs = [
        Helix(radius=2.0, period=12.0, climb=0.0, z0=2.0, center=(0.0, 0.0)),
        Helix(radius=2.0, period=12.0, climb=0.0, z0=3.0, center=(6.0, 0.0)),
    ]
    results: list = [None, None]
    errors: list = []

    def run(i):
        try:
            f = fly(links[i], trajs[i], duration=args.duration, quiet=True)
            results[i] = metrics(f, trajs[i], t_transient=5.0)
            links[i].land()
        except Exception as exc:  # reported below, for both
            errors.append(f"vehicle {links[i].target}: {exc}")

    # Load (or compile) the path-distance kernel now: compiling holds the GIL, and doing it when the
    # first flight ends would stall the other flight's setpoint stream into an offboard loss.
    warm_up_metrics()
    threads = [threading.Thread(target=run, args=(i,)) for i in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for v in links:
        v.close()
    if errors:
        raise ScriptError("; ".join(errors))
    crosstalk = [f"{v.url}: {v.foreign} messages from another system" for v in links if v.foreign]
    if crosstalk:
        raise ScriptError("crosstalk: " + "; ".join(crosstalk))
    for v, tr, r in zip(links, trajs, results, strict=True):
        print(
            f"system {v.target}: helix about ({tr.center[0]:g}, {tr.center[1]:g}) at {tr.z0:g} m: mean distance "
            f"to its path {r['tracking_error']['mean']:.3f} m; no message from another system on {v.url}"
        )
    return 0


if __name__ == "__main__":
    run_main(main)
