"""What a link puts on the wire: frames re-sequenced for a second link equal pymavlink's own
packing, and a coalesced datagram holds whole frames in order, each link with its own sequence."""

import socket

from autopilot.mavlink.dialect import mavlink as M
from autopilot.mavlink.links import DATAGRAM_MAX, UdpLink

MESSAGES = [
    lambda: M.MAVLink_attitude_message(1000, 0.1, -0.2, 3.0, 0.01, 0.02, -0.03),
    lambda: M.MAVLink_param_value_message(b"CTL_TYPE", 2.0, M.MAV_PARAM_TYPE_INT32, 171, 3),
    lambda: M.MAVLink_attitude_quaternion_message(5, 1.0, 0.0, 0.0, 0.0, 0.1, 0.2, 0.3, [0.0] * 4),
    lambda: M.MAVLink_statustext_message(M.MAV_SEVERITY_INFO, b"hello", 7, 1),
    lambda: M.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3),  # trailing zeros trimmed
]


def test_a_second_link_sends_what_pymavlink_would_pack():
    a, b = UdpLink("a", "gcs", 7, 1), UdpLink("b", "gcs", 7, 1)
    try:
        a.encoder.seq = 200  # the links' sequences differ
        for k, make in enumerate(MESSAGES * 60):  # through the sequence's wrap at 255
            msg = make()
            first = a._frame(msg)
            again = b._frame(msg)
            ref = M.MAVLink(None, srcSystem=7, srcComponent=1)
            ref.seq = k % 256
            assert again == make().pack(ref)
            assert first[4] == (200 + k) % 256
    finally:
        a.close()
        b.close()


def test_coalesced_datagrams_hold_whole_frames_in_order():
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(2.0)
    link = UdpLink("out", "gcs", 3, 1, target=rx.getsockname())
    link.coalesce = True
    try:
        sent = [make() for make in MESSAGES * 40]
        for m in sent:
            link.send(m)
        link.flush()
        parser = M.MAVLink(None)
        got, datagrams = [], 0
        while len(got) < len(sent):
            data = rx.recv(65535)
            assert len(data) <= DATAGRAM_MAX
            datagrams += 1
            got += parser.parse_buffer(data) or []
            assert parser.buf_len() == 0  # no frame split across datagrams
        assert [m.get_type() for m in got] == [m.get_type() for m in sent]
        assert [m.get_seq() for m in got] == [k % 256 for k in range(len(sent))]
        assert 1 < datagrams < len(sent)
    finally:
        link.close()
        rx.close()


def test_long_statustext_chunks_reassemble_and_end_unambiguously():
    """A text over 50 bytes goes out in chunks of one id; a receiver knows the last chunk by its
    NUL padding, so a text filling its last chunk exactly is followed by an empty chunk."""
    from types import SimpleNamespace

    from autopilot.mavlink.server import MavlinkServer

    sent = []
    stub = SimpleNamespace(_st_window=(0.0, 0), _st_ident=0, vehicle=SimpleNamespace(flight_log=None))
    stub.broadcast = sent.append
    for text in ("short", "x" * 100, "y" * 120):
        MavlinkServer.statustext(stub, "info", text)
    assert [(m.id, m.chunk_seq, len(m.text)) for m in sent] == [
        (0, 0, 5),
        (1, 0, 50),
        (1, 1, 50),
        (1, 2, 0),  # the empty closing chunk
        (2, 0, 50),
        (2, 1, 50),
        (2, 2, 20),
    ]
    whole = [m.text.decode() if isinstance(m.text, bytes) else m.text for m in sent if m.id == 2]
    assert "".join(whole) == "y" * 120
