"""The main install carries what the vehicle uses; the [sweep] extra (dask.distributed, pyarrow, PyYAML)
what only ``python -m autopilot sweep`` needs. Each subprocess here hides those modules (a ``None`` in
``sys.modules``: importing one raises ModuleNotFoundError, as if it were not installed)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.vehicle_proc import free_udp_port

ROOT = Path(__file__).resolve().parent.parent
SWEEP_ONLY = ("dask", "distributed", "pyarrow", "yaml")

WITHOUT = """\
import sys
sys.modules.update(dict.fromkeys({hidden!r}))
from autopilot.__main__ import main
sys.exit(main(sys.argv[1:]))
"""

STUDY = "[study]\nname = 'tiny'\nscenario = 'helix'\nduration = 2\n[vary]\ncontroller = 'pd'\n"


def run_without(args, hidden=SWEEP_ONLY, timeout=120):
    code = WITHOUT.format(hidden=tuple(hidden))
    return subprocess.run(
        [sys.executable, "-c", code, *map(str, args)], cwd=ROOT, capture_output=True, text=True, timeout=timeout
    )


@pytest.mark.parametrize(
    ("name", "args", "words"),
    [
        ("s.toml", [], ["pyarrow for Parquet results", "--format csv"]),
        ("s.yaml", ["--format", "csv"], ["PyYAML for a YAML study file", "a .toml study file"]),
        ("s.toml", ["--engine", "dask", "--format", "csv"], ["dask[distributed] for --engine dask", "--engine local"]),
        ("s.toml", ["--scheduler", "tcp://127.0.0.1:1", "--out", "r.csv"], ["dask[distributed] for --engine dask"]),
    ],
)
def test_sweep_without_the_extra_says_in_one_line_what_to_install(tmp_path, name, args, words):
    study = tmp_path / name
    study.write_text(
        STUDY if name.endswith(".toml") else "study:\n  scenario: helix\n  duration: 2\nvary:\n  controller: pd\n"
    )
    args = [a if a != "r.csv" else tmp_path / "o" / "r.csv" for a in args]
    out = [] if "--out" in map(str, args) else ["--out", tmp_path / "o"]
    p = run_without(["sweep", study, *args, *out])
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr
    (line,) = p.stderr.splitlines()  # one line, nothing flown
    assert line.startswith("error: sweep needs the [sweep] extra (")
    assert 'python3 -m pip install -e ".[sweep]"' in line
    for w in words:
        assert w in line
    assert not (tmp_path / "o").exists()


def test_a_sweep_that_needs_no_extra_flies_without_it(tmp_path):
    """--engine local, CSV results and a TOML study file: the main install is enough."""
    study = tmp_path / "s.toml"
    study.write_text(STUDY)
    p = run_without(["sweep", study, "--format", "csv", "--out", tmp_path / "o", "--workers", "1", "--quiet"])
    assert p.returncode == 0, p.stdout + p.stderr
    assert (tmp_path / "o" / "results.csv").is_file() and (tmp_path / "o" / "distributions.png").is_file()


def test_api_without_the_extra_raises_the_same_advice(tmp_path):
    code = (
        f"import sys; sys.modules.update(dict.fromkeys({SWEEP_ONLY!r}))\n"
        "from autopilot.extras import MissingExtra\n"
        "from autopilot.sweep.report import read_results\n"
        "try:\n    read_results('x.parquet')\nexcept MissingExtra as exc:\n    print(exc)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("reading Parquet needs the [sweep] extra (pyarrow): python3 -m pip install -e")


def test_the_vehicle_imports_no_study_dependency_and_draws_nothing():
    """The vehicle's import chain (the command line, the runtime, the vehicle) loads neither dask, pyarrow nor
    our plotting code. (matplotlib is loaded: python-control, which designs the LQ gains in flight, imports it;
    PyYAML may be: numba reads an optional config file with it when it is there.)"""
    code = (
        "import json, sys\n"
        "from autopilot.__main__ import build_parser\n"
        "build_parser().parse_args([])\n"
        "import autopilot.runtime, autopilot.vehicle\n"
        "print(json.dumps(sorted(sys.modules)))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    loaded = {m.split(".")[0] for m in json.loads(p.stdout)} | set(json.loads(p.stdout))
    for m in ("dask", "distributed", "pyarrow", "autopilot.plots", "autopilot.sweep.engines", "autopilot.sweep.report"):
        assert m not in loaded, m


def test_the_vehicle_runs_without_the_extras(tmp_path):
    assert run_without(["--help"]).returncode == 0
    port = free_udp_port()
    p = run_without(
        ["--duration", "1", "--speedup", "4", "--out", f"127.0.0.1:{port}", "--params", tmp_path / "p.json"]
        + ["--log-dir", "none"]
    )
    assert p.returncode == 0, p.stdout + p.stderr
