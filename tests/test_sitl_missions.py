"""Missions flown in AUTO on the nonlinear plant with the EKF in the loop: waypoints and the paper's helix."""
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
