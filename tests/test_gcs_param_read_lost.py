"""`rov-gcs param get/set` of a parameter whose first requests are lost: ArduPilot answers an unknown name with
silence, so the client asks again every second until its timeout (as for PARAM_SET) before it calls the name unknown.
With three tries it reported a known parameter unknown about one time in eight at 30 % loss each way (CI,
tests/test_mavlink_lossy.py). A real vehicle behind the impairment relay, which loses the first four reads."""
from __future__ import annotations

import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_tools.client import Vehicle
from gcs_tools.client.errors import BadInput
from tests.gcs_helpers import free_port
from tests.impairment import ImpairmentRelay
from tests.mavlink_fixtures import running_vehicle

pytestmark = pytest.mark.slow


def test_a_read_whose_first_four_requests_are_lost_still_gets_the_value():
    port = free_port()
    lost = []

    def first_four_reads(direction: str, data: bytes) -> bool:
        if direction != "up" or len(lost) >= 4:
            return False
        parser = mavlink.MAVLink(None)
        parser.robust_parsing = True
        if any(m.get_type() == "PARAM_REQUEST_READ" for m in (parser.parse_buffer(data) or [])):
            lost.append(data)
            return True
        return False
    relay = ImpairmentRelay(port, seed=3, drop=first_four_reads)
    try:
        with running_vehicle([f"udpout:127.0.0.1:{relay.vehicle_port}"], speedup=1.0) as rv:
            with Vehicle(f"udpin:127.0.0.1:{port}", timeout=20) as v:
                v.wait_ready(timeout=300)
                with rv.lock:
                    held = rv.vehicle.params["WPNAV_SPEED"]
                assert v.param_get("WPNAV_SPEED", timeout=10) == pytest.approx(held)
                assert len(lost) == 4
                t0 = time.monotonic()
                with pytest.raises(BadInput, match="unknown parameter NO_SUCH_PARAM .*in 3 s"):
                    v.param_get("NO_SUCH_PARAM", timeout=3)
                assert time.monotonic() - t0 >= 2.9          # the whole timeout, not three short tries
    finally:
        relay.close()
