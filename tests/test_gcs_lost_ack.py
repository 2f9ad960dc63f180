"""A mission start whose COMMAND_ACK is lost (a ground station that cannot keep up with a fast vehicle drops
datagrams: the 24 h soak saw it at --speedup max) is not a failure when the vehicle then reports the mission
ACTIVE; it is still a timeout when nothing shows the mission started. The start is never sent twice.

A real in-process vehicle (tests/mavlink_fixtures.py) on a udpout link through a seeded relay
(tests/impairment.py) whose `drop` removes every COMMAND_ACK of MAV_CMD_MISSION_START, and nothing else."""
from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_tools.client import Vehicle
from gcs_tools.client.errors import TimedOut
from tests.gcs_helpers import free_port
from tests.impaired_vehicle import mission
from tests.impairment import ImpairmentRelay
from tests.mavlink_fixtures import running_vehicle

pytestmark = pytest.mark.slow

HOME = (47.397742, 8.545594, 0.0)


def mission_start_ack(direction: str, data: bytes) -> bool:
    """True for a vehicle-to-ground datagram carrying a COMMAND_ACK of MAV_CMD_MISSION_START."""
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    if direction != "down":
        return False
    return any(m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_MISSION_START
               for m in (parser.parse_buffer(data) or []))


@pytest.fixture()
def lost_acks():
    """(vehicle in-process, client, a list of the start commands the vehicle received)."""
    port = free_port()
    relay = ImpairmentRelay(port, seed=7, drop=mission_start_ack)
    starts = []

    def count_up(direction: str, data: bytes) -> bool:
        if direction == "up":
            parser = mavlink.MAVLink(None)
            parser.robust_parsing = True
            starts.extend(m for m in (parser.parse_buffer(data) or [])
                          if m.get_type() == "COMMAND_LONG" and m.command == mavlink.MAV_CMD_MISSION_START)
        return mission_start_ack(direction, data)
    relay.drop = count_up
    try:
        with running_vehicle([f"udpout:127.0.0.1:{relay.vehicle_port}"], speedup=1.0, home=HOME,
                             eta=[0, 0, 2.0, 0, 0, 0]) as rv:
            with Vehicle(f"udpin:127.0.0.1:{port}", timeout=20) as v:
                v.wait_ready(timeout=300)
                yield rv, v, starts
    finally:
        relay.close()


def test_a_started_mission_whose_ack_is_lost_counts_as_started_and_says_so(lost_acks):
    rv, v, starts = lost_acks
    v.mission.upload(mission(v.mission.home_item(), n=5))
    v.arm()
    result = v.mission.start(timeout=10)
    assert result["result"] == "ACCEPTED" and result["ack"] == "lost; MISSION_CURRENT ACTIVE seen", result
    assert len(starts) == 1                                # sent once
    with rv.lock:
        assert rv.vehicle.autopilot.mode.name == "AUTO"


def test_a_refused_start_whose_ack_is_lost_is_still_a_timeout(lost_acks):
    rv, v, starts = lost_acks
    v.mission.upload(mission(v.mission.home_item(), n=5))
    # disarmed: the vehicle refuses the start (its ACK is dropped too) and the mission never goes ACTIVE
    with pytest.raises(TimedOut, match="mission start: no COMMAND_ACK within 3 s"):
        v.mission.start(timeout=3)
    assert len(starts) == 1
    with rv.lock:
        assert rv.vehicle.autopilot.mode.name != "AUTO"
