"""A study's results: the per-flight table (Parquet or CSV), the summary, the plots.

One row per flight: ``flight``, ``condition``, ``controller``, the value of every
quantity (:data:`autopilot.sweep.quantities.QUANTITIES`, varied or not, so that a row
says all of its flight), ``ok``, ``reason``, ``flown_s`` and the study's metrics (empty
for a flight that diverged). The summary counts failures per controller and gives each
metric's mean, standard deviation and percentiles over the flights that did not fail.
"""

from __future__ import annotations

import csv
import json
import math
import re
from collections import Counter
from pathlib import Path

import numpy as np

from .metrics import METRICS
from .quantities import QUANTITIES
from .study import Study

FORMATS = ("parquet", "csv")
PERCENTILES = (5, 50, 95)


def columns(study: Study) -> list[str]:
    return ["flight", "condition", "controller", *QUANTITIES, "ok", "reason", "flown_s", *study.metrics]


def write_results(rows: list[dict], study: Study, path: Path) -> Path:
    """Write the table as Parquet or CSV, by ``path``'s suffix."""
    path = Path(path)
    cols = columns(study)
    if path.suffix.lower() == ".parquet":
        from ..extras import need

        pa = need("pyarrow", "writing Parquet", "write CSV")
        import pyarrow.parquet as pq

        types = {"flight": pa.int64(), "condition": pa.int64(), "controller": pa.string(), "ok": pa.bool_()}
        types["reason"] = pa.string()
        arrays = {c: pa.array([r[c] for r in rows], type=types.get(c, pa.float64())) for c in cols}
        meta = {b"study": json.dumps(study.describe()).encode(), b"study_file": study.text.encode()}
        table = pa.table(arrays).replace_schema_metadata(meta)
        pq.write_table(table, path)
    elif path.suffix.lower() == ".csv":
        with open(path, "w", newline="", encoding="utf-8") as f:
            w = csv.writer(f)
            w.writerow(cols)
            for r in rows:
                w.writerow([_cell(r[c]) for c in cols])
    else:
        raise ValueError(f"{path}: results go to a .parquet or .csv file")
    return path


def _cell(v):
    if isinstance(v, float):
        return "" if math.isnan(v) else repr(v)  # repr: the shortest text that reads back exactly
    return v


def read_results(path) -> list[dict]:
    """Read a table written by :func:`write_results` back into rows."""
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        from ..extras import need

        pq = need("pyarrow.parquet", "reading Parquet")
        table = pq.read_table(path).to_pydict()
        n = len(next(iter(table.values())))
        return [{k: table[k][i] for k in table} for i in range(n)]
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    out = []
    for r in rows:
        row = {}
        for k, v in r.items():
            if k in ("flight", "condition"):
                row[k] = int(v)
            elif k == "ok":
                row[k] = v == "True"
            elif k in ("controller", "reason"):
                row[k] = v
            else:
                row[k] = float(v) if v != "" else float("nan")
        out.append(row)
    return out


def failure_kind(reason: str) -> str:
    """The reason without the flight's own numbers, for counting."""
    return re.sub(r"\s*(at t = [0-9.]+ s|[0-9.]+ m (after t = [0-9.]+ s|at the end))", "", reason).strip()


def summarize(rows: list[dict], study: Study) -> dict:
    out = {"study": study.describe(), "controllers": {}}
    for ctl in study.controllers:
        mine = [r for r in rows if r["controller"] == ctl]
        good = [r for r in mine if r["ok"]]
        entry = {
            "flights": len(mine),
            "failed": len(mine) - len(good),
            "failures": dict(Counter(failure_kind(r["reason"]) for r in mine if not r["ok"])),
            "metrics": {},
        }
        for name in study.metrics:
            vals = np.array([r[name] for r in good], dtype=float)
            vals = vals[np.isfinite(vals)]
            stats = {"n": int(vals.size), "no_value": len(good) - int(vals.size)}
            if vals.size:
                stats.update(mean=float(vals.mean()), std=float(vals.std()), max=float(vals.max()))
                stats.update({f"p{p}": float(np.percentile(vals, p)) for p in PERCENTILES})
            entry["metrics"][name] = stats
        out["controllers"][ctl] = entry
    return out


def _num(v) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.4g}" if abs(v) < 1000 else f"{v:,.0f}"


def format_summary(summary: dict) -> str:
    s = summary["study"]
    lines = [
        f"Study {s['name']!r}: scenario {s['scenario']}, {s['sampling']} sampling"
        + (f" ({s['samples']} samples, seed {s['seed']})" if s["sampling"] != "grid" else "")
        + f", {s['conditions']} conditions × {len(s['controllers'])} controllers = {s['flights']} flights",
        "varied: " + (", ".join(s["varied"]) or "nothing"),
        "",
        "| controller | flights | failed | failures |",
        "|---|---|---|---|",
    ]
    for ctl, e in summary["controllers"].items():
        reasons = "; ".join(f"{n}× {k}" for k, n in e["failures"].items()) or "–"
        lines.append(f"| {ctl.upper()} | {e['flights']} | {e['failed']} | {reasons} |")
    for name in s["metrics"]:
        m = METRICS[name]
        lines += [
            "",
            f"{name} ({m.unit}): {m.description}; over the flights that did not fail",
            "",
            "| controller | n | mean | std | p5 | p50 | p95 | max |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for ctl, e in summary["controllers"].items():
            st = e["metrics"][name]
            cells = [st.get(k) for k in ("mean", "std", "p5", "p50", "p95", "max")]
            n = f"{st['n']}" + (f" (+{st['no_value']} without)" if st["no_value"] else "")
            lines.append(f"| {ctl.upper()} | {n} | " + " | ".join(_num(c) for c in cells) + " |")
    return "\n".join(lines)


def _colors():
    from ..plots import COLORS  # one colour per controller across every figure

    return COLORS


def plot_distributions(rows: list[dict], study: Study, path: Path) -> Path:
    """Box plots (whiskers at the 5th and 95th percentiles) of each metric per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(study.metrics)
    ncol = min(3, len(names))
    nrow = math.ceil(len(names) / ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow), squeeze=False)
    for ax, name in zip(axes.flat, names, strict=False):
        data, labels = [], []
        for ctl in study.controllers:
            vals = np.array([r[name] for r in rows if r["controller"] == ctl and r["ok"]], dtype=float)
            data.append(vals[np.isfinite(vals)])
            failed = sum(1 for r in rows if r["controller"] == ctl and not r["ok"])
            labels.append(ctl.upper() + (f"\n({failed} failed)" if failed else ""))
        bp = ax.boxplot(data, whis=(5, 95), showfliers=True, flierprops={"markersize": 2}, patch_artist=True)
        ax.set_xticks(range(1, len(labels) + 1), labels)
        for patch, ctl in zip(bp["boxes"], study.controllers, strict=True):
            patch.set_facecolor(_colors()[ctl])
            patch.set_alpha(0.5)
        finite = np.concatenate([d for d in data if d.size]) if any(d.size for d in data) else np.zeros(0)
        if finite.size and finite.min() > 0 and finite.max() / finite.min() > 100:
            ax.set_yscale("log")
        ax.set_title(name, fontsize=10)
        ax.set_ylabel(METRICS[name].unit)
        ax.grid(True, alpha=0.3)
    for ax in list(axes.flat)[len(names) :]:
        ax.set_visible(False)
    fig.suptitle(f"{study.name}: distribution per controller ({len(rows)} flights)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_against(rows: list[dict], study: Study, path: Path, metric: str | None = None) -> Path | None:
    """``metric`` (default: the first) against each varied quantity, a binned median per controller."""
    varied = study.varied
    if not varied:
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metric = metric or study.metrics[0]
    fig, axes = plt.subplots(1, len(varied), figsize=(4.2 * len(varied), 3.6), squeeze=False)
    good = np.array([r[metric] for r in rows if r["ok"]], dtype=float)
    good = good[np.isfinite(good)]
    log = good.size > 0 and good.min() > 0 and good.max() / good.min() > 30
    for ax, q in zip(axes.flat, varied, strict=True):
        failed = {}
        for ctl in study.controllers:
            mine = [r for r in rows if r["controller"] == ctl]
            x = np.array([r[q] for r in mine if r["ok"]])
            y = np.array([r[metric] for r in mine if r["ok"]], dtype=float)
            col = _colors()[ctl]
            ax.scatter(x, y, s=4, alpha=0.25, color=col, linewidths=0)
            edges = np.unique(np.quantile(x, np.linspace(0, 1, 11))) if x.size else np.zeros(0)
            if edges.size > 2:
                idx = np.clip(np.digitize(x, edges[1:-1]), 0, edges.size - 2)
                mid = [0.5 * (edges[i] + edges[i + 1]) for i in range(edges.size - 1) if np.any(idx == i)]
                med = [np.nanmedian(y[idx == i]) for i in range(edges.size - 1) if np.any(idx == i)]
                ax.plot(mid, med, color=col, lw=2, label=f"{ctl.upper()} median")
            elif x.size:
                ax.plot(x, y, "o", color=col, label=ctl.upper())
            failed[ctl] = [r[q] for r in mine if not r["ok"]]
        if log:
            ax.set_yscale("log")
        top = ax.get_ylim()[1]
        for i, (ctl, xs) in enumerate(failed.items()):  # failures in a strip along the top, one row each
            if xs:
                y = top * (1.35**i if log else 1.0 + 0.05 * i)
                ax.plot(xs, [y] * len(xs), "x", ms=5, color=_colors()[ctl], label=f"{ctl.upper()} failed")
        qd = QUANTITIES[q]
        ax.set_xlabel(f"{q} ({qd.unit})" if qd.unit else q)
        ax.set_ylabel(f"{metric} ({METRICS[metric].unit})")
        ax.grid(True, alpha=0.3)
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"{study.name}: {metric} against each varied quantity", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
