"""MAVLink 2 signing (pymavlink's implementation), one shared state for the whole vehicle.

With a key set, every link signs what it sends, and every packet received must carry a
valid signature, except HEARTBEAT and RADIO_STATUS (what the protocol lets through unsigned).
One ``MAVLinkSigning`` object is shared by every parser and encoder, so the timestamps seen
per (link id, system, component) are shared too: a packet replayed from another address is
as old as from the same one, and is refused. The key lives in memory only; it is never
logged, never a parameter.
"""

from __future__ import annotations

import hashlib
import time

from .dialect import mavlink as M

EPOCH_2015 = 1420070400
ALLOWED_UNSIGNED = {M.MAVLINK_MSG_ID_HEARTBEAT, M.MAVLINK_MSG_ID_RADIO_STATUS}


def _allow_unsigned(mav, msg_id: int) -> bool:
    return msg_id in ALLOWED_UNSIGNED


def now_timestamp() -> int:
    """MAVLink signing time: 10 µs units since 2015-01-01."""
    return int((max(time.time(), EPOCH_2015) - EPOCH_2015) * 100_000)


def new_state(key: bytes, initial_timestamp: int = 0) -> M.MAVLinkSigning:
    if len(key) != 32:
        raise ValueError("a MAVLink signing key is 32 bytes")
    s = M.MAVLinkSigning()
    s.secret_key = bytes(key)
    s.sign_outgoing = True
    s.allow_unsigned_callback = _allow_unsigned
    s.link_id = 0
    s.timestamp = max(now_timestamp(), int(initial_timestamp))
    return s


def read_key_file(path: str) -> bytes:
    """A key file holds 64 hex digits, or 32 raw bytes, or a passphrase (key = SHA-256 of it,
    as MAVProxy's ``signing setup PASSPHRASE``)."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as exc:
        raise ValueError(f"--signing-key {path!r}: {exc.strerror}") from None
    text = raw.strip()
    try:
        if len(text) == 64:
            return bytes.fromhex(text.decode("ascii"))
    except (UnicodeDecodeError, ValueError):
        pass
    if len(raw) == 32:
        return raw
    if not text:
        raise ValueError(f"--signing-key {path!r}: the file is empty")
    return hashlib.sha256(text).digest()
