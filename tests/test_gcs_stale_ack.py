"""A MISSION_ACK ACCEPTED of an earlier upload that reaches the ground station late (a datagram duplicated or
delayed on the way: seen in tests/test_mavlink_lossy.py at 2 % duplication, where an upload "succeeded" before the
vehicle had asked for a single item) is not taken for the answer to the upload under way.

A real in-process vehicle (tests/mavlink_fixtures.py) on a udpout link through a relay (tests/impairment.py) whose
`drop` filter drops nothing: it keeps a copy of the vehicle's first MISSION_ACK and sends it to the ground station
again when the next upload's MISSION_COUNT goes up, as a late duplicate of that datagram."""
from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink.mission_protocol import message_from_item
from gcs_tools import waypoints
from gcs_tools.client import Vehicle
from tests.gcs_helpers import free_port
from tests.impaired_vehicle import mission, same_items
from tests.impairment import ImpairmentRelay
from tests.mavlink_fixtures import running_vehicle

pytestmark = pytest.mark.slow

HOME = (47.397742, 8.545594, 0.0)


class ReplayFirstAck:
    """A relay `drop` filter that drops nothing: the first MISSION_ACK ACCEPTED going down is kept, and sent down
    again once when a later MISSION_COUNT goes up."""

    def __init__(self):
        self.relay, self.ack, self.replayed = None, None, 0

    def __call__(self, direction: str, data: bytes) -> bool:
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        kinds = [m.get_type() for m in (parser.parse_buffer(data) or [])]
        if direction == "down" and self.ack is None and "MISSION_ACK" in kinds:
            self.ack = data
        elif direction == "up" and self.ack is not None and not self.replayed and "MISSION_COUNT" in kinds:
            self.relay.gcs_side.sendto(self.ack, self.relay.gcs_address)
            self.replayed += 1
        return False


def test_a_late_accept_of_the_previous_upload_is_not_taken_for_the_next_ones():
    port = free_port()
    replay = ReplayFirstAck()
    relay = ImpairmentRelay(port, seed=11, drop=replay)
    replay.relay = relay
    try:
        with running_vehicle([f"udpout:127.0.0.1:{relay.vehicle_port}"], speedup=1.0, home=HOME,
                             eta=[0, 0, 2.0, 0, 0, 0]) as rv:
            with Vehicle(f"udpin:127.0.0.1:{port}", timeout=20) as v:
                old = mission(v.mission.home_item(), offset=-10.0, n=5)
                v.mission.upload(old)
                assert replay.ack is not None and not replay.replayed
                new = mission(v.mission.home_item(), offset=30.0, n=20)
                result = v.mission.upload(new)
                assert replay.replayed == 1                  # the old ACCEPTED did come back during this upload
                with rv.lock:
                    items = rv.vehicle.mission.items
                held = [waypoints.from_message(message_from_item(i, 255, 190, True, -1)) for i in items]
                assert result["items"] == 20 and same_items(held, new)   # answered only once the vehicle had it
    finally:
        relay.close()
