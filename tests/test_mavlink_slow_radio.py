"""A 9600-baud telemetry radio: the impairment relay (tests/impairment.py) carries at most 960 bytes/s each way
(8N1), a real rov-vehicle has MAV_LINK_BPS 960 to match, and the gcs_tools client asks for every stream at 50 Hz.
The streams are throttled to the budget, all together (each takes its turn), so the radio's queue stays short:
HEARTBEAT keeps coming at 1 Hz and every command is acknowledged within a second or two, where an uncapped vehicle
would queue ~30 kB/s into the radio and its ACKs would wait behind minutes of telemetry.
"""
from __future__ import annotations

import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_tools.client import Vehicle
from tests.impaired_vehicle import ImpairedVehicle

pytestmark = pytest.mark.slow

RADIO_BPS = 960           # 9600 baud, 8N1
WINDOW_S = 20.0


def test_a_9600_baud_radio_throttles_streams_but_heartbeat_and_command_acks_get_through(tmp_path):
    parm = tmp_path / "radio.parm"
    parm.write_text(f"MAV_LINK_BPS {RADIO_BPS}\n")
    tlog = tmp_path / "radio.tlog"
    with ImpairedVehicle(tmp_path, bandwidth_bps=RADIO_BPS, extra=("--params", str(parm))) as iv:
        with Vehicle(iv.url(), timeout=300, tlog=tlog) as v:
            v.wait_ready(timeout=300)
            v._send(lambda mav: mav.request_data_stream_send(v.target_system, v.target_component,
                                                             mavlink.MAV_DATA_STREAM_ALL, 50, 1))
            time.sleep(2.0)                                   # the 1 s burst of budget drains
            t0 = time.time()
            round_trips, tries = [], []
            while time.time() < t0 + WINDOW_S:
                sent = time.monotonic()
                r = v.command(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1, name="capabilities", timeout=10)
                round_trips.append(time.monotonic() - sent)
                tries.append(r["tries"])
                time.sleep(max(0.0, 2.0 - round_trips[-1]))
            t1 = time.time()
    counts: dict[str, int] = {}
    received = 0
    log = mavutil.mavlink_connection(str(tlog))
    while (m := log.recv_match()) is not None:
        if t0 <= m._timestamp <= t1 and m.get_type() != "BAD_DATA":
            counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
            received += len(m.get_msgbuf())
    span = t1 - t0
    print(f"\n9600-baud radio, MAV_LINK_BPS {RADIO_BPS}, every stream asked at 50 Hz: {received / span:.0f} B/s "
          f"received, HEARTBEAT {counts.get('HEARTBEAT', 0) / span:.2f} Hz, ATTITUDE {counts.get('ATTITUDE', 0) / span:.1f} Hz, "
          f"{len(round_trips)} commands ACKed, round trip max {max(round_trips):.2f} s, tries {max(tries)} at most")
    assert counts.get("HEARTBEAT", 0) >= int(span) - 1                  # 1 Hz all along
    assert max(round_trips) < 2.5                                       # the radio's queue stays short
    # every stream throttled from the 50 Hz asked, and none starved: each takes its turn for the bytes
    streams = {k: n / span for k, n in counts.items() if k not in ("HEARTBEAT", "COMMAND_ACK", "AUTOPILOT_VERSION")}
    assert all(0.5 <= hz < 10 for hz in streams.values()), streams
    assert {"ATTITUDE", "LOCAL_POSITION_NED", "SYS_STATUS", "GLOBAL_POSITION_INT"} <= set(streams)
    assert received / span <= RADIO_BPS * 1.05
