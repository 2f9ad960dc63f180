"""Ground-station flows through a seeded impairment relay (tests/impairment.py): 10 % loss each way,
100 +- 50 ms delay (so reordering) and 2 % duplication, between a real rov-vehicle and the real client."""
from __future__ import annotations

import numpy as np
import pytest

from gcs_tools.client import Vehicle
from sim.sitl import SimulatedVehicle
from tests.gcs_helpers import free_port, start_vehicle, stop_vehicle
from tests.impairment import ImpairmentRelay

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def impaired(tmp_path_factory):
    gcs_port = free_port()
    relay = ImpairmentRelay(gcs_port, loss=0.10, delay_s=0.10, jitter_s=0.05, dup=0.02, seed=16)
    proc = start_vehicle(tmp_path_factory.mktemp("vehicle") / "store", relay.vehicle_port, "--no-zenoh", "-w",
                         speedup=1)
    try:
        with Vehicle(f"udpin:127.0.0.1:{gcs_port}", timeout=300) as v:
            v.wait_ready(timeout=300)
            v.timeout = 60
            yield v, relay
    finally:
        stop_vehicle(proc)
        relay.close()


def test_the_full_parameter_list_arrives_complete_and_correct_through_loss_delay_and_duplication(impaired):
    v, relay = impaired
    expected = dict(SimulatedVehicle().params.items())           # a fresh store holds the defaults
    got = v.param.fetch()
    assert set(got) == set(expected)
    wrong = {name: (value, expected[name]) for name, (value, _type) in got.items()
             if not name.startswith("STAT_")                    # boot count and run time: counters
             and value != pytest.approx(float(np.float32(expected[name])), rel=1e-6, abs=1e-6)}
    assert not wrong
    # The fetch really crossed a lossy link (duplicates are seeded too, but how many datagrams a fetch takes depends
    # on how the vehicle batches its frames, so a short fetch may meet none).
    assert relay.counts["dropped"] > 0



def test_a_parameter_set_through_loss_is_echoed_and_the_store_holds_it(impaired):
    v, _ = impaired
    v.param.set("PSC_VELZ_IMAX", 1.5)
    assert v.param.get("PSC_VELZ_IMAX") == pytest.approx(1.5)
