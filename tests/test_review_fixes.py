"""Regression tests for bugs found in the cross-package review (each fails without its fix)."""
from __future__ import annotations

import pytest

from autopilot.autopilot import Autopilot
from autopilot.mavlink import messages
from autopilot.params import Params, registry


def _autopilot(home=(47.0, 8.0, 0.0)) -> Autopilot:
    return Autopilot(Params(definitions=registry.collect()), home=home)


def test_home_position_reports_the_home_set_by_the_mission():
    ap = _autopilot()
    north_east = ap.origin.geo_from_ned([10.0, -5.0, 0.0])
    ap.home = north_east                  # what DO_SET_HOME in a mission does (Autopilot._mission_events)
    msg = messages.build(messages.M.MAVLINK_MSG_ID_HOME_POSITION, ap, 1.0)
    assert msg.latitude == round(north_east[0] * 1e7) and msg.longitude == round(north_east[1] * 1e7)
    assert (msg.x, msg.y, msg.z) == pytest.approx((10.0, -5.0, 0.0), abs=0.02)


def test_auto_refuses_a_mission_without_navigation_items_and_keeps_flying():
    from autopilot.mission import MissionItem
    from tests.sitl_helpers import aligned_vehicle, arm_in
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
    import math
    from autopilot.mission import MissionItem
    from tests.sitl_helpers import aligned_vehicle, arm_in
    v = aligned_vehicle(depth=3.0, align_s=8.0)
    p = v.estimate.position_ned
    v.mission.set_items([MissionItem.waypoint_ned(0, 0.0, 0.0, 0.0),
                         MissionItem.waypoint_ned(1, p[0], p[1], 3.0, hold_s=60.0, radius_m=0.5)])
    arm_in(v, "ALT_HOLD")
    assert v.autopilot.mission_start().ok and v.mode == "AUTO"
    v.run(2.0)
    assert v.autopilot.condition_yaw(90.0, 45.0, 1, False).ok       # ACCEPTED, so it must act
    v.run(6.0)
    assert abs(math.degrees(v.truth.eta[5]) - 90.0) < 5.0
