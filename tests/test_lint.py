"""The linter is part of the test run: ruff must find nothing."""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_ruff_is_clean():
    ruff = shutil.which("ruff")
    if ruff is None:
        pytest.fail("ruff is not installed: install the test extras (pip install -e '.[test]')")
    p = subprocess.run([ruff, "check", str(ROOT)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr


def test_every_kernel_module_is_in_the_jit_cache_key():
    from sim_bridge.jit import kernel_files

    listed = set(kernel_files())
    for path in list(ROOT.glob("autopilot/**/*.py")) + list(ROOT.glob("sim_bridge/**/*.py")):
        if "@jit" in path.read_text(encoding="utf-8"):
            assert path in listed, f"{path} defines kernels but is not in sim_bridge.jit.KERNEL_SOURCES"


def test_parameter_page_is_current():
    from autopilot.params import markdown_table

    page = (ROOT / "docs" / "parameters.md").read_text(encoding="utf-8")
    assert markdown_table() in page, "docs/parameters.md is stale: regenerate it with `python -m autopilot params`"


def test_readme_names_the_interface_parameters():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for name in ("CTL_TYPE", "SIM_WIND_N", "SIM_WIND_E", "SIM_WIND_D", "SIM_SPEEDUP"):
        assert name in readme


def test_the_world_imports_nothing_from_the_flight_stack():
    """sim_bridge/ is the simulated world: no module of it may import autopilot (nor name it in
    an import inside a function)."""
    import ast

    for path in sorted((ROOT / "sim_bridge").glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            assert not any(n == "autopilot" or n.startswith("autopilot.") for n in names), (
                f"{path.name} imports {names}"
            )
