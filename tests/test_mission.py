"""Missions: validation of uploads, and the runner's logic flown by a kinematic follower.

The follower integrates the reference itself (estimate = reference, or a first-order lag behind it):
this checks sequencing, timing and the shape of the reference; the closed-loop test with the plant
and the EKF is the lead's (tests/test_sitl_*).
"""
import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from autopilot.geo import GeoOrigin
from autopilot.mission import MavCmd, MavFrame, Mission, MissionError, MissionItem, MissionRunner
from autopilot.params import Params

HOME = MissionItem(0, MavFrame.GLOBAL, MavCmd.NAV_WAYPOINT, x=0, y=0, z=0.0)
WP = MissionItem.waypoint_ned
ACT = MissionItem.action


def params(**values):
    p = Params()
    for k, v in values.items():
        p[k] = v
    return p


def renumber(items):
    return [replace(it, seq=i) for i, it in enumerate(items)]


class Follower:
    """A kinematic vehicle: its estimate is the reference (tau = 0) or lags it by a first-order lag."""

    def __init__(self, position, yaw=0.0, tau=0.0):
        self.position_ned = np.array(position, dtype=float)
        self.velocity_ned = np.zeros(3)
        self.euler = np.array([0.0, 0.0, yaw])
        self.tau = tau

    def follow(self, ref, dt):
        if self.tau == 0.0:
            new = ref.position_ned.copy()
        else:
            new = self.position_ned + (ref.position_ned - self.position_ned) * (1.0 - math.exp(-dt / self.tau))
        self.velocity_ned = (new - self.position_ned) / dt
        self.position_ned = new
        if math.isfinite(ref.yaw):
            self.euler = np.array([0.0, 0.0, ref.yaw])


def fly(runner, vehicle, t_end, dt=0.05, t0=0.0, until_complete=True):
    """Run the runner against the follower; returns (times, references, [(t, event), ...])."""
    runner.start(t0, vehicle)
    times, refs, events = [], [], []
    t = t0
    while t < t_end - 1e-9:
        t = round(t + dt, 9)
        ref = runner.update(t, vehicle)
        vehicle.follow(ref, dt)
        times.append(t)
        refs.append(ref)
        events += [(t, e) for e in runner.drain_events()]
        if until_complete and runner.complete:
            break
    return np.array(times), refs, events


def mission_of(items, origin=None):
    m = Mission(origin)
    m.set_items(renumber([HOME] + list(items)))
    return m


# ---------------------------------------------------------------- validation

GOOD = renumber([HOME, WP(1, 5.0, 0.0, 2.0), WP(2, 5.0, 5.0, 3.0, hold_s=2.0)])


def _bad(index, **changes):
    items = list(GOOD)
    items[index] = replace(items[index], **changes)
    return items


BAD_UPLOADS = {
    "unknown command": (_bad(1, command=mavlink.MAV_CMD_DO_JUMP), "command 177 is not supported"),
    "bad frame": (_bad(1, frame=mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT), "frame 10 is not supported"),
    "nan z": (_bad(2, z=math.nan), "item 2: z"),
    "nan hold time": (_bad(2, param1=math.nan), "item 2: param1 is nan"),
    "inf param": (_bad(1, param4=math.inf), "item 1: param4 is inf"),
    "above surface local": (_bad(1, z=-0.5), "item 1: down -0.5 m is above the surface"),
    "above surface relative": (_bad(1, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT, x=473977420, y=85455940, z=1.0),
                               "item 1: altitude 1.0 m is above the surface"),
    "above surface absolute": (_bad(1, frame=MavFrame.GLOBAL_INT, x=473977420, y=85455940, z=2.0),
                               "item 1: altitude 2.0 m above MSL is above the surface"),
    "latitude out of range": (_bad(1, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT, x=950000000, y=0, z=-1.0),
                              "item 1: latitude"),
    "hole in sequence": (_bad(2, seq=3), "item 2: seq 3 out of order"),
    "repeat in sequence": (_bad(2, seq=1), "item 2: seq 1 out of order"),
    "fence item": (_bad(1, mission_type=mavlink.MAV_MISSION_TYPE_FENCE), "fence / rally"),
    "negative hold": (_bad(2, param1=-1.0), "hold time -1.0 s is negative"),
    "negative radius": (_bad(2, param2=-1.0), "acceptance radius"),
    "place in MISSION frame": (_bad(1, frame=MavFrame.MISSION), "needs a place"),
    "turns zero": (_bad(1, command=MavCmd.NAV_LOITER_TURNS, param1=0.0, param3=2.0), "turns 0.0 must be > 0"),
    "radius zero": (_bad(1, command=MavCmd.NAV_LOITER_TURNS, param1=1.0, param3=0.0), "radius 0"),
    "yaw direction": (_bad(1, frame=MavFrame.MISSION, command=MavCmd.CONDITION_YAW, param1=90.0, param3=2.0),
                      "direction 2.0"),
    "yaw angle": (_bad(1, frame=MavFrame.MISSION, command=MavCmd.CONDITION_YAW, param1=400.0), "outside 0..360"),
    "speed zero": (_bad(1, frame=MavFrame.MISSION, command=MavCmd.DO_CHANGE_SPEED, param1=1.0, param2=0.0),
                   "speed 0.0 m/s"),
    "time of day delay": (_bad(1, frame=MavFrame.MISSION, command=MavCmd.NAV_DELAY, param1=-1.0), "time of day"),
    "not an item": (GOOD[:2] + [("not", "an", "item")], "not a MissionItem"),
}


@pytest.mark.parametrize("name", list(BAD_UPLOADS))
def test_bad_upload_refused_with_reason_and_nothing_changes(name):
    items, reason = BAD_UPLOADS[name]
    m = Mission(GeoOrigin(47.397742, 8.545594, 0.0))
    m.set_items(GOOD)
    m.set_current(2)
    before = (m.items, m.current, m.changed, m.revision)
    with pytest.raises(MissionError, match=None) as err:
        m.set_items(items)
    assert reason in str(err.value)
    assert isinstance(err.value, ValueError)
    assert (m.items, m.current, m.changed, m.revision) == before


def test_refusal_codes_and_every_problem_listed():
    m = Mission()
    items = _bad(2, seq=3)
    items[1] = replace(items[1], frame=99)
    with pytest.raises(MissionError) as err:
        m.set_items(items)
    assert "item 1: frame 99" in err.value.reason and "item 2: seq 3" in err.value.reason
    assert err.value.result == mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    with pytest.raises(MissionError) as err:
        m.set_items(_bad(2, seq=5))
    assert err.value.result == mavlink.MAV_MISSION_INVALID_SEQUENCE
    assert m.items == ()


def test_accepted_mission_counts_changes_and_qgc_nan_yaw_is_fine():
    m = Mission()
    items = _bad(1, param4=math.nan)          # QGroundControl sends NaN yaw in waypoints
    m.set_items(items)
    assert m.items == tuple(items) and m.current == 1 and m.changed == 1
    m.set_current(2)
    assert m.current == 2 and m.changed == 2
    for bad in (3, -1, 1.0, True):
        with pytest.raises(MissionError):
            m.set_current(bad)
    assert m.current == 2 and m.changed == 2
    m.clear()
    assert m.items == () and m.current == 0 and m.changed == 3
    assert m.flyable_reason() is not None


def test_start_refused_with_reason():
    runner = MissionRunner(Mission(), params())
    with pytest.raises(ValueError, match="nothing beyond home"):
        runner.start(0.0, Follower([0, 0, 1]))
    m = mission_of([ACT(1, MavCmd.DO_CHANGE_SPEED, 1.0, 0.3)])
    with pytest.raises(ValueError, match="no navigation command"):
        MissionRunner(m, params()).start(0.0, Follower([0, 0, 1]))
    m = mission_of([MissionItem.waypoint_global(1, 47.4, 8.5, 3.0)])
    with pytest.raises(ValueError, match="no home origin"):
        MissionRunner(m, params()).start(0.0, Follower([0, 0, 1]))
    assert not MissionRunner(m, params()).started


# ---------------------------------------------------------------- waypoints

def test_waypoints_complete_in_order_with_holds_and_speed_limits():
    p = params(WPNAV_SPEED=50.0, WPNAV_ACCEL=50.0, WPNAV_SPEED_DN=30.0, WPNAV_RADIUS=50.0)
    m = mission_of([WP(1, 10.0, 0.0, 2.0, hold_s=3.0), WP(2, 10.0, 8.0, 2.0), WP(3, 10.0, 6.0, 6.0, hold_s=1.5)])
    runner = MissionRunner(m, p)
    times, refs, events = fly(runner, Follower([0.0, 0.0, 2.0]), 200.0, dt=0.02)
    reached = [(t, e[1]) for t, e in events if e[0] == "reached"]
    assert [s for _, s in reached] == [1, 2, 3]
    assert events[-1][1] == ("complete",) and runner.complete
    assert not [e for _, e in events if e[0] == "text"]     # the autopilot words "Reached command #N"

    P = np.array([r.position_ned for r in refs])
    V = np.array([r.velocity_ned for r in refs])
    A = np.array([r.accel_ned for r in refs])
    # arrival at WP1 (reference stops there) and the hold of 3 s before "reached"
    at_wp1 = times[np.argmax(np.linalg.norm(P - [10.0, 0.0, 2.0], axis=1) < 1e-9)]
    assert reached[0][0] - at_wp1 == pytest.approx(3.0, abs=0.05)
    at_wp3 = times[np.argmax(np.linalg.norm(P - [10.0, 6.0, 6.0], axis=1) < 1e-9)]
    assert reached[2][0] - at_wp3 == pytest.approx(1.5, abs=0.05)
    # trapezoid: cruise at WPNAV_SPEED on the 10 m leg, accel bounded by WPNAV_ACCEL
    horizontal = np.hypot(V[:, 0], V[:, 1])
    assert horizontal.max() == pytest.approx(0.5, abs=1e-9)
    assert horizontal.max() <= 0.5 + 1e-9
    assert np.linalg.norm(A, axis=1).max() <= 0.5 + 1e-9
    assert V[:, 2].max() <= 0.3 + 1e-9                  # the steep leg 3 kept to WPNAV_SPEED_DN
    assert V[:, 2].max() == pytest.approx(0.3, abs=1e-6)
    # feed-forward consistent with the motion it describes
    fd = np.diff(P, axis=0) / 0.02
    mid = 0.5 * (V[1:] + V[:-1])
    err = np.max(np.abs(fd - mid), axis=1)
    assert np.sum(err > 1e-9) <= 3                      # exact but for the step landing on each end,
    assert err.max() < 1e-3                             # which stops mid-step (< 1 mm/s)
    # the first leg takes the trapezoid's time: 10 m at 0.5 m/s with 0.5 m/s^2 ramps = 21 s
    assert at_wp1 == pytest.approx(10.0 / 0.5 + 0.5 / 0.5, abs=0.1)
    # and the vehicle ends resting at the last waypoint
    assert np.allclose(runner.reference().position_ned, [10.0, 6.0, 6.0])


def test_lagging_vehicle_is_waited_for_inside_the_acceptance_radius():
    p = params(WPNAV_SPEED=100.0, WPNAV_ACCEL=100.0, WPNAV_RADIUS=20.0)
    m = mission_of([WP(1, 10.0, 0.0, 1.0), WP(2, 10.0, 0.0, 1.0, radius_m=1.0), WP(3, 20.0, 0.0, 1.0)])
    vehicle = Follower([0.0, 0.0, 1.0], tau=2.0)
    runner = MissionRunner(m, p)
    t_reached = {}
    runner.start(0.0, vehicle)
    t, dt = 0.0, 0.02
    while not runner.complete and t < 100:
        t += dt
        ref = runner.update(t, vehicle)
        for e in runner.drain_events():
            if e[0] == "reached":
                t_reached[e[1]] = (t, np.linalg.norm(vehicle.position_ned - [10.0, 0.0, 1.0]))
        vehicle.follow(ref, dt)
    assert list(t_reached) == [1, 2, 3]
    assert t_reached[1][1] <= 0.2 + 1e-9                 # WPNAV_RADIUS 20 cm
    assert t_reached[2][1] <= 1.0 + 1e-9                 # param2 1 m
    # the lag (tau 2 s) means the vehicle is still short of WP1 when the reference arrives there
    assert t_reached[1][0] > 10.0 / 1.0 + 1.0 + 2.0


def test_yaw_faces_each_leg_and_condition_yaw_overrides_until_next_nav():
    p = params(WPNAV_SPEED=100.0, WPNAV_ACCEL=100.0)
    m = mission_of([WP(1, 0.0, 10.0, 1.0),                         # east
                    ACT(2, MavCmd.CONDITION_YAW, 180.0, 90.0, 0.0, 0.0),
                    ACT(3, MavCmd.DO_CHANGE_SPEED, 1.0, 0.25),     # waits for the yaw
                    WP(4, 10.0, 10.0, 1.0),                        # north, but yaw held at 180
                    WP(5, 10.0, 20.0, 1.0)])                       # east: default yaw again
    runner = MissionRunner(m, p)
    times, refs, events = fly(runner, Follower([0.0, 0.0, 1.0], yaw=0.3), 200.0, dt=0.02)
    assert runner.complete
    t_r = {e[1]: t for t, e in events if e[0] == "reached"}
    yaw = np.array([r.yaw for r in refs])
    leg1 = times < t_r[1]
    assert np.allclose(yaw[leg1], math.pi / 2)
    # leg 4 starts facing north (its own bearing), then CONDITION_YAW turns to 180 deg the short way
    # (either way: wrapped to -180) at 90 deg/s, 2 s, and keeps it for the rest of the leg
    leg4 = (times > t_r[1] + 2.1) & (times < t_r[4])
    assert np.allclose(np.abs(yaw[leg4]), math.pi)
    slew = (times > t_r[1] + 0.1) & (times < t_r[1] + 1.9)
    rates = np.array([r.yaw_rate for r in refs])[slew]
    assert np.allclose(np.abs(rates), math.radians(90.0))
    assert np.all(np.abs(np.diff(yaw[slew])) <= math.radians(90.0) * 0.02 + 1e-12)
    leg5 = (times > t_r[4]) & (times < t_r[5])
    assert np.allclose(yaw[leg5], math.pi / 2)              # the next NAV item: yaw faces its leg again
    # the speed change came after the yaw was reached: leg 4 cruises at 0.25 m/s
    V = np.array([r.velocity_ned for r in refs])
    late4 = leg4 & (times > t_r[1] + 2.1 + 0.8)          # after ramping down from 1 m/s at 1 m/s^2
    assert np.linalg.norm(V[late4], axis=1).max() == pytest.approx(0.25, abs=1e-9)
    assert np.linalg.norm(V[leg1], axis=1).max() == pytest.approx(1.0, abs=1e-9)


def test_condition_delay_holds_back_the_do_items_after_it():
    p = params(WPNAV_SPEED=50.0, WPNAV_ACCEL=100.0)
    m = mission_of([ACT(1, MavCmd.CONDITION_DELAY, 8.0), ACT(2, MavCmd.DO_CHANGE_SPEED, 1.0, 0.2),
                    WP(3, 30.0, 0.0, 1.0)])
    times, refs, _ = fly(MissionRunner(m, p), Follower([0.0, 0.0, 1.0]), 200.0, dt=0.05)
    speed = np.array([np.linalg.norm(r.velocity_ned) for r in refs])
    assert speed[times < 7.9].max() == pytest.approx(0.5)
    assert speed[times > 10.0].max() <= 0.2 + 1e-9
    assert speed[(times > 10.0) & (speed > 0)].max() == pytest.approx(0.2)


def test_delay_loiter_time_and_loiter_unlimited():
    p = params(WPNAV_SPEED=100.0, WPNAV_ACCEL=100.0)
    m = mission_of([ACT(1, MavCmd.NAV_DELAY, 4.0),
                    MissionItem(2, MavFrame.LOCAL_NED, MavCmd.NAV_LOITER_TIME, param1=5.0, x=3.0, y=0.0, z=1.0),
                    MissionItem(3, MavFrame.LOCAL_NED, MavCmd.NAV_LOITER_UNLIM, x=3.0, y=4.0, z=1.0)])
    runner = MissionRunner(m, p)
    times, refs, events = fly(runner, Follower([0.0, 0.0, 1.0]), 120.0, dt=0.05)
    t_r = {e[1]: t for t, e in events if e[0] == "reached"}
    assert t_r[1] == pytest.approx(4.0, abs=0.06)
    assert t_r[2] == pytest.approx(4.0 + (3.0 / 1.0 + 1.0) + 5.0, abs=0.1)
    assert 3 not in t_r and not runner.complete and runner.current == 3 and m.current == 3
    assert np.allclose(refs[-1].position_ned, [3.0, 4.0, 1.0]) and not np.any(refs[-1].velocity_ned)


def test_surface_item_climbs_and_completes_above_surface_depth():
    p = params(WPNAV_SPEED_UP=50.0, WPNAV_ACCEL=100.0, SURFACE_DEPTH=-10.0)
    m = mission_of([WP(1, 2.0, 0.0, 5.0), MissionItem(2, MavFrame.MISSION, MavCmd.NAV_LAND)])
    vehicle = Follower([0.0, 0.0, 5.0], tau=0.5)
    runner = MissionRunner(m, p)
    times, refs, events = fly(runner, vehicle, 200.0, dt=0.05)
    assert runner.complete
    t_r = {e[1]: t for t, e in events if e[0] == "reached"}
    land = times >= t_r[1]
    assert all(r.surface for r, on in zip(refs, land) if on)
    assert not any(r.surface for r, on in zip(refs, land) if not on)
    assert np.allclose(refs[-1].position_ned, [2.0, 0.0, 0.0])
    assert vehicle.position_ned[2] <= 0.1 + 0.05 * 0.5     # within SURFACE_DEPTH when it completed
    assert min(r.velocity_ned[2] for r in refs) == pytest.approx(-0.5)


def test_global_frames_use_the_origin_and_zero_means_here():
    origin = GeoOrigin(47.397742, 8.545594, 0.0)
    target = np.array([12.0, -7.0, 4.0])
    lat, lon, _ = origin.geo_from_ned(target)
    m = mission_of([MissionItem.waypoint_global(1, lat, lon, 4.0),
                    MissionItem(2, MavFrame.GLOBAL_RELATIVE_ALT_INT, MavCmd.NAV_WAYPOINT, z=-6.0),   # 0, 0: here
                    ACT(3, MavCmd.DO_SET_HOME, 1.0)], origin)
    runner = MissionRunner(m, params(WPNAV_SPEED=100.0, WPNAV_ACCEL=100.0), origin)
    vehicle = Follower([0.0, 0.0, 1.0])
    times, refs, events = fly(runner, vehicle, 100.0, dt=0.05)
    assert runner.complete
    # through the waypoint within MAVLink's 1e-7 deg rounding
    assert min(np.linalg.norm(r.position_ned - target) for r in refs) < 0.02
    assert np.allclose(refs[-1].position_ned[:2], refs[-1].position_ned[:2])
    assert refs[-1].position_ned[2] == pytest.approx(6.0)
    assert np.linalg.norm(refs[-1].position_ned[:2] - target[:2]) < 0.02      # stayed horizontally
    home = [e for _, e in events if e[0] == "home"]
    assert len(home) == 1 and runner.home == home[0][1:]
    # home is where the estimate was when DO_SET_HOME ran (the follower is one step behind there)
    assert np.allclose(origin.ned_from_geo(*runner.home), [*target[:2], 6.0], atol=0.05)


def test_set_current_while_running_jumps_and_mission_current_follows():
    p = params(WPNAV_SPEED=100.0, WPNAV_ACCEL=100.0)
    m = mission_of([WP(1, 5.0, 0.0, 1.0), WP(2, 5.0, 5.0, 1.0), WP(3, 0.0, 5.0, 1.0)])
    runner = MissionRunner(m, p)
    vehicle = Follower([0.0, 0.0, 1.0])
    runner.start(0.0, vehicle)
    assert runner.current == 1 and m.current == 1
    changed = m.changed
    for k in range(1, 20):
        vehicle.follow(runner.update(k * 0.1, vehicle), 0.1)
    assert m.changed == changed                               # nothing new to report yet
    m.set_current(3)                                          # the ground station skips WP2
    t, seen = 2.0, []
    while not runner.complete and t < 60:
        t += 0.1
        vehicle.follow(runner.update(t, vehicle), 0.1)
        seen += [e[1] for e in runner.drain_events() if e[0] == "reached"]
    assert seen == [3] and m.current == 3
    # started again: a completed mission restarts from item 1
    runner.start(t, vehicle)
    assert runner.current == 1 and not runner.complete


def test_time_going_backwards_is_refused():
    m = mission_of([WP(1, 5.0, 0.0, 1.0)])
    runner = MissionRunner(m, params())
    vehicle = Follower([0.0, 0.0, 1.0])
    runner.start(1.0, vehicle)
    runner.update(2.0, vehicle)
    before = runner.reference()
    with pytest.raises(ValueError, match="backwards"):
        runner.update(1.5, vehicle)
    assert np.array_equal(runner.reference().position_ned, before.position_ned)


# ---------------------------------------------------------------- NAV_LOITER_TURNS: circle and helix

def _turns(seq, n, e, d, radius, turns):
    return MissionItem.helix_ned(seq, n, e, d, abs(radius), turns, clockwise=radius > 0)


@pytest.mark.parametrize("radius", [3.0, -3.0])
def test_loiter_turns_with_depth_change_flies_a_helix(radius):
    p = params(WPNAV_SPEED=50.0, WPNAV_ACCEL=50.0, WPNAV_SPEED_DN=30.0)
    centre = np.array([10.0, 0.0])
    m = mission_of([_turns(1, *centre, 4.0, radius, 2.0)])
    vehicle = Follower([0.0, 0.0, 1.0])
    runner = MissionRunner(m, p)
    times, refs, events = fly(runner, vehicle, 400.0, dt=0.05)
    assert runner.complete and [e[1] for _, e in events if e[0] == "reached"] == [1]
    P = np.array([r.position_ned for r in refs])
    V = np.array([r.velocity_ned for r in refs])
    r_h = np.hypot(P[:, 0] - centre[0], P[:, 1] - centre[1])
    on_circle = np.abs(r_h - 3.0) < 1e-9
    first = np.argmax(on_circle)
    # lead-in: straight, level, from the entry point to the circle's nearest point (7, 0)
    assert np.allclose(P[first], [7.0, 0.0, 1.0])
    assert np.allclose(P[:first, 1], 0.0) and np.allclose(P[:first, 2], 1.0)
    # then on the circle all the way down to 4 m, two turns
    assert on_circle[first:].all()
    assert P[-1] == pytest.approx([7.0, 0.0, 4.0], abs=1e-9)
    bearing = np.unwrap(np.arctan2(P[first:, 1] - centre[1], P[first:, 0] - centre[0]))
    assert bearing[-1] - bearing[0] == pytest.approx(math.copysign(4 * math.pi, radius), abs=1e-9)
    # depth linear in the angle: 1.5 m a turn
    dd = np.diff(P[first:, 2])
    db = np.abs(np.diff(bearing))
    mask = db > 1e-6
    assert np.allclose(dd[mask] / db[mask] * 2 * math.pi, 1.5, rtol=1e-6)
    # speeds within limits, cruise horizontal speed = WPNAV_SPEED
    assert np.hypot(V[:, 0], V[:, 1]).max() == pytest.approx(0.5, abs=1e-9)
    assert V[:, 2].max() <= 0.3 + 1e-9
    # yaw along the direction of travel on the helix, with the turn rate as feed-forward
    cruise = first + np.argmax(np.hypot(V[first:, 0], V[first:, 1]) > 0.49)
    r = refs[cruise + 10]
    assert math.atan2(r.velocity_ned[1], r.velocity_ned[0]) == pytest.approx(r.yaw, abs=1e-9)
    assert r.yaw_rate == pytest.approx(math.copysign(np.linalg.norm(r.velocity_ned), radius)
                                       / math.hypot(3.0, 1.5 / (2 * math.pi)), rel=1e-9)


def test_loiter_turns_at_entry_depth_is_a_circle():
    p = params(WPNAV_SPEED=50.0, WPNAV_ACCEL=50.0)
    m = mission_of([_turns(1, 0.0, 0.0, 2.0, 4.0, 1.0)])
    runner = MissionRunner(m, p)
    times, refs, _ = fly(runner, Follower([0.0, 2.0, 2.0]), 200.0, dt=0.05)
    assert runner.complete
    P = np.array([r.position_ned for r in refs])
    assert np.allclose(P[:, 2], 2.0)
    assert P[-1] == pytest.approx([0.0, 4.0, 2.0], abs=1e-9)        # a full turn back to the entry point


def test_paper_100m_helix_flies_as_a_mission_item():
    # paper eq. 16: R = 100 m, 2 m of depth per radian; one turn from 2 m to 2 + 4 pi m at 0.5 m/s
    p = params(WPNAV_SPEED=50.0, WPNAV_ACCEL=50.0, WPNAV_SPEED_DN=30.0)
    end_depth = 2.0 + 4 * math.pi
    m = mission_of([WP(1, 100.0, 0.0, 2.0), _turns(2, 0.0, 0.0, end_depth, 100.0, 1.0)])
    runner = MissionRunner(m, p)
    times, refs, events = fly(runner, Follower([100.0, 0.0, 2.0]), 2000.0, dt=0.2)
    assert runner.complete and [e[1] for _, e in events if e[0] == "reached"] == [1, 2]
    P = np.array([r.position_ned for r in refs])
    V = np.array([r.velocity_ned for r in refs])
    A = np.array([r.accel_ned for r in refs])
    assert np.allclose(np.hypot(P[:, 0], P[:, 1]), 100.0, atol=1e-9)
    assert P[-1] == pytest.approx([100.0, 0.0, end_depth], abs=1e-6)
    speed = np.linalg.norm(V, axis=1)
    assert speed.max() <= 0.5 / (100.0 / math.hypot(100.0, 2.0)) + 1e-9        # horizontal part 0.5 m/s
    # a helix of length 2 pi sqrt(100^2 + 2^2) m at that speed, plus the ramps
    assert times[-1] == pytest.approx(2 * math.pi * 100.0 / 0.5 + 1.0, abs=1.0)
    cruise = np.isclose(speed, speed.max(), rtol=1e-12, atol=0.0)
    cruise[1:] &= cruise[:-1]                           # not the step that ended the ramp
    assert np.allclose(np.linalg.norm(A[cruise], axis=1), 0.25 * 100.0 / (100.0**2 + 4.0) * (speed[cruise] / 0.5) ** 2,
                       rtol=1e-6)
    assert np.isfinite([r.yaw for r in refs]).all()


def test_reference_checks_input_and_runner_output_is_read_only():
    from autopilot.mission import Reference
    src = np.array([1.0, 2.0, 3.0])
    ref = Reference(src, velocity_ned=[0.1, 0.0, 0.0])
    src[0] = 9.0
    assert ref.position_ned[0] == 1.0 and math.isnan(ref.yaw) and not ref.surface
    for bad in (dict(position_ned=[0.0, math.nan, 0.0]), dict(position_ned=[0.0, 0.0]),
                dict(position_ned=[0.0, 0.0, 0.0], accel_ned=[math.inf, 0.0, 0.0]),
                dict(position_ned=[0.0, 0.0, 0.0], yaw=math.inf)):
        with pytest.raises(ValueError):
            Reference(**bad)
    m = mission_of([WP(1, 5.0, 0.0, 1.0)])
    runner = MissionRunner(m, params())
    vehicle = Follower([0.0, 0.0, 1.0])
    runner.start(0.0, vehicle)
    out = runner.update(1.0, vehicle)
    with pytest.raises(ValueError):
        out.position_ned[0] = 100.0
    assert np.array_equal(runner.update(1.0, vehicle).position_ned, out.position_ned)
