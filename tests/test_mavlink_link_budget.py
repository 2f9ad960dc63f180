"""MAV_LINK_BPS: a 50 Hz-everything request cannot flood a slow link. Telemetry streams are throttled to the
link's byte budget (on simulated time), while HEARTBEAT (1 Hz) and command ACKs still get through."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.sitl import SimulatedVehicle
from tests.mavlink_fixtures import Out, polled_endpoint

M = mavlink


def _flooded_link(bps: int, sim_s: float = 20.0):
    """Bytes received per simulated second, heartbeats seen and whether a command was ACKed, on a link whose
    ground station asked for every stream at 50 Hz, with MAV_LINK_BPS = bps."""
    v = SimulatedVehicle()
    v.params["MAV_LINK_BPS"] = bps
    ep, s = polled_endpoint(v, rcvbuf=1 << 21)
    out = Out()
    mav = M.MAVLink(out, 255, 190)
    parser = M.MAVLink(None)
    address = ep.links[0].local_address

    def send(msg):
        mav.send(msg)
        s.sendto(out.frames.pop(), address)

    received, heartbeats, acks, kinds = 0, 0, 0, {}
    try:
        send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
        send(M.MAVLink_request_data_stream_message(1, 1, M.MAV_DATA_STREAM_ALL, 50, 1))
        v.run(1.0)
        t0 = v.time_s
        while v.time_s < t0 + sim_s:
            if int(v.time_s * 50) % 100 == 0:           # a command every 2 s of simulated time
                send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                                                    0, 1, 0, 0, 0, 0, 0, 0))
            v.run(0.02)
            while True:
                try:
                    data = s.recv(65535)
                except BlockingIOError:
                    break
                received += len(data)
                for m in parser.parse_buffer(data) or []:
                    kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
                    heartbeats += m.get_type() == "HEARTBEAT"
                    acks += m.get_type() == "COMMAND_ACK"
        return received / sim_s, heartbeats, acks, ep.budgets[ep.links[0]].throttled, kinds
    finally:
        s.close(), ep.close()


def test_a_9600_baud_budget_throttles_streams_but_heartbeat_and_acks_get_through():
    free_bps, free_beats, free_acks, free_throttled, free_kinds = _flooded_link(0)
    capped_bps, beats, acks, throttled, kinds = _flooded_link(960)        # 9600 baud, 8N1: 960 bytes/s
    print(f"\n50 Hz everything: {free_bps:.0f} B/s uncapped, {capped_bps:.0f} B/s with MAV_LINK_BPS 960")
    print("messages in 20 s (uncapped, capped):", {k: (n, kinds.get(k, 0)) for k, n in sorted(free_kinds.items())})
    assert free_throttled == 0 and free_bps > 10 * 960         # the request does flood an uncapped link
    assert throttled > 0
    assert capped_bps <= 960 * 1.1                              # within the budget (plus the 1 s burst)
    assert capped_bps > 960 * 0.5                               # and the budget is used, not starved
    assert beats >= 19 and free_beats >= 19                     # 1 Hz HEARTBEAT over 20 s either way
    assert acks >= 9 and acks == free_acks                      # every command answered
    # every stream slows down, none starves (each gets its turn for the budget's bytes)
    streamed = {k for k, n in free_kinds.items() if n >= 100}
    assert streamed and all(kinds.get(k, 0) >= 5 for k in streamed), kinds
