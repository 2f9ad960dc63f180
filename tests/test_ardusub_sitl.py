"""The real ArduSub firmware flies our plant (ArduPilot's JSON interface), scored on our truth over Zenoh.

Runs only inside ../shared/tools/ardusub/in-netns with the ArduSub SITL present (.ci/run does both), and
skips with the reason elsewhere. One world for the module (booting ArduSub takes ~45 s of simulated
time), flown in order: boot, arm in MANUAL, ALT_HOLD 5 m held 60 s in a 0.2 m/s current, ArduSub's depth
and attitude against the truth, GUIDED 5 m, an AUTO mission, then ArduSub killed and restarted.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from ardusub_world import MAVLINK, ZENOH, World, skip_reason

pytestmark = [pytest.mark.skipif(skip_reason() is not None, reason=skip_reason() or ""), pytest.mark.slow]

DEPTH = 5.0
M_PER_DEG = 111318.84502145034            # ArduPilot's LOCATION_SCALING_FACTOR_INV (1e7 / 0.0111318845)


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    w = World(tmp_path_factory.mktemp("ardusub"))
    yield w
    w.close()


@pytest.fixture(scope="module")
def sub(world):
    from gcs_tools.lab.remote import RemoteVehicle
    r = RemoteVehicle(MAVLINK, ZENOH, timeout=120.0)
    yield r
    r.close()


def true_depth(sub) -> float:
    return float(sub.truth.latest()[1][2])


def test_ardusub_boots_on_our_plant_and_arms_in_manual(world, sub):
    sub.wait_ready(120.0)             # EKF3 with GPS: ArduSub's own milestone, ~42 s
    sub.link.set_mode("MANUAL")
    sub.link.arm()
    assert sub.link.armed and sub.link.mode == "MANUAL"
    assert world.plant.poll() is None


def test_alt_hold_reaches_5_m_and_holds_it_60_s_in_a_current_on_our_truth(sub):
    sub.link.set_mode("ALT_HOLD")
    offset = sub.depth_offset()                   # ArduSub's depth zero is where it floated at boot
    target = lambda: sub.send_depth_target(DEPTH)              # noqa: E731  (streamed: ArduSub clamps the error)
    sub.wait_until(lambda: abs(true_depth(sub) - offset - DEPTH) < 0.05, 60.0, every=target, what="5 m")
    sub.run_for(10.0, every=target)               # settle
    start = sub.time_s()
    sub.run_for(60.0, every=target)
    t, rows = sub.truth.since(start)
    depth = rows[:, 2] - offset
    assert t[-1] - t[0] > 59.0 and np.abs(rows[:, 12]).max() == pytest.approx(0.2)   # in the current
    assert np.abs(depth - DEPTH).max() <= 0.2, (depth.min(), depth.max())


def test_ardusub_depth_and_attitude_agree_with_our_truth(sub):
    offsets, angles = [], []
    for _ in range(20):
        sub.run_for(0.5, every=lambda: sub.send_depth_target(DEPTH))
        e, at_p, at_a = sub.estimate_and_truth()
        offsets.append(at_p[2] - e["position"][2])
        err = np.array(e["attitude"]) - at_a[3:6]
        angles.append(np.degrees((err + math.pi) % (2 * math.pi) - math.pi))
    offsets, angles = np.array(offsets), np.array(angles)
    # depth within 5 cm once the boot offset is out; attitude within 1 deg
    assert np.abs(offsets - np.median(offsets)).max() < 0.05, offsets
    assert np.abs(angles).max() < 1.0, angles


def test_guided_to_a_point_5_m_away_arrives_within_0_3_m_on_our_truth(sub):
    sub.link.set_mode("GUIDED")
    sub.run_for(2.0)
    e, start_true, _ = sub.estimate_and_truth()
    start_true = start_true[:3]
    goal = (e["position"][0] + 5.0, e["position"][1], DEPTH)
    goal_true = start_true + np.array(goal) - np.array(e["position"])    # the EKF origin is not our origin
    sub.wait_until(lambda: math.dist(sub.estimate()["position"], goal) < 0.2, 90.0,
                   every=lambda: sub.send_position_target(*goal), what="the GUIDED goal")
    sub.run_for(10.0, every=lambda: sub.send_position_target(*goal))
    miss = float(np.linalg.norm(sub.truth.latest()[1][:3] - goal_true))
    assert miss < 0.3, miss


def test_an_auto_waypoint_mission_completes(sub):
    from gcs_tools.client import M
    from gcs_tools.waypoints import Waypoint
    sub.link.wait_for(lambda s: "GLOBAL_POSITION_INT" in s, what="GLOBAL_POSITION_INT")
    g = sub.link.latest["GLOBAL_POSITION_INT"]
    lat, lon = g.lat / 1e7, g.lon / 1e7

    def at(north, east):
        return lat + north / M_PER_DEG, lon + east / (M_PER_DEG * math.cos(math.radians(lat)))
    legs = [(4.0, 0.0), (4.0, 4.0), (0.0, 0.0)]
    items = [sub.link.home_item()] + [
        Waypoint(k + 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT, x=at(n, e)[0], y=at(n, e)[1],
                 z=-DEPTH) for k, (n, e) in enumerate(legs)]
    sub.link.mission_upload(items)
    start = sub.time_s()
    sub.link.set_mode("AUTO")
    sub.link.wait_mission_complete(timeout=120.0)
    t, rows = sub.truth.since(start)
    path = np.linalg.norm(np.diff(rows[:, :2], axis=0), axis=1).sum()
    assert path > 0.8 * (8.0 + math.hypot(4.0, 4.0)), path         # the legs were flown, on our truth
    # back where it started, within ArduSub's default waypoint radius (WPNAV_RADIUS 2 m)
    assert np.linalg.norm(rows[-1, :2] - rows[0, :2]) < 2.0
    # at the mission's depth: altitude above home is minus the true depth (home's altitude comes from GPS,
    # which SITL models at the true altitude; the barometer's zero is elsewhere)
    assert abs(rows[-1, 2] - DEPTH) < 0.3, rows[-1, 2]


def test_killing_and_restarting_ardusub_resets_our_vehicle(world, sub):
    before = sub.truth.latest()
    assert np.linalg.norm(before[1][:2]) > 1.0                # it has moved away from the start
    sub.close()
    world.kill_ardusub()
    world.start_ardusub()
    from gcs_tools.lab.remote import RemoteVehicle
    with RemoteVehicle(MAVLINK, ZENOH, timeout=120.0) as again:
        again.run_for(3.0)
        t, row = again.truth.latest()
        # the plant started over at its initial state (the origin, at rest) and drifts with the current again
        assert t < 10.0 and 0.0 < row[0] <= 0.2 * t + 0.05 and abs(row[1]) < 0.05, (t, row[:3])
        again.link.wait_ready(60.0)
        again.link.set_mode("MANUAL")
        again.link.arm()
        assert again.link.armed
    assert world.plant.poll() is None                         # our physics lived through it
    assert "vehicle reset: ArduPilot restarted" in world.plant_log_text()
