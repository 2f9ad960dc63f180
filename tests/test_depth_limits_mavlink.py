"""The depth limits (NAV_DEPTH_MAX, NAV_FLOOR_MARGIN above the floor the DVL sees; autopilot/depth_limits.py) over
real MAVLink: a descent at a rate stops at the limit with one STATUSTEXT, as a fence does (a GUIDED velocity target,
the climb stick of MANUAL_CONTROL in ALT_HOLD); a mission with an item beyond a limit is refused at upload with
MISSION_ACK MAV_MISSION_INVALID_PARAM7 and a STATUSTEXT, and the mission stored before stays."""
from __future__ import annotations

import time

from pymavlink import mavutil

from tests.mavlink_fixtures import command, gcs, hello, running_vehicle, wait_for
from tests.test_mavlink_endpoint import download, nav, ready, upload

M = mavutil.mavlink
VELOCITY_ONLY = 0b0000_1101_1100_0111          # position, acceleration, yaw and yaw rate ignored
SPEEDUP = 10.0
# In process the GCS failsafe counts simulated time: 5 s would be 0.5 s of wall time at 10x, which a test thread
# on a loaded machine can miss between two heartbeats; the tests are about depth, not GCS loss.
CALM = {"FS_GCS_TIMEOUT": 60.0}


class _Texts(list):
    """STATUSTEXTs as the vehicle wrote them: MAVLink 2 chunks of 50 characters (same id, chunk_seq 0, 1, ...)
    joined again, as QGroundControl shows them."""

    def __init__(self) -> None:
        super().__init__()
        self._open: dict[int, str] = {}

    def add(self, m) -> None:
        if not m.id:
            self.append(m.text)
            return
        text = self._open.pop(m.id, "") + m.text
        if len(m.text) < 50:
            self.append(text)
        else:
            self._open[m.id] = text


def _param_set(conn, name: str, value: float) -> None:
    conn.mav.param_set_send(conn.target_system, 1, name.encode(), value, M.MAV_PARAM_TYPE_REAL32)
    assert wait_for(conn, "PARAM_VALUE", lambda m: m.param_id == name and abs(m.param_value - value) < 1e-6)


def _fly(conn, rv, seconds: float, send) -> dict:
    """Call send() every 0.1 s of wall time (1 s simulated at 10x, inside GUIDED's 3 s velocity timeout) for
    `seconds` of simulated time; collect the depths of LOCAL_POSITION_NED and POSITION_TARGET_LOCAL_NED, the
    true depth and the STATUSTEXTs."""
    out = {"z": [], "target": [], "truth": [], "texts": _Texts()}
    with rv.lock:
        end = rv.vehicle.time_s + seconds
    last = 0.0
    while True:
        with rv.lock:
            now, depth = rv.vehicle.time_s, float(rv.vehicle.truth.eta[2])
        out["truth"].append(depth)
        if now >= end:
            return out
        if time.monotonic() - last >= 0.1:
            conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            send()
            last = time.monotonic()
        m = conn.recv_match(type=["LOCAL_POSITION_NED", "POSITION_TARGET_LOCAL_NED", "STATUSTEXT"], blocking=True,
                            timeout=0.02)
        if m is None:
            continue
        kind = m.get_type()
        if kind == "STATUSTEXT":
            out["texts"].add(m)
        else:
            out["z" if kind == "LOCAL_POSITION_NED" else "target"].append(m.z)


def _limit_texts(texts: list[str]) -> list[str]:
    return [t for t in texts if t.startswith("Depth limit")]


def test_a_guided_velocity_descent_stops_at_nav_depth_max_with_one_statustext():
    with running_vehicle(speedup=SPEEDUP, store=None, param_values=CALM, eta=[0, 0, 2.0, 0, 0, 0]) as rv, \
            gcs(f"udpout:127.0.0.1:{rv.port()}") as conn:
        hello(conn)
        ready(conn)
        _param_set(conn, "NAV_DEPTH_MAX", 4.0)
        conn.set_mode("GUIDED")
        assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        down = _fly(conn, rv, 14.0, lambda: conn.mav.set_position_target_local_ned_send(
            0, conn.target_system, 1, M.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY, 0, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, 0))
        # 0.5 m/s for 14 s would be 7 m: the descent stops at 4 m, the target never below it, the vehicle at it
        assert max(down["target"]) <= 4.0 + 1e-3
        assert max(down["truth"]) < 4.2 and abs(down["z"][-1] - 4.0) < 0.15, (max(down["truth"]), down["z"][-1])
        assert _limit_texts(down["texts"]) == ["Depth limit: descent stopped at 4.0 m (NAV_DEPTH_MAX 4 m)"], \
            down["texts"]
        # Upwards it is free, and a new descent to the limit is a new breach: announced once more.
        up = _fly(conn, rv, 4.0, lambda: conn.mav.set_position_target_local_ned_send(
            0, conn.target_system, 1, M.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY, 0, 0, 0, 0, 0, -0.5, 0, 0, 0, 0, 0))
        assert min(up["target"]) < 2.5 and _limit_texts(up["texts"]) == []
        again = _fly(conn, rv, 8.0, lambda: conn.mav.set_position_target_local_ned_send(
            0, conn.target_system, 1, M.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY, 0, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, 0))
        assert max(again["target"]) <= 4.0 + 1e-3 and len(_limit_texts(again["texts"])) == 1


def test_the_climb_stick_in_alt_hold_stops_the_descent_above_the_sea_floor():
    with running_vehicle(speedup=SPEEDUP, store=None, param_values=CALM, eta=[0, 0, 3.0, 0, 0, 0],
                         seafloor_depth=8.0) as rv, \
            gcs(f"udpout:127.0.0.1:{rv.port()}") as conn:
        hello(conn)
        ready(conn)
        assert command(conn, M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 2).result == 0
        assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        with rv.lock:
            floor = rv.vehicle.autopilot.seafloor_depth()            # estimated depth + DVL altitude
        assert 7.0 < floor < 8.5, floor
        # MANUAL_CONTROL z 0: the climb stick full down (500 is centred), for 20 s
        flown = _fly(conn, rv, 20.0, lambda: conn.mav.manual_control_send(conn.target_system, 0, 0, 0, 0, 0))
        limit = floor - 1.0                                          # NAV_FLOOR_MARGIN 1 m
        # the floor is re-estimated each tick (EKF depth + DVL altitude, a few cm of noise and lag in the dive)
        assert max(flown["target"]) <= limit + 0.15, (max(flown["target"]), limit)
        assert abs(flown["z"][-1] - max(flown["target"])) < 0.2 and max(flown["truth"]) < limit + 0.3
        texts = _limit_texts(flown["texts"])
        assert len(texts) == 1 and "sea floor" in texts[0] and "NAV_FLOOR_MARGIN 1 m" in texts[0], flown["texts"]
        with rv.lock:
            assert rv.vehicle.mode == "ALT_HOLD" and rv.vehicle.armed


def _mission(*depths, frame=M.MAV_FRAME_LOCAL_NED):
    """Home and one waypoint per depth [m down], 1 m apart northwards."""
    items = [nav(0, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0.0)]
    for i, d in enumerate(depths, start=1):
        if frame == M.MAV_FRAME_LOCAL_NED:
            items.append(nav(i, frame, M.MAV_CMD_NAV_WAYPOINT, 10000 * i, 0, d))
        else:                                       # a relative frame: altitude, depth negative
            items.append(nav(i, frame, M.MAV_CMD_NAV_WAYPOINT, 473977420 + 90 * i, 85455940, -d))
    return items


def _refused(conn, items) -> tuple[int, list[str]]:
    ack = upload(conn, items)
    assert ack is not None
    texts = _Texts()
    while (m := conn.recv_match(type="STATUSTEXT", blocking=True, timeout=1.0)) is not None:
        texts.add(m)
        if texts and texts[-1].startswith("Mission refused"):
            break
    return ack.type, texts


def test_mission_items_beyond_the_depth_limits_are_refused_at_upload_and_the_old_mission_stays():
    with running_vehicle(speedup=SPEEDUP, store=None, param_values=CALM, eta=[0, 0, 2.0, 0, 0, 0]) as rv, \
            gcs(f"udpout:127.0.0.1:{rv.port()}") as conn:
        hello(conn)
        ready(conn)
        kept = _mission(3.0, 5.0)
        assert upload(conn, kept).type == M.MAV_MISSION_ACCEPTED
        # Deeper than NAV_DEPTH_MAX (100 m), in LOCAL_NED (z down):
        result, texts = _refused(conn, _mission(3.0, 150.0))
        assert result == M.MAV_MISSION_INVALID_PARAM7
        assert "Mission refused: item 2: depth 150.0 m is below NAV_DEPTH_MAX 100 m" in texts, texts
        # Within NAV_DEPTH_MAX but below the sea floor the DVL sees (50 m), in a relative frame (z = -depth):
        result, texts = _refused(conn, _mission(60.0, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT))
        assert result == M.MAV_MISSION_INVALID_PARAM7
        assert any(t.startswith("Mission refused: item 1: depth 60.0 m is below the sea floor at") and
                   "NAV_FLOOR_MARGIN 1 m" in t for t in texts), texts
        back = download(conn)
        assert [(m.seq, m.x, m.z) for m in back] == [(m.seq, m.x, m.z) for m in kept]
        # Without a limit the same deep item is taken (0: no rated depth; the floor is still known, so 150 m is
        # refused for it, and a mission that stays above the floor's margin is accepted).
        _param_set(conn, "NAV_DEPTH_MAX", 0.0)
        assert _refused(conn, _mission(150.0))[0] == M.MAV_MISSION_INVALID_PARAM7
        assert upload(conn, _mission(48.0)).type == M.MAV_MISSION_ACCEPTED
