"""The paper's study over MAVLink: 3 scenarios × 3 controllers against one running vehicle,
the controller switched by CTL_TYPE between flights and the wind set by SIM_WIND_*; the
table beside the offline benchmark's numbers and the paper's.

    python -m autopilot --speedup 20 &      # the vehicle
    python -m gcs_scripts.compare --speedup 20
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from autopilot.bench import PAPER, run_cell

from .flights import ensure_flying, fly_scenario
from .link import VehicleLink, add_url_argument, run_main

SCENARIOS = ("helix", "wind", "letters")
CONTROLLERS = ("pd", "lqr", "lqi")


def agree(ours: float, offline: float) -> bool:
    """The acceptance rule: within 5 % or 1 cm, whichever is larger."""
    return abs(ours - offline) <= max(0.05 * offline, 0.01)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gcs_scripts.compare", description=__doc__.split("\n\n")[0])
    add_url_argument(ap)
    ap.add_argument("--speedup", type=float, help="set SIM_SPEEDUP on the vehicle first (e.g. 20)")
    ap.add_argument("--rate", type=float, default=50.0, help="setpoint rate, Hz of vehicle time (default 50)")
    ap.add_argument("--scenario", action="append", choices=SCENARIOS, help="only these scenarios (repeatable)")
    ap.add_argument("--controller", action="append", choices=CONTROLLERS, help="only these controllers")
    ap.add_argument("--log-dir", default="logs", help="telemetry logs (default ./logs)")
    ap.add_argument("--json", metavar="FILE", help="write the table as JSON")
    args = ap.parse_args(argv)
    scenarios = args.scenario or list(SCENARIOS)
    controllers = args.controller or list(CONTROLLERS)
    v = VehicleLink(args.url, args.connect_timeout, log_dir=args.log_dir, name="compare")
    rows = []
    wall0 = time.monotonic()
    sim0 = v.now()
    try:
        if args.speedup:
            v.set_param("SIM_SPEEDUP", float(args.speedup))
        cells = [(s, c) for s in scenarios for c in controllers]
        # The offline numbers first: computing them between flights would leave the vehicle
        # without setpoints (it would hold, as it should).
        offline = {cell: run_cell(*cell).metrics for cell in cells}
        ensure_flying(v, 2.0)
        n = len(cells)
        for i, (sc, ctl) in enumerate(cells, start=1):
            print(f"[{i}/{n}] {sc} / {ctl} ...", file=sys.stderr)
            m = fly_scenario(v, sc, ctl, rate=args.rate, quiet=True)
            off = offline[(sc, ctl)]
            rows.append(
                {"scenario": sc, "controller": ctl, "mavlink": m, "offline": off, "paper": PAPER.get((sc, ctl))}
            )
            ours, ref = m["tracking_error"]["mean"], off["tracking_error"]["mean"]
            print(
                f"      mean tracking error {ours:.4f} m over MAVLink, {ref:.4f} m offline "
                f"({'agree' if agree(ours, ref) else 'DISAGREE'})",
                file=sys.stderr,
            )
        v.set_wind(0.0, 0.0, 0.0)
        v.land()
    finally:
        v.close()
    wall, sim = time.monotonic() - wall0, v.now() - sim0
    print(format_table(rows))
    print(f"\n{len(rows)} flights, {sim:.0f} s of vehicle time in {wall:.0f} s of wall time ({sim / wall:.1f}x).")
    ok = all(agree(r["mavlink"]["tracking_error"]["mean"], r["offline"]["tracking_error"]["mean"]) for r in rows)
    print(
        "All cells agree with the offline benchmark (5 % or 1 cm)."
        if ok
        else "Some cells DISAGREE with the offline benchmark."
    )
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"rows": rows, "wall_s": wall, "sim_s": sim}, f, indent=1)
    return 0 if ok else 3


def format_table(rows) -> str:
    head = (
        f"{'scenario':<8} {'ctl':<4} {'MAVLink':>8} {'offline':>8} {'diff':>7}  {'wind peak':>9} {'(offl.)':>8}  "
        f"{'last 10 s':>9} {'(offl.)':>8}  {'paper':<14}"
    )
    lines = ["Mean tracking error (distance to the path), m", head, "-" * len(head)]
    for r in rows:
        ours, off = r["mavlink"], r["offline"]
        a, b = ours["tracking_error"]["mean"], off["tracking_error"]["mean"]
        paper = "  ".join(f"{k} {v:.3f}" for k, v in (r["paper"] or {}).items())
        w = ours.get("wind")
        wo = off.get("wind")
        wind = (
            (
                f"{w['peak_tracking_error']:9.3f} {wo['peak_tracking_error']:8.3f}  "
                f"{w['last10s_mean_tracking_error']:9.3f} {wo['last10s_mean_tracking_error']:8.3f}"
            )
            if w
            else f"{'':9} {'':8}  {'':9} {'':8}"
        )
        lines.append(
            f"{r['scenario']:<8} {r['controller']:<4} {a:8.4f} {b:8.4f} {100 * (a - b) / b:6.1f}%  {wind}  {paper:<14}"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    run_main(main)
