"""SITL fault injection through SIM_* parameters (ArduPilot SITL's way): in the vehicle's parameter list, set
over MAVLink like any parameter, and felt by the plant: a failed thruster, a sensor stopped or biased, a leak."""
from __future__ import annotations

import time

import numpy as np
import pytest

from sim.sitl import SimulatedVehicle, faults
from tests.mavlink_fixtures import gcs, running_vehicle
from tests.sitl_helpers import aligned_vehicle, arm_in


def test_the_sim_parameters_are_in_the_vehicle_list_and_documented():
    v = SimulatedVehicle(store=None)
    assert set(faults.NAMES) <= set(v.params.names())
    assert all(v.params[n] == faults.DEFAULTS[n] for n in faults.NAMES) and v.faults.active() == {}
    assert faults.main(["--check"]) == 0            # docs/sim_parameters.md is what the module generates
    assert all(f"`{n}`" in faults.DOCS_PATH.read_text() for n in faults.NAMES)


def test_a_failed_thruster_gives_a_fraction_of_its_thrust():
    v = aligned_vehicle(depth=5.0)
    arm_in(v, "ALT_HOLD")
    v.set_pilot(x=0.8)                              # surge: every horizontal thruster works
    v.run(1.0)
    working = np.abs(v.plant.thrust_n)
    assert working[0] > 5.0
    v.params["SIM_ENGINE_FAIL"] = 0b1               # thruster 1 dead
    v.params["SIM_ENGINE_MUL"] = 0.0
    v.run(1.0)
    failed = np.abs(v.plant.thrust_n)
    assert failed[0] < 0.05 * working[0] and failed[1] > 5.0
    v.params["SIM_ENGINE_MUL"] = 1.0                # healthy again
    v.run(1.0)
    assert np.abs(v.plant.thrust_n)[0] > 5.0


def test_sensor_dropouts_and_biases_reach_the_autopilot():
    v = aligned_vehicle(depth=5.0)
    depth_before = v.estimate.position_ned[2]
    v.params["SIM_DVL_DISABLE"] = 1
    v.params["SIM_DEPTH_BIAS"] = 2.0
    v.run(3.0)
    assert v.autopilot.sensor_age("DvlSample") > 2.5
    assert v.estimate.position_ned[2] - depth_before > 1.5       # the EKF follows the biased depth
    assert abs(v.truth.eta[2] - 5.0) < 0.5                       # while the vehicle itself did not move
    v.params["SIM_DVL_DISABLE"] = 0
    v.params["SIM_GPS_DISABLE"] = 1
    v.run(2.0)
    assert v.autopilot.sensor_age("DvlSample") < 0.5 and v.autopilot.sensor_age("PositionFix") > 1.5


@pytest.mark.slow
def test_a_leak_set_over_mavlink_trips_the_leak_failsafe():
    with running_vehicle(speedup=10.0, store=None, eta=[0, 0, 3.0, 0, 0, 0]) as rv:
        with gcs(f"udpout:127.0.0.1:{rv.port()}") as g:
            g.mav.heartbeat_send(6, 8, 0, 0, 0)
            g.mav.param_set_send(rv.vehicle.params["MAV_SYSID"], 1, b"SIM_LEAK", 1.0,
                                 9)                         # REAL32 on the wire, as pymavlink/MAVProxy send
            echo = g.recv_match(type="PARAM_VALUE", condition="PARAM_VALUE.param_id=='SIM_LEAK'", blocking=True,
                                timeout=10)
            assert echo is not None and echo.param_value == 1.0
            deadline, texts = time.monotonic() + 10, []
            while time.monotonic() < deadline and not any("Leak Detected" in t for t in texts):
                m = g.recv_match(type="STATUSTEXT", blocking=True, timeout=1)
                if m is not None:
                    texts.append(m.text)
            assert any("Leak Detected" in t for t in texts), texts
        with rv.lock:
            assert rv.vehicle.plant.leaking and rv.vehicle.autopilot.leak


def test_faults_stay_set_across_a_reboot(tmp_path):
    v = SimulatedVehicle(store=tmp_path)
    v.params["SIM_LEAK"] = 1
    v.reboot()
    assert v.plant.leaking and v.faults.active() == {"SIM_LEAK": 1}
    v.params["SIM_LEAK"] = 0
    assert not v.plant.leaking
    v.params.close()
