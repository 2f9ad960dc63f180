"""A ground station's reader that stalls (a loaded machine) keeps a burst of datagrams instead of losing them:
the udpin socket's receive buffer holds seconds of a fast vehicle's stream (connection.RECEIVE_BUFFER_BYTES),
not Linux's default few hundred datagrams. A real udpin Connection on loopback and a real sending socket."""
from __future__ import annotations

import socket
import threading
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_tools.client.connection import Connection
from tests.gcs_helpers import free_port

BURST = 3000          # 1.5 s of a vehicle at --speedup max


def test_a_stalled_reader_loses_none_of_a_burst_of_3000_datagrams():
    port = free_port()
    gate, got = threading.Event(), []

    def tap(msg):
        got.append(msg)
        gate.wait(20)               # the reader stalls on the first message until the burst is queued

    conn = Connection(f"udpin:127.0.0.1:{port}", beat=False, use_session=False, tap=tap)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        conn.open_link()
        granted = conn._conn.port.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        if granted < 2 * 1024 * 1024:
            pytest.skip(f"this kernel holds a non-root socket's receive buffer to {granted} bytes "
                        "(net.core.rmem_max): too small for the burst")
        mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        frame = lambda i: mav.attitude_encode(i, 0.1, 0.2, 0.3, 0, 0, 0).pack(mav)   # noqa: E731
        sender.sendto(frame(0), ("127.0.0.1", port))
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:
            time.sleep(0.01)
        assert got, "the reader never read the first datagram"
        for i in range(1, BURST + 1):
            sender.sendto(frame(i), ("127.0.0.1", port))
        gate.set()
        deadline = time.monotonic() + 20
        while len(got) < BURST + 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(got) == BURST + 1
        assert [m.time_boot_ms for m in got] == list(range(BURST + 1))
    finally:
        gate.set()
        sender.close()
        conn.close()
