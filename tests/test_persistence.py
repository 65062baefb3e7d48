"""Parameters survive a restart; kill -9 during saves never leaves a half-written file; saves
are debounced off the loop (PX4's autosave timing) and a failed write never reaches the caller."""

from __future__ import annotations

import errno
import json
import os
import random
import signal
import time

import pytest

from autopilot import params as P
from tests.mav_helpers import M, param_set, wait
from tests.vehicle_proc import Gcs, VehicleProcess


def test_kill_9_during_saves_never_corrupts_the_file(tmp_path):
    pf = tmp_path / "params.json"
    rng = random.Random(7)
    seen_values = set()
    for round_ in range(6):
        g = Gcs()
        # Even rounds: QUADSIM_PARAM_SYNC=1, every accepted PARAM_SET rewrites the file, so kill -9
        # lands somewhere in a stream of writes. Odd rounds: the default debounced writer thread.
        env = {**os.environ, P.SYNC_ENV: "0" if round_ % 2 else "1"}
        veh = VehicleProcess(tmp_path, [g.port], params_file=pf, env=env)
        try:
            assert g.m.wait_heartbeat(timeout=60) is not None
            t_kill = time.monotonic() + rng.uniform(0.2, 1.0)
            k = 0
            while time.monotonic() < t_kill:
                value = round(0.01 * (k % 200) + round_, 2)
                g.m.mav.param_set_send(1, 1, b"SIM_WIND_D", value, M.MAV_PARAM_TYPE_REAL32)
                seen_values.add(value)
                k += 1
                time.sleep(0.002)
            veh.proc.send_signal(signal.SIGKILL)
            veh.proc.wait(10)
        finally:
            if veh.proc.poll() is None:  # the test failed before its kill -9: do not leave it running
                veh.proc.kill()
                veh.proc.wait(10)
            veh.log.close()
            g.close()
        data = json.loads(pf.read_text())  # parses: never half-written
        assert set(data) == set(P.BY_NAME)
        assert any(abs(data["SIM_WIND_D"] - v) < 1e-6 for v in seen_values | {0.0})  # float32 on the wire
    # And the last value saved comes back after a restart.
    last = json.loads(pf.read_text())["SIM_WIND_D"]
    g = Gcs()
    veh = VehicleProcess(tmp_path, [g.port], params_file=pf)
    try:
        assert g.m.wait_heartbeat(timeout=60) is not None
        g.m.mav.param_request_read_send(1, 1, b"SIM_WIND_D", -1)
        p = wait(g.m, "PARAM_VALUE", 3, lambda p: p.param_id == "SIM_WIND_D")
        assert p.param_value == pytest.approx(last, abs=1e-6)
    finally:
        assert veh.stop() == 0
        g.close()


def test_hand_edited_file_with_one_bad_value_is_refused_whole(tmp_path):
    pf = tmp_path / "params.json"
    good = {p.name: p.default for p in P.TABLE}
    good["SIM_WIND_N"] = 1.0
    good["PD_ATT_P"] = -3  # a hand edit gone wrong
    pf.write_text(json.dumps(good))
    store = P.ParamStore(str(pf))
    msg = store.load()
    assert "PD_ATT_P" in msg and "defaults" in msg and store["SIM_WIND_N"] == 0.0
    assert json.loads((tmp_path / "params.json.rejected").read_text())["PD_ATT_P"] == -3


def test_an_acknowledged_set_is_on_disk_within_the_save_interval_and_survives_kill_9(tmp_path):
    """The debounced writer's promise (PX4's autosave): a set acknowledged by its PARAM_VALUE is
    on disk SAVE_DELAY later, or at most SAVE_INTERVAL after the previous write; then kill -9
    cannot lose it. (The wait below is a hang bound, not a timing assertion.)"""
    pf = tmp_path / "params.json"
    g = Gcs()
    veh = VehicleProcess(tmp_path, [g.port], params_file=pf, env={**os.environ, P.SYNC_ENV: "0"})
    try:
        assert g.m.wait_heartbeat(timeout=60) is not None
        for k in range(30):  # a burst, each set waiting for its echo as a ground station does
            assert param_set(g.m, "SIM_WIND_D", 1.0 + 0.01 * k) is not None
        last = 1.0 + 0.01 * 29
        end = time.monotonic() + 30.0
        while time.monotonic() < end and not (
            pf.exists() and abs(json.loads(pf.read_text())["SIM_WIND_D"] - last) < 1e-6
        ):
            time.sleep(0.05)
        veh.proc.send_signal(signal.SIGKILL)
        veh.proc.wait(10)
    finally:
        if veh.proc.poll() is None:
            veh.proc.kill()
            veh.proc.wait(10)
        veh.log.close()
        g.close()
    assert json.loads(pf.read_text())["SIM_WIND_D"] == pytest.approx(last, abs=1e-6)


def _count_writes(monkeypatch) -> list:
    """Count the files ParamStore writes (the real write still happens)."""
    calls = []
    real = P.ParamStore._write

    def counted(self, values):
        real(self, values)
        calls.append(dict(values))  # after the write: a test that sees the count sees the file

    monkeypatch.setattr(P.ParamStore, "_write", counted)
    return calls


def test_many_saves_make_few_writes_and_flush_writes_the_last_values(tmp_path, monkeypatch):
    writes = _count_writes(monkeypatch)
    pf = tmp_path / "params.json"
    store = P.ParamStore(str(pf), sync=False)
    assert store._thread is None  # no writer thread for a store that never saved
    t0 = time.monotonic()
    for k in range(200):  # a burst of accepted sets, each followed by its save, as Vehicle.set_param does
        store.set("SIM_WIND_D", 0.01 * k)
        store.set("CTL_TYPE", k % 3)
        store.save()
    assert store.flush()
    # The first write waits SAVE_DELAY and the rest join it; a machine that stalls the burst past
    # SAVE_DELAY sees at most one more write per SAVE_INTERVAL (a bound from the burst's own time).
    assert 1 <= len(writes) <= 2 + int((time.monotonic() - t0) / P.SAVE_INTERVAL)
    assert json.loads(pf.read_text())["SIM_WIND_D"] == pytest.approx(1.99)
    assert json.loads(pf.read_text())["CTL_TYPE"] == 199 % 3
    n = len(writes)
    assert store.flush() and len(writes) == n  # nothing pending: no write
    # The writer thread writes by itself (no flush): wait for it (a hang bound, not a timing).
    store.set("SIM_WIND_D", -3.0)
    store.save()
    end = time.monotonic() + 30.0
    while len(writes) == n and time.monotonic() < end:
        time.sleep(0.02)
    assert len(writes) == n + 1 and json.loads(pf.read_text())["SIM_WIND_D"] == -3.0
    thread = store._thread
    assert store.close() and not thread.is_alive()
    store.set("SIM_WIND_D", 4.0)
    store.save()  # after close(): at once, in the caller
    assert json.loads(pf.read_text())["SIM_WIND_D"] == 4.0 and len(writes) == n + 2


def test_a_sync_store_writes_in_save(tmp_path):
    pf = tmp_path / "params.json"
    store = P.ParamStore(str(pf), sync=True)
    store.set("SIM_WIND_N", 1.5)
    store.save()
    assert json.loads(pf.read_text())["SIM_WIND_N"] == 1.5 and store._thread is None


@pytest.mark.parametrize("sync", [True, False])
def test_a_write_error_is_logged_never_raised_and_retried_on_the_next_change(tmp_path, monkeypatch, caplog, sync):
    pf = tmp_path / "params.json"
    store = P.ParamStore(str(pf), sync=sync)
    real = P.ParamStore._write
    full = [True]

    def disk_full(self, values):
        if full[0]:
            raise OSError(errno.ENOSPC, "No space left on device")
        real(self, values)

    monkeypatch.setattr(P.ParamStore, "_write", disk_full)
    store.set("SIM_WIND_E", 2.5)
    store.save()  # does not raise, synchronous or not
    assert not store.flush()
    assert "No space left" in store.error and "not written" in caplog.text
    assert store["SIM_WIND_E"] == 2.5 and not pf.exists()  # kept in memory
    full[0] = False  # space again: the next change retries, with every value
    store.set("SIM_WIND_N", -1.0)
    store.save()
    assert store.close()
    data = json.loads(pf.read_text())
    assert data["SIM_WIND_E"] == 2.5 and data["SIM_WIND_N"] == -1.0 and store.error == ""


def test_an_unwritable_folder_does_not_raise(tmp_path):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    store = P.ParamStore(str(blocker / "params.json"), sync=True)
    store.set("SIM_WIND_D", 1.0)
    store.save()
    assert not store.flush(force=True) and store.error and store["SIM_WIND_D"] == 1.0
