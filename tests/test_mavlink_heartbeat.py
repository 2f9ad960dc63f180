"""The vehicle stays discoverable: HEARTBEAT at 1 Hz on every link whatever a peer asks (issue 16).

A hostile peer sends SET_MESSAGE_INTERVAL(HEARTBEAT, -1 / slower) and REQUEST_DATA_STREAM(ALL, stop) on a link;
a ground station that connects next on that link must still see the vehicle's HEARTBEAT, and can ask for the
other streams again. Real UDP on 127.0.0.1, real pymavlink peers.
"""
from __future__ import annotations

import time

from pymavlink import mavutil

from autopilot.mavlink.streams import StreamScheduler
from tests.mavlink_fixtures import command, gcs, hello, running_vehicle, wait_for

M = mavutil.mavlink
HB = M.MAVLINK_MSG_ID_HEARTBEAT


def test_scheduler_refuses_to_stop_or_slow_the_heartbeat_but_allows_faster():
    s = StreamScheduler({HB, M.MAVLINK_MSG_ID_ATTITUDE})
    assert not s.set_interval_us(HB, -1, 0.0) and s.interval_us(HB) == 1_000_000
    assert not s.set_interval_us(HB, 5_000_000, 0.0) and s.interval_us(HB) == 1_000_000
    assert s.set_interval_us(HB, 200_000, 0.0) and s.interval_us(HB) == 200_000     # faster is fine
    assert s.set_interval_us(HB, 0, 0.0) and s.interval_us(HB) == 1_000_000         # default again
    assert s.set_group_rate(M.MAV_DATA_STREAM_ALL, 0.0, False, 0.0)
    assert s.interval_us(HB) == 1_000_000 and s.interval_us(M.MAVLINK_MSG_ID_ATTITUDE) == -1


def test_after_a_hostile_burst_a_new_ground_station_still_finds_the_vehicle():
    with running_vehicle(speedup=10.0) as rv:
        url = f"udpout:127.0.0.1:{rv.port()}"
        with gcs(url, source_system=77) as hostile:
            hello(hostile)
            ack = command(hostile, M.MAV_CMD_SET_MESSAGE_INTERVAL, HB, -1)
            assert ack is not None and ack.result == M.MAV_RESULT_DENIED
            text = wait_for(hostile, "STATUSTEXT", lambda m: "HEARTBEAT" in m.text, timeout=5)
            assert text is not None, "the refusal's reason is said in a STATUSTEXT"
            ack = command(hostile, M.MAV_CMD_SET_MESSAGE_INTERVAL, HB, 10_000_000)
            assert ack is not None and ack.result == M.MAV_RESULT_DENIED
            for _ in range(200):                      # a burst of valid-but-hostile stream requests
                hostile.mav.request_data_stream_send(hostile.target_system, 1, M.MAV_DATA_STREAM_ALL, 0, 0)
                hostile.mav.command_long_send(hostile.target_system, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
                                              HB, -1, 0, 0, 0, 0, 0)
            time.sleep(0.5)
        with gcs(url) as newcomer:          # connects next on the same link
            hb = hello(newcomer, timeout=10)
            assert hb.type == M.MAV_TYPE_SUBMARINE
            # Heartbeats keep coming at 1 Hz of simulated time (10 per wall second at 10x).
            t0 = time.monotonic()
            beats = sum(1 for _ in range(400) if newcomer.recv_match(type="HEARTBEAT", blocking=True, timeout=0.05)
                        and time.monotonic() - t0 < 2.0)
            assert beats >= 5, f"only {beats} heartbeats in ~2 s of wall time at 10x"
            # The other streams were stopped; the newcomer asks for them again and gets them.
            newcomer.mav.request_data_stream_send(newcomer.target_system, 1, M.MAV_DATA_STREAM_ALL, 4, 1)
            assert wait_for(newcomer, "ATTITUDE", timeout=5) is not None
