"""The vehicle side of a newcomer's first hour, in process: a start in the water, depth targets inside the limits
(NAV_DEPTH_MAX, NAV_FLOOR_MARGIN above the floor the DVL sees), the GCS-loss failsafe on wall time when
rov-vehicle paces it, and a wiped store."""
from __future__ import annotations

import math
import time

import pytest

from autopilot.params import Params
from sim.sitl import SimulatedVehicle
from tests.sitl_helpers import aligned_vehicle, arm_in


@pytest.mark.parametrize("kwargs,words", [
    ({"eta": [0, 0, -5, 0, 0, 0]}, "above the surface"),
    ({"seafloor_depth": -1.0}, "above the surface"),
    ({"eta": [0, 0, 20, 0, 0, 0], "seafloor_depth": 10.0}, "below the sea floor"),
])
def test_a_start_out_of_the_water_is_refused_with_the_reason(kwargs, words):
    with pytest.raises(ValueError, match=words):
        SimulatedVehicle(store=None, **kwargs)


def test_guided_targets_below_the_depth_limit_or_the_sea_floor_are_refused():
    v = aligned_vehicle(depth=2.0)                 # sea floor at 50 m (the default), inside the DVL's range
    arm_in(v, "GUIDED")
    ap = v.autopilot
    assert math.isclose(ap.seafloor_depth(), 50.0, abs_tol=0.5)
    refused = v.set_target(position=(0.0, 0.0, 500.0))
    assert not refused and "NAV_DEPTH_MAX" in refused.reason
    v.params["NAV_DEPTH_MAX"] = 0                  # no rated depth: the floor still stops it
    refused = v.set_target(position=(0.0, 0.0, 500.0))
    assert not refused and "sea floor" in refused.reason
    assert not v.set_target(position=(0.0, 0.0, 49.5))          # inside NAV_FLOOR_MARGIN (1 m)
    assert v.set_target(position=(0.0, 0.0, 48.5))
    assert ap.guided.position_ned[2] == 48.5       # the last accepted target is the one flown
    v.set_mode("ALT_HOLD")
    refused = ap.set_depth_target(60.0)
    assert not refused and "sea floor" in refused.reason
    assert ap.set_depth_target(10.0)


def test_without_a_dvl_altitude_only_the_depth_limit_applies():
    v = aligned_vehicle(depth=2.0)
    v.plant.sensors["dvl"].inject("stop")
    v.run(3.0)                                     # the last altitude ages past FLOOR_READING_MAX_AGE_S
    assert v.autopilot.seafloor_depth() == math.inf
    arm_in(v, "GUIDED")
    assert v.set_target(position=(0.0, 0.0, 80.0))
    assert not v.set_target(position=(0.0, 0.0, 101.0))


def _armed_with_a_gcs(gcs_clock):
    v = SimulatedVehicle(store=None, eta=[0, 0, 2.0, 0, 0, 0], gcs_clock=gcs_clock)
    v.params["FS_GCS_TIMEOUT"] = 60.0
    v.run(5.0)
    v.gcs_heartbeat()
    arm_in(v, "ALT_HOLD")
    return v


def test_gcs_loss_counts_wall_time_when_the_vehicle_is_paced_on_it():
    # 70 s of simulated silence is a GCS lost on the simulated clock (ArduSub's), but less than a minute of
    # wall time (70 s simulate in about a second here): on wall time the vehicle keeps flying.
    on_sim = _armed_with_a_gcs(None)
    on_sim.run(70.0)
    assert not on_sim.armed
    assert any("GCS Failsafe" in e.text for e in on_sim.autopilot.drain_events())
    on_wall = _armed_with_a_gcs(time.monotonic)
    t0 = time.monotonic()
    on_wall.run(70.0)
    assert time.monotonic() - t0 < 60.0
    assert on_wall.armed and not on_wall.autopilot.failsafes.active["gcs"]


def test_gcs_loss_on_wall_time_still_acts_when_the_gcs_goes_quiet():
    v = _armed_with_a_gcs(time.monotonic)
    v.params["FS_GCS_TIMEOUT"] = 0.2
    time.sleep(0.3)                                # wall time passes, simulated time does not
    v.run(0.1)
    assert not v.armed
    assert v.autopilot.gcs_silence() > 0.2


def test_wipe_starts_on_defaults_and_says_so(tmp_path):
    p = Params(store=tmp_path)
    p["FS_GCS_TIMEOUT"] = 60.0
    p.close()
    kept = Params(store=tmp_path)
    assert kept["FS_GCS_TIMEOUT"] == 60.0 and kept["STAT_BOOTCNT"] == 2
    kept.close()
    wiped = SimulatedVehicle(store=tmp_path, wipe=True)
    assert wiped.params["FS_GCS_TIMEOUT"] == 5.0 and wiped.params["STAT_BOOTCNT"] == 1
    assert "Param store wiped: defaults" in [e.text for e in wiped.autopilot.drain_events()]
    wiped.params["FS_GCS_TIMEOUT"] = 30.0
    wiped.reboot()                                 # a MAVLink reboot keeps the values: only the start wipes
    assert wiped.params["FS_GCS_TIMEOUT"] == 30.0
    wiped.params.close()


@pytest.mark.slow
def test_a_mavlink_position_target_below_the_floor_is_refused_with_the_reason():
    from pymavlink import mavutil
    from tests.mavlink_fixtures import gcs, running_vehicle
    with running_vehicle(speedup=10.0, store=None, eta=[0, 0, 2.0, 0, 0, 0]) as rv:
        with rv.lock:
            rv.vehicle.run(5.0)
            rv.vehicle.params["NAV_DEPTH_MAX"] = 0          # only the floor the DVL sees (50 m) limits it
            arm_in(rv.vehicle, "GUIDED")
        with gcs(f"udpout:127.0.0.1:{rv.port()}") as g:
            g.mav.heartbeat_send(6, 8, 0, 0, 0)
            g.mav.set_position_target_local_ned_send(0, rv.vehicle.params["MAV_SYSID"], 1,
                                                     mavutil.mavlink.MAV_FRAME_LOCAL_NED, 0b110111111000,
                                                     0, 0, 500.0, 0, 0, 0, 0, 0, 0, 0, 0)
            deadline, texts = time.monotonic() + 10, []
            while time.monotonic() < deadline and not any("sea floor" in t for t in texts):
                m = g.recv_match(type="STATUSTEXT", blocking=True, timeout=1)
                if m is not None:
                    texts.append(m.text)
            assert any("sea floor" in t for t in texts), texts
        with rv.lock:
            assert rv.vehicle.autopilot.guided.kind != "position" or rv.vehicle.autopilot.guided.position_ned[2] < 60


def _descend(v, seconds: float, every_tick) -> float:
    """Run `seconds` calling every_tick(v) each control tick; the deepest true depth [m]."""
    deepest = [0.0]

    def hook(vehicle):
        every_tick(vehicle)
        deepest[0] = max(deepest[0], float(vehicle.truth.eta[2]))
    v.control_hooks.append(hook)
    try:
        v.run(seconds)
    finally:
        v.control_hooks.remove(hook)
    return deepest[0]


@pytest.mark.parametrize("mode", ["ALT_HOLD", "POSHOLD"])
def test_the_pilots_descent_stops_at_the_depth_limit_in_the_depth_modes(mode):
    v = aligned_vehicle(depth=2.0)
    v.params["NAV_DEPTH_MAX"] = 4.0
    arm_in(v, mode)
    v.autopilot.drain_events()
    deepest = _descend(v, 15.0, lambda veh: veh.set_pilot(z=1.0))     # stick full down
    target = v.autopilot.last_setpoint.position_ned[2]
    assert target == pytest.approx(4.0) and deepest < 4.2 and v.truth.eta[2] > 3.8
    texts = [e.text for e in v.autopilot.drain_events() if e.kind == "depth_limit"]
    assert texts == ["Depth limit: descent stopped at 4.0 m (NAV_DEPTH_MAX 4 m)"]
    # the climb is free
    _descend(v, 2.0, lambda veh: veh.set_pilot(z=-0.5))
    assert v.autopilot.last_setpoint.position_ned[2] < 3.0


def test_with_pilot_speed_dn_0_the_pilot_descends_at_pilot_speed_up():
    """ArduSub's get_pilot_speed_dn: PILOT_SPEED_DN 0 (the default) means PILOT_SPEED_UP."""
    v = aligned_vehicle(depth=2.0)
    v.params["PILOT_SPEED_UP"] = 50.0                               # 0.5 m/s
    assert v.params["PILOT_SPEED_DN"] == 0.0
    arm_in(v, "ALT_HOLD")
    start = float(v.estimate.position_ned[2])            # ALT_HOLD holds the depth it entered at
    _descend(v, 2.0, lambda veh: veh.set_pilot(z=1.0))
    assert v.autopilot.last_setpoint.position_ned[2] - start == pytest.approx(1.0, abs=0.05)


def test_a_guided_attitude_targets_descent_stops_above_the_sea_floor():
    v = aligned_vehicle(depth=3.0, seafloor_depth=8.0)
    arm_in(v, "GUIDED")
    floor = v.autopilot.seafloor_depth()
    deepest = _descend(v, 20.0, lambda veh: veh.set_target(attitude=(0.0, 0.0, 0.0), thrust=0.2))
    assert v.autopilot.guided.kind == "attitude"
    assert v.autopilot.last_setpoint.position_ned[2] <= floor - 1.0 + 0.05 and deepest < floor - 0.7
    texts = [e.text for e in v.autopilot.drain_events() if e.kind == "depth_limit"]
    assert len(texts) == 1 and "sea floor" in texts[0]


def test_a_stored_mission_beyond_the_depth_limit_is_not_loaded_at_boot(tmp_path):
    """The mission kept in the store is checked at boot as an upload is: after NAV_DEPTH_MAX was lowered below
    its waypoint, the reboot does not fly it (the store moves it aside and says so)."""
    from autopilot.mission import MavCmd, MavFrame, MissionItem
    home = MissionItem(0, MavFrame.GLOBAL, MavCmd.NAV_WAYPOINT, x=473977420, y=85455940, z=0.0)
    v = SimulatedVehicle(store=tmp_path / "store", eta=[0, 0, 2.0, 0, 0, 0])
    v.autopilot.mission.set_items([home, MissionItem.waypoint_ned(1, 1.0, 0.0, 30.0)])
    v.params["NAV_DEPTH_MAX"] = 20.0
    v.reboot()
    assert len(v.autopilot.mission) == 0
    assert "Stored mission refused by the checks, no mission" in [e.text for e in v.autopilot.drain_events()]
    v.params["NAV_DEPTH_MAX"] = 100.0
    v.autopilot.mission.set_items([home, MissionItem.waypoint_ned(1, 1.0, 0.0, 30.0)])
    v.reboot()
    assert len(v.autopilot.mission) == 2                       # within the limit it is kept across the reboot
    v.params.close()
