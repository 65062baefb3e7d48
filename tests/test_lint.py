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
