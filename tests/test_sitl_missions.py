"""Missions flown in AUTO on the nonlinear plant with the EKF in the loop: waypoints, the paper's helix,
CONDITION_YAW, and the refusal of a mission with nothing to navigate to."""
from __future__ import annotations

import math

import numpy as np

from autopilot.mission import MissionItem
from tests.sitl_helpers import aligned_vehicle, arm_in, record

HOME = MissionItem.waypoint_ned(0, 0.0, 0.0, 0.0)


def test_waypoint_mission_completes_in_order():
    v = aligned_vehicle(depth=2.0, current=(0.1, 0.0, 0.0))
    wps = [(5.0, 0.0, 3.0), (5.0, 5.0, 4.0), (0.0, 5.0, 3.0)]
    v.mission.set_items([HOME] + [MissionItem.waypoint_ned(i + 1, *wp, radius_m=0.5) for i, wp in enumerate(wps)])
    arm_in(v, "GUIDED")
    assert v.autopilot.mission_start().ok
    assert v.mode == "AUTO"
    reached = []

    def done(vehicle):
        reached.extend(e.data["seq"] for e in vehicle.autopilot.drain_events() if e.kind == "mission_reached")
        return vehicle.autopilot.runner.complete
    assert v.run(180.0, until=done), f"mission did not complete; reached {reached}"
    assert reached == [1, 2, 3]
    assert np.linalg.norm(v.truth.eta[:3] - wps[-1]) < 0.6


def test_helix_tracked_under_current():
    """A smaller helix than the paper's (radius 5 m, 1 m per turn, 1.5 turns), RMS error < 0.3 m under current."""
    v = aligned_vehicle(depth=2.0, current=(0.2, 0.1, 0.0))
    centre, radius = (5.0, 0.0), 5.0
    v.mission.set_items([HOME,
                         MissionItem.waypoint_ned(1, centre[0] - radius, centre[1], 2.0, radius_m=0.3),
                         MissionItem.helix_ned(2, centre[0], centre[1], 3.5, radius_m=radius, turns=1.5)])
    arm_in(v, "GUIDED")
    assert v.autopilot.mission_start().ok
    assert v.run(60.0, until=lambda veh: veh.autopilot.runner.current == 2)
    v.run(2.0)
    errors = []

    def sample(vehicle):
        ref = vehicle.autopilot.position_target.position_ned
        errors.append(vehicle.truth.eta[:3] - ref)
    rec = record(v, 20.0, every_tick=sample)
    err = np.array(errors)
    rms = np.sqrt(np.mean(np.sum(err ** 2, axis=1)))
    radial = np.hypot(rec["eta"][:, 0] - centre[0], rec["eta"][:, 1] - centre[1])
    assert rms < 0.3, f"helix RMS error {rms:.3f} m"
    assert abs(np.mean(radial) - radius) < 0.3
    assert rec["eta"][-1, 2] > rec["eta"][0, 2] + 0.2        # descending along the helix


def test_auto_refuses_a_mission_without_navigation_items_and_keeps_flying():
    v = aligned_vehicle(depth=3.0, align_s=8.0)
    home = MissionItem(seq=0, frame=0, command=16, x=0.0, y=0.0, z=0.0)
    speed_only = MissionItem(seq=1, frame=1, command=178, param1=0.0, param2=1.0, param3=-1.0)   # DO_CHANGE_SPEED
    v.mission.set_items([home, speed_only])
    arm_in(v, "ALT_HOLD")
    r = v.set_mode("AUTO")
    assert not r.ok and "navigation" in r.reason
    assert v.mode == "ALT_HOLD"
    v.run(0.5)                            # the control loop must not meet a half-entered AUTO
    assert v.mode == "ALT_HOLD" and v.armed


def test_condition_yaw_command_turns_the_vehicle_in_auto():
    v = aligned_vehicle(depth=3.0, align_s=8.0)
    p = v.estimate.position_ned
    v.mission.set_items([HOME, MissionItem.waypoint_ned(1, p[0], p[1], 3.0, hold_s=60.0, radius_m=0.5)])
    arm_in(v, "ALT_HOLD")
    assert v.autopilot.mission_start().ok and v.mode == "AUTO"
    v.run(2.0)
    assert v.autopilot.condition_yaw(90.0, 45.0, 1, False).ok       # ACCEPTED, so it must act
    v.run(6.0)
    assert abs(math.degrees(v.truth.eta[5]) - 90.0) < 5.0
