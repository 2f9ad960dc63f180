"""A ground station beats at its rate however much it hears: a vehicle streaming 2,000 messages a second (one at
--speedup max) got a HEARTBEAT back for each of them once, since the heartbeat thread woke on every message, and
the vehicle's receive budget then dropped the ground station's commands with its heartbeats. A real udpin
Connection on loopback and a real socket streaming ATTITUDE at it and counting what comes back."""
from __future__ import annotations

import socket
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_tools.client.connection import Connection
from tests.gcs_helpers import free_port


def test_a_ground_station_hearing_2000_messages_a_second_beats_at_its_rate():
    port = free_port()
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", 0))
    vehicle.setblocking(False)
    conn = Connection(f"udpin:127.0.0.1:{port}", heartbeat_hz=2.0, use_session=False)
    try:
        conn.open_link()
        mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        beats, sent, t0 = 0, 0, time.monotonic()
        while time.monotonic() - t0 < 3.0:
            for i in range(20):                     # 2,000 a second, in bursts of 20 each 10 ms, a heartbeat in each
                msg = (mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_SUBMARINE,
                                                         mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, 0x81, 19,
                                                         mavlink.MAV_STATE_STANDBY, 3) if i == 0 else
                       mavlink.MAVLink_attitude_message(sent, 0.1, 0.2, 0.3, 0, 0, 0))
                vehicle.sendto(msg.pack(mav), ("127.0.0.1", port))
                sent += 1
            while True:
                try:
                    data = vehicle.recv(4096)
                except BlockingIOError:
                    break
                beats += sum(m.get_type() == "HEARTBEAT" for m in parser.parse_buffer(data) or [])
            time.sleep(0.01)
        assert sent > 2000
        # 2 Hz for 3 s: 6 or 7 (the first is sent before our first datagram tells the udpin link where we are)
        assert 4 <= beats <= 8, (beats, sent)
    finally:
        conn.close()
        vehicle.close()
