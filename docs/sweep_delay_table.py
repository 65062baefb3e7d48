"""The delay/noise study's table in docs/sweep.md, from its results: for each controller and
R scale, per actuator delay, the flights that flew the whole helix (of the noise levels) and
their mean tracking error. ``python docs/sweep_delay_table.py docs/sweep/delay_noise/results.parquet``
(pyarrow: the ``[sweep]`` extra, ``python3 -m pip install -e ".[sweep]"``)."""

import sys
from collections import defaultdict

import pyarrow.parquet as pq

rows = pq.read_table(sys.argv[1] if len(sys.argv) > 1 else "docs/sweep/delay_noise/results.parquet").to_pylist()
delays = sorted({r["actuator_delay"] for r in rows})
cells = defaultdict(list)
order = []
for r in rows:
    key = (r["controller"], r["r_scale"])
    if key not in order:
        order.append(key)
    cells[(key, r["actuator_delay"])].append(r)
print("| controller | R scale | " + " | ".join(f"{1000 * d:.0f} ms" for d in delays) + " |")
print("|---|---|" + "---|" * len(delays))
for key in sorted(order, key=lambda k: (order.index((k[0], min(s for c, s in order if c == k[0]))), k[1])):
    out = []
    for d in delays:
        fl = cells[(key, d)]
        ok = [r for r in fl if r["ok"]]
        mean = sum(r["mean_error"] for r in ok) / len(ok) if ok else None
        out.append(f"{len(ok)}/{len(fl)}" + (f", {mean:.2f}" if mean is not None else ""))
    print(f"| {key[0]} | {key[1]:g} | " + " | ".join(out) + " |")
