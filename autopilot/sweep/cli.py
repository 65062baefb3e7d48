"""``python -m autopilot sweep STUDY``: check the study, fly it, write the table, summary and plots."""

from __future__ import annotations

import json
import os
import re
import sys
import time
from pathlib import Path

from .metrics import METRICS
from .quantities import QUANTITIES
from .study import STUDY_KEYS, load_study


def reference_tables() -> str:
    """The [study] keys, the quantities and the metrics as Markdown (``--list``; docs/sweep.md holds it)."""
    lines = ["### `[study]` keys", "", "| key | type | meaning |", "|---|---|---|"]
    for key, (kind, text) in STUDY_KEYS.items():
        lines.append(f"| `{key}` | {kind.__name__} | {text} |")
    lines += [
        "",
        "### `[vary]` quantities",
        "",
        "Each is a number (fixed), a list of numbers, `{ values = [...] }`, or a range `{ min = a, max = b }` "
        "(with `steps = N` for grid sampling). `controller` takes a name or a list of names (default: all three); "
        "every condition is flown by each.",
        "",
        "| quantity | unit | allowed | default | meaning | group |",
        "|---|---|---|---|---|---|",
    ]
    for q in QUANTITIES.values():
        lines.append(
            f"| `{q.name}` | {q.unit or '–'} | {q.bounds_text()} | {q.default} | {q.description} | {q.group} |"
        )
    lines += ["", "### Metrics", "", "| metric | unit | meaning | needs |", "|---|---|---|---|"]
    for m in METRICS.values():
        lines.append(f"| `{m.name}` | {m.unit} | {m.description} | {m.needs or '–'} |")
    return "\n".join(lines)


OUTPUTS = ("summary.md", "summary.json", "distributions.png", "error_vs_varied.png")


def output_paths(out: str | None, name: str, fmt: str | None) -> tuple[Path, str]:
    """(results file, prefix of the other files) for ``--out``; raises ValueError if it cannot be written.

    ``--out DIR`` (default ``sweep-<name>``): DIR/results.<fmt>, DIR/summary.md, ...
    ``--out FILE.parquet`` or ``FILE.csv``: that file, and FILE_summary.md, ... beside it.
    Checked before any flight, created after the last.
    """
    suffix = Path(out).suffix.lower() if out else ""
    if suffix in (".parquet", ".csv"):
        if fmt and fmt != suffix[1:]:
            raise ValueError(f"--format {fmt} does not match --out {out}")
        results, prefix, folder = Path(out), str(Path(out).with_suffix("")) + "_", Path(out).parent
    else:
        folder = Path(out or "sweep-" + re.sub(r"[^\w.-]+", "_", name))
        results, prefix = folder / f"results.{fmt or 'parquet'}", str(folder) + os.sep
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f"--out {out}: {existing} is not a folder")
    if not os.access(existing, os.W_OK):
        raise ValueError(f"--out {out}: cannot write in {existing}")
    if results.is_dir():
        raise ValueError(f"--out {out}: {results} is a folder")
    return results, prefix


def clear_outputs(prefix: str) -> None:
    """Remove the files an earlier sweep left at ``prefix``, so that none is mistaken for this one's."""
    for name in ("results.parquet", "results.csv") if prefix.endswith(os.sep) else ():
        Path(prefix + name).unlink(missing_ok=True)
    for name in OUTPUTS:
        Path(prefix + name).unlink(missing_ok=True)


def extras_needed(args) -> list[tuple[str, str, str]]:
    """What this run needs from the [sweep] extra: (module, what for, how to do without)."""
    needs = []
    if Path(args.study).suffix.lower() in (".yaml", ".yml"):
        needs.append(("yaml", "a YAML study file", "a .toml study file"))
    if (args.engine or ("dask" if args.scheduler else "local")) == "dask":
        needs += [("dask", "--engine dask", "--engine local"), ("distributed", "--engine dask", "")]
    out_suffix = Path(args.out).suffix.lower() if args.out else ""
    if (out_suffix[1:] if out_suffix in (".parquet", ".csv") else args.format or "parquet") == "parquet":
        needs.append(("pyarrow", "Parquet results", "--format csv"))
    return needs


def cmd_sweep(args) -> int:
    if args.list:
        print(reference_tables())
        return 0
    if not args.study:
        raise ValueError("sweep needs a study file (see --list for what it may hold, docs/sweep.md for examples)")
    from ..extras import MissingExtra, require

    try:
        require("sweep", extras_needed(args))  # before reading the file: the one line of what to install
    except MissingExtra as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    study = load_study(args.study)  # every check happens here, before any flight
    results_path, prefix = output_paths(args.out, study.name, args.format)
    from .engines import ENGINES

    engine_name = args.engine or ("dask" if args.scheduler else "local")  # a scheduler means Dask
    if engine_name not in ENGINES:
        raise ValueError(f"--engine {args.engine!r}: choose one of {', '.join(ENGINES)}")
    if args.scheduler and engine_name != "dask":
        raise ValueError("--scheduler is for --engine dask")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers}: need at least 1")
    print(
        f"study {study.name!r} ({study.source}): scenario {study.scenario}, {study.sampling} sampling, "
        f"{study.n_conditions} conditions × {len(study.controllers)} controllers = {study.n_flights} flights",
        file=sys.stderr,
    )
    if args.check:
        print(json.dumps(study.describe(), indent=2))
        return 0

    from .engines import EngineError, make_engine
    from .report import plot_against, plot_distributions, summarize, write_results
    from .run import Progress, run_study

    try:
        engine = make_engine(engine_name, args.scheduler, args.workers, args.timeout)
    except EngineError as exc:
        print(f"error: {exc}; nothing was flown", file=sys.stderr)
        return 2
    progress = None if args.quiet else Progress(study.n_flights)
    try:
        with engine:
            print(f"engine: {engine.describe()}", file=sys.stderr)
            t0 = time.perf_counter()
            rows = run_study(study, engine, progress)
            wall = time.perf_counter() - t0
    except EngineError as exc:
        print(f"error: {exc}; nothing was written", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        done = progress.done if progress else "some"
        print(f"\ninterrupted after {done} of {study.n_flights} flights; nothing was written", file=sys.stderr)
        return 130
    results_path.parent.mkdir(parents=True, exist_ok=True)
    clear_outputs(prefix)
    results = write_results(rows, study, results_path)
    summary = summarize(rows, study)
    summary["run"] = {"engine": engine.describe(), "wall_s": round(wall, 2), "flights_per_s": len(rows) / wall}
    from .report import format_summary

    text = format_summary(summary)
    Path(f"{prefix}summary.md").write_text(text + "\n", encoding="utf-8")
    Path(f"{prefix}summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    print(text)
    print(f"\n{len(rows)} flights in {wall:.1f} s ({len(rows) / wall:.1f} flights/s) on {engine.describe()}")
    written = [results, Path(f"{prefix}summary.md"), Path(f"{prefix}summary.json")]
    if not args.no_plots:
        written.append(plot_distributions(rows, study, Path(f"{prefix}distributions.png")))
        vs = plot_against(rows, study, Path(f"{prefix}error_vs_varied.png"))
        if vs:
            written.append(vs)
    for p in written:
        print(f"wrote {p}")
    return 0


def add_parser(sub) -> None:
    s = sub.add_parser(
        "sweep",
        help="Monte Carlo / grid robustness study from a TOML or YAML study file",
        description="Fly a study: every condition (grid, random or Latin-hypercube samples from a seed) with each "
        "controller, on this machine's cores or a Dask cluster. Writes one row per flight (Parquet or CSV), a "
        "summary (summary.md, summary.json) and plots to --out.",
    )
    s.add_argument("study", nargs="?", help="the study file (.toml, .yaml or .yml)")
    s.add_argument("--engine", help="local (default: a process per core) or dask (a LocalCluster unless --scheduler)")
    s.add_argument(
        "--scheduler", metavar="ADDRESS", help="a running Dask scheduler (tcp://host:port); implies --engine dask"
    )
    s.add_argument("--workers", type=int, metavar="N", help="worker processes (default: one per core)")
    s.add_argument(
        "--timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="with --engine dask: how long to wait for the scheduler and a first worker, and how long a "
        "cluster may be without any worker before the sweep stops (default 10 s)",
    )
    s.add_argument(
        "--out",
        metavar="DIR|FILE",
        help="output folder (default: sweep-<study name>), or a results file FILE.parquet / FILE.csv with the "
        "summary and plots beside it",
    )
    s.add_argument(
        "--format", choices=("parquet", "csv"), help="results table (default parquet, or --out FILE's suffix)"
    )
    s.add_argument("--no-plots", action="store_true", help="skip the plots")
    s.add_argument("--check", action="store_true", help="check the study file and print its plan; fly nothing")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s.add_argument("--list", action="store_true", help="print the study keys, quantities and metrics (Markdown)")
    s.set_defaults(func=cmd_sweep)
