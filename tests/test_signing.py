"""MAVLink 2 signing with a signed and an unsigned client on the vehicle at once."""

from __future__ import annotations

import hashlib
import json

from tests.mav_helpers import M, wait
from tests.vehicle_proc import Gcs, VehicleProcess

PASSPHRASE = "correct horse battery staple"
KEY = hashlib.sha256(PASSPHRASE.encode()).digest()


def drain(m):
    """Read what telemetry piled up in our socket while the test spoke to the other clients: a full
    socket drops the answer we are about to ask for."""
    while m.recv_match(blocking=False) is not None:
        pass


def ask(m, timeout=1.5, tries=3):
    """REQUEST_MESSAGE and its ACK, asked as a ground station does (drained first, up to 3 tries)."""
    for _ in range(tries):
        drain(m)
        m.mav.command_long_send(
            1, 1, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0
        )
        ack = wait(m, "COMMAND_ACK", timeout, lambda a: a.command == M.MAV_CMD_REQUEST_MESSAGE)
        if ack is not None:
            return ack
    return None


def param(m, name):
    """Read a parameter as a ground station does: drained first, up to 3 tries."""
    for _ in range(3):
        drain(m)
        m.mav.param_request_read_send(1, 1, name.encode(), -1)
        p = wait(m, "PARAM_VALUE", 2, lambda p: p.param_id == name)
        if p is not None:
            return p.param_value
    return None


def test_signing_refuses_unsigned_bad_and_replayed_packets(tmp_path):
    keyfile = tmp_path / "key.txt"
    keyfile.write_text(PASSPHRASE + "\n")
    signed, unsigned, wrong = Gcs(), Gcs(), Gcs()
    veh = VehicleProcess(tmp_path, [signed.port, unsigned.port, wrong.port], extra=["--signing-key", str(keyfile)])
    try:
        a, b, c = signed.m, unsigned.m, wrong.m
        for m in (a, b, c):
            assert m.wait_heartbeat(timeout=60) is not None
        a.setup_signing(KEY, sign_outgoing=True)
        c.setup_signing(hashlib.sha256(b"another key").digest(), sign_outgoing=True)
        hb = wait(b, "HEARTBEAT", 3)
        assert hb is not None and hb._header.incompat_flags & 1  # telemetry is signed; unsigned clients read it
        assert ask(a) is not None and ask(a).result == M.MAV_RESULT_ACCEPTED
        assert ask(b) is None  # unsigned: refused
        # Signed with the wrong key: refused (seen from the good client: nothing changed).
        c.mav.param_set_send(1, 1, b"SIM_WIND_E", 3.0, M.MAV_PARAM_TYPE_REAL32)
        b.mav.param_set_send(1, 1, b"SIM_WIND_D", 3.0, M.MAV_PARAM_TYPE_REAL32)
        assert param(a, "SIM_WIND_E") == 0.0 and param(a, "SIM_WIND_D") == 0.0

        # Replay: a signed PARAM_SET captured from the signed client, replayed later from another address.
        first = a.mav.param_set_encode(1, 1, b"SIM_WIND_N", 1.0, M.MAV_PARAM_TYPE_REAL32).pack(a.mav)
        a.port.sendto(first, next(iter(a.clients)))
        assert wait(a, "PARAM_VALUE", 2, lambda p: p.param_id == "SIM_WIND_N").param_value == 1.0
        a.mav.param_set_send(1, 1, b"SIM_WIND_N", 2.0, M.MAV_PARAM_TYPE_REAL32)
        assert wait(a, "PARAM_VALUE", 2, lambda p: p.param_id == "SIM_WIND_N").param_value == 2.0
        b.port.sendto(first, next(iter(b.clients)))  # the replay
        a.port.sendto(first, next(iter(a.clients)))  # and again from the original sender
        assert param(a, "SIM_WIND_N") == 2.0

        # The key cannot change while armed; it can on the ground (and the old key stops working).
        assert a.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0) is None
        assert wait(a, "COMMAND_ACK", 2, lambda x: x.command == M.MAV_CMD_COMPONENT_ARM_DISARM).result == 0
        new_key = hashlib.sha256(b"new key").digest()
        a.mav.setup_signing_send(1, 1, list(new_key), 0)
        assert wait(a, "STATUSTEXT", 3, lambda s: "refused while armed" in s.text) is not None
        assert ask(a) is not None
        a.mav.command_long_send(1, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 0, 0, 0, 0, 0, 0, 0)
        assert wait(a, "COMMAND_ACK", 2, lambda x: x.command == M.MAV_CMD_COMPONENT_ARM_DISARM).result == 0
        b.mav.setup_signing_send(1, 1, list(new_key), 0)  # unsigned attempt: ignored
        assert ask(a) is not None
        a.mav.setup_signing_send(1, 1, list(new_key), 0)
        a.setup_signing(new_key, sign_outgoing=True)  # the confirmation comes signed with the new key
        assert wait(a, "STATUSTEXT", 3, lambda s: "Signing: key set" in s.text) is not None
        assert ask(a) is not None
        c.setup_signing(KEY, sign_outgoing=True)  # the old key is no longer accepted
        c.mav.param_set_send(1, 1, b"SIM_WIND_E", 4.0, M.MAV_PARAM_TYPE_REAL32)
        assert param(a, "SIM_WIND_E") == 0.0
    finally:
        code = veh.stop()
        for g in (signed, unsigned, wrong):
            g.close()
    assert code == 0
    log = veh.log_path.read_text()
    saved = (tmp_path / "params.json").read_text()
    for secret in (KEY.hex(), new_key.hex(), PASSPHRASE, str(list(KEY))[1:20]):
        assert secret not in log and secret not in saved
    assert "SIGN" not in "".join(json.loads(saved))


def test_bad_key_file_is_a_clear_error(tmp_path):
    import subprocess
    import sys

    from tests.vehicle_proc import ROOT

    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "autopilot",
            "--signing-key",
            str(tmp_path / "missing"),
            "--duration",
            "1",
            "--params",
            str(tmp_path / "p.json"),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2 and "--signing-key" in p.stderr and "Traceback" not in p.stderr
