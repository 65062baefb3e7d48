"""Third-party controllers through the ``quadsim.controllers`` entry-point group.

The example plugin (``docs/examples/controller_plugin``) is installed with pip into a folder of
its own (``--target``, so the test environment is left as it was) and put on PYTHONPATH of
the processes that use it: it must appear in CTL_TYPE and the parameter table, pass the
contract test, fly in ``bench`` and fly a real vehicle over MAVLink. A broken plugin is
reported by name and left out, and the vehicle still starts.
"""

import os
import struct
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from autopilot.mavlink.dialect import mavlink as M
from tests.mav_helpers import NAN, command, param_set, wait, wait_position
from tests.vehicle_proc import ROOT, start

EXAMPLE = ROOT / "docs" / "examples" / "controller_plugin"


def pip_install(src: Path, target: Path) -> None:
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "-q",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(src),
        ],  # fmt: skip
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr


def env_with(path: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(path), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return env


def py(env, code: str, timeout=300):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=timeout, env=env,
                          cwd=ROOT)  # fmt: skip


@pytest.fixture(scope="module")
def plugin(tmp_path_factory):
    target = tmp_path_factory.mktemp("plugin")
    pip_install(EXAMPLE, target)
    return env_with(target)


def test_the_example_is_about_thirty_lines():
    lines = [ln for ln in (EXAMPLE / "quadsim_example_plugin.py").read_text().splitlines() if ln.strip()]
    assert len(lines) <= 45


def test_an_installed_plugin_joins_the_registry_and_the_parameter_table(plugin):
    r = py(
        plugin,
        "from autopilot import params as P; from autopilot.controllers import controller_names;"
        "from gcs_scripts.link import CONTROLLERS;"
        "print(controller_names()); print(dict(P.BY_NAME['CTL_TYPE'].values)[10]); print(P.BY_NAME['XPD_POS_P']);"
        "print(CONTROLLERS['example_pd'])",
    )
    assert r.returncode == 0, r.stderr
    out = r.stdout.splitlines()
    assert "example_pd" in out[0] and out[1] == "example P-PD (plugin)" and "Position error" in out[2]
    assert out[3] == "10"
    r = subprocess.run([sys.executable, "-m", "autopilot", "params"], capture_output=True, text=True, env=plugin,
                       cwd=ROOT, timeout=120)  # fmt: skip
    assert "`XPD_ATT_W`" in r.stdout and "10 example P-PD (plugin)" in r.stdout


def test_the_contract_test_runs_on_the_plugin(plugin):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-n",
            "0",
            "-p",
            "no:cacheprovider",
            "tests/test_contract.py",
            "-k",
            "example_pd",
        ],
        capture_output=True,
        text=True,
        env=plugin,
        cwd=ROOT,
        timeout=900,
    )
    assert r.returncode == 0, r.stdout[-3000:]
    assert " passed" in r.stdout and " failed" not in r.stdout and "deselected" in r.stdout


def test_bench_flies_the_plugin(plugin, tmp_path):
    out = tmp_path / "bench.json"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "autopilot",
            "bench",
            "--scenario",
            "letters",
            "--controller",
            "example_pd",
            "--json",
            str(out),
        ],  # fmt: skip
        capture_output=True,
        text=True,
        env=plugin,
        cwd=ROOT,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    import json

    cell = json.loads(out.read_text())["cells"][0]
    assert cell["controller"] == "example_pd" and cell["metrics"]["ok"]
    assert cell["metrics"]["tracking_error"]["mean"] < 0.5


def int_wire(v: int) -> float:
    return struct.unpack("<f", struct.pack("<i", v))[0]


def ctl_type(m):
    m.mav.param_request_read_send(1, 1, b"CTL_TYPE", -1)
    pv = wait(m, ["PARAM_VALUE"], 5.0, cond=lambda x: x.param_id == "CTL_TYPE")
    return struct.unpack("<i", struct.pack("<f", pv.param_value))[0]


def test_a_vehicle_flies_the_plugin_over_mavlink(plugin, tmp_path):
    speed = 4.0
    gcs, veh = start(tmp_path, speedup=speed, env=plugin)
    m = gcs.m
    try:
        assert param_set(m, "CTL_TYPE", int_wire(10), M.MAV_PARAM_TYPE_INT32) is not None
        assert ctl_type(m) == 10
        assert command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [1]).result == M.MAV_RESULT_ACCEPTED
        assert command(m, M.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, NAN, NAN, NAN, NAN]).result == M.MAV_RESULT_ACCEPTED
        assert wait_position(m, 0, 0, -2.5, 0.1, 20) is not None
        target = (2.0, -1.0, -3.0)  # a step of 2 m north, 1 m west, 0.5 m up

        def stream(seconds):
            end = time.monotonic() + seconds / speed
            while time.monotonic() < end:
                m.mav.set_position_target_local_ned_send(
                    0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000, *target, 0, 0, 0, 0, 0, 0, 0, 0
                )
                time.sleep(0.05 / speed)

        stream(1.0)
        assert command(m, M.MAV_CMD_DO_SET_MODE, [1, 6, 0]).result == M.MAV_RESULT_ACCEPTED
        stream(10.0)
        assert wait_position(m, *target, 0.1, 2) is not None
        nv = wait(m, "NAMED_VALUE_FLOAT", 3, lambda v: v.name == "CTL_TYPE")
        assert nv is not None and nv.value == 10.0
        fb = wait(m, "NAMED_VALUE_FLOAT", 3, lambda v: v.name == "LAW_FALLBK")
        assert fb is not None and fb.value == 0.0
    finally:
        veh.stop()
        gcs.close()
    assert "left out" not in veh.output()


def test_a_broken_plugin_is_named_and_left_out_and_the_vehicle_starts(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "pyproject.toml").write_text(
        textwrap.dedent(
            """
            [build-system]
            requires = ["setuptools>=61"]
            build-backend = "setuptools.build_meta"
            [project]
            name = "quadsim-broken-plugins"
            version = "0.1"
            [project.entry-points."quadsim.controllers"]
            wont_import = "no_such_module_here:spec"
            drifts = "quadsim_broken:drifting"
            steals_a_kind = "quadsim_broken:kind_of_lqi"
            [tool.setuptools]
            py-modules = ["quadsim_broken"]
            """
        )
    )
    (src / "quadsim_broken.py").write_text(
        textwrap.dedent(
            """
            import numpy as np
            from autopilot.controllers import PythonController
            from autopilot.controllers.registry import ControllerSpec

            class Drift(PythonController):
                kind, name = 11, "drifts"
                def update(self, x, ref, dt):
                    return np.array([0.0, 0.1, 0.0, 0.0])  # no thrust at hover: breaks the contract

            def drifting():
                return ControllerSpec(11, "drifts", "drifts", Drift, "DRF_", (), lambda v, p: Drift(v))

            def kind_of_lqi():
                return ControllerSpec(2, "thief", "thief", Drift, "THF_", (), lambda v, p: Drift(v))
            """
        )
    )
    target = tmp_path / "site"
    pip_install(src, target)
    env = env_with(target)
    r = py(env, "from autopilot.controllers import controller_names; print(controller_names())")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(["pd", "lqr", "lqi", "mpc", "geometric", "adaptive"])
    for name, why in (("wont_import", "ModuleNotFoundError"), ("drifts", "at hover it returned"),
                      ("steals_a_kind", "kind 2")):  # fmt: skip
        assert f"controller plugin {name!r}" in r.stderr and why in r.stderr, r.stderr
    gcs, veh = start(tmp_path, speedup=2.0, env=env)
    try:
        m = gcs.m
        assert ctl_type(gcs.m) == 2
        pv = param_set(m, "CTL_TYPE", int_wire(11), M.MAV_PARAM_TYPE_INT32)
        assert pv is not None and ctl_type(m) == 2  # refused: unchanged
        assert command(m, M.MAV_CMD_COMPONENT_ARM_DISARM, [1]).result == M.MAV_RESULT_ACCEPTED
    finally:
        veh.stop()
        gcs.close()
    assert "controller plugin 'drifts'" in veh.output()
