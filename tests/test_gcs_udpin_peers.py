"""A udpin ground station that hears new senders while it beats: pymavlink's write() walks the link's set of peers
(in our heartbeat thread) while its recv() adds each new sender (in our reader), which once killed the heartbeat
thread with "Set changed size during iteration" (make test, two vehicles on one port). A real udpin Connection on
loopback, real sockets."""
from __future__ import annotations

import socket
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_tools.client.connection import Connection, SnapshotSet
from tests.gcs_helpers import free_port


def test_a_snapshot_set_can_grow_while_it_is_walked():
    live, snap = {1, 2, 3}, SnapshotSet({1, 2, 3})
    with pytest.raises(RuntimeError, match="changed size"):
        for x in live:
            live.add(x + 10)
    for x in snap:
        snap.add(x + 10)
    assert snap == {1, 2, 3, 11, 12, 13}
    snap -= {11}
    assert isinstance(snap, SnapshotSet) and 11 not in snap


def test_the_heartbeat_survives_hundreds_of_new_senders():
    port = free_port()
    conn = Connection(f"udpin:127.0.0.1:{port}", heartbeat_hz=50, use_session=False)
    senders = []
    try:
        conn.open_link()
        assert isinstance(conn._conn.clients, SnapshotSet)
        encoder = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        frame = encoder.heartbeat_encode(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0,
                                         mavlink.MAV_STATE_ACTIVE).pack(encoder)
        for _ in range(300):                    # each a new source port: a new peer of the udpin link
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.sendto(frame, ("127.0.0.1", port))
            senders.append(s)
            time.sleep(0.001)
        time.sleep(0.5)
        beat = next(t for t in conn._threads if t.name == "gcs heartbeat")
        assert beat.is_alive()
        assert len(conn._conn.clients) > 250
    finally:
        conn.close()
        for s in senders:
            s.close()
