"""rov-gcs end to end against a real rov-vehicle at --speedup 10 on loopback (no zenoh).

The tests share one vehicle and run in file order: failures while disarmed first, then the parameter
round trip, then the flight (arm, mode, depth, goto, mission, helix, disarm).
"""
from __future__ import annotations

import math

import pytest

from gcs_tools import paramfile, waypoints
from tests.gcs_helpers import Gcs, free_port, start_vehicle, stop_vehicle


pytestmark = pytest.mark.slow    # rov-vehicle and rov-gcs subprocesses

@pytest.fixture(scope="module")
def gcs(tmp_path_factory):
    port = free_port()
    proc = start_vehicle(tmp_path_factory.mktemp("vehicle") / "store", port, "--no-zenoh")
    try:
        gcs = Gcs(port)
        # The vehicle's start-up (imports, compiled kernels) can outlast rov-gcs's 15 s on a loaded machine.
        gcs.ok("--timeout", "120", "wait", "ready")
        yield gcs
    finally:
        stop_vehicle(proc)


def test_no_vehicle_is_a_clear_failure():
    code, _, err = Gcs(free_port()).run("--timeout", "1", "status")
    assert code == 3
    assert "no vehicle heartbeat" in err and "\n" not in err


def test_unknown_mode_names_the_choices(gcs):
    code, _, err = gcs.run("mode", "FLYING")
    assert code == 2
    assert "unknown mode 'FLYING'" in err and "ALT_HOLD" in err


def test_bad_files_are_refused_before_anything_is_sent(gcs, tmp_path):
    bad_wp = tmp_path / "bad.waypoints"
    bad_wp.write_text("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.3\t8.5\n")
    code, _, err = gcs.run("mission", "upload", str(bad_wp))
    assert code == 2 and "line 2: expected 12 fields" in err
    bad_parm = tmp_path / "bad.parm"
    bad_parm.write_text("WPNAV_RADIUS 75\nWPNAV_SPEED fast\n")
    code, _, err = gcs.run("param", "load", str(bad_parm))
    assert code == 2 and "line 2" in err and "'fast'" in err
    assert gcs.ok("param", "get", "WPNAV_RADIUS")["value"] == 50.0      # the good line was not applied
    code, _, err = gcs.run("mission", "upload", str(tmp_path / "missing.waypoints"))
    assert code == 2 and "cannot read" in err


def test_refused_commands_report_the_vehicles_reason(gcs):
    code, _, err = gcs.run("mission", "start")
    assert code == 1
    assert "refused (FAILED)" in err and "Arm before starting the mission" in err
    code, _, err = gcs.run("param", "set", "FS_GCS_TIMEOUT", "1000")
    assert code == 1 and "outside its range" in err
    code, _, err = gcs.run("goto", "1", "1", "1")          # MANUAL: no position targets
    assert code == 1 and "not in GUIDED mode" in err
    code, _, err = gcs.run("param", "get", "NO_SUCH_PARAM")
    assert code == 2 and "unknown parameter NO_SUCH_PARAM" in err


@pytest.mark.parametrize("ext", [".parm", ".params"])
def test_param_set_save_diff_load_round_trip(gcs, tmp_path, ext):
    saved = tmp_path / f"saved{ext}"
    assert gcs.ok("param", "save", str(saved))["count"] > 50
    on_file = {e.name: e.value for e in paramfile.read(saved)}
    assert on_file["WPNAV_RADIUS"] == 50.0 and on_file["FS_GCS_TIMEOUT"] == 5.0
    assert gcs.ok("param", "set", "WPNAV_RADIUS", "75")["value"] == 75.0
    assert gcs.ok("param", "get", "WPNAV_RADIUS")["value"] == 75.0
    diff = gcs.ok("param", "diff", str(saved))
    assert diff["changed"] == [["WPNAV_RADIUS", 50.0, 75.0]] and diff["missing"] == []
    loaded = gcs.ok("param", "load", str(saved))
    assert loaded["changed"] == ["WPNAV_RADIUS"] and loaded["failed"] == []
    assert gcs.ok("param", "get", "WPNAV_RADIUS")["value"] == 50.0
    assert gcs.ok("param", "diff", str(saved))["changed"] == []


def test_flight_arm_mode_depth_goto_mission_helix_disarm(gcs, tmp_path):
    # Separate rov-gcs runs leave gaps without a heartbeat: 60 s of vehicle time is 6 s of wall time.
    gcs.ok("param", "set", "FS_GCS_TIMEOUT", "60")
    assert gcs.ok("arm")["result"] == "ACCEPTED"
    assert gcs.ok("mode", "GUIDED")["mode"] == "GUIDED"
    status = gcs.ok("status")
    assert status["armed"] is True and status["mode"] == "GUIDED"

    gcs.ok("depth", "2")
    gcs.ok("wait", "depth", "2", "--tol", "0.15", "--timeout", "30")
    assert abs(gcs.ok("status")["depth"] - 2.0) < 0.2

    gcs.ok("goto", "3", "2", "2.5", "--yaw", "90")
    reached = gcs.ok("wait", "position", "3", "2", "2.5", "--tol", "0.3", "--timeout", "40")
    assert math.dist(reached["position_ned"], (3, 2, 2.5)) <= 0.3
    gcs.ok("wait", "position", "3", "2", "2.5", "--tol", "0.15", "--timeout", "20")
    assert abs(gcs.ok("status")["attitude_deg"][2] - 90.0) < 5.0

    plan = tmp_path / "square.waypoints"
    home = waypoints.Waypoint(0, 0, 16, x=47.397742, y=8.545594, z=0.0)
    legs = [waypoints.Waypoint(i + 1, 1, 16, x=n, y=e, z=d) for i, (n, e, d) in enumerate([(3, 4, 3), (1, 4, 3)])]
    waypoints.write(plan, [home, *legs])
    assert gcs.ok("mission", "upload", str(plan))["items"] == 3
    back = tmp_path / "back.waypoints"
    gcs.ok("mission", "download", str(back))
    got = waypoints.read(back)
    assert [(w.command, w.frame, round(w.x, 3), round(w.y, 3), w.z) for w in got[1:]] == \
        [(16, 1, 3.0, 4.0, 3.0), (16, 1, 1.0, 4.0, 3.0)]
    gcs.ok("mission", "start")
    gcs.ok("wait", "mission-complete", "--timeout", "60")
    status = gcs.ok("status")
    assert status["mode"] == "AUTO"
    assert math.dist(status["position_ned"], (1, 4, 3)) < 0.6

    helix = gcs.ok("helix", "--radius", "1.5", "--depth-per-turn", "1", "--turns", "1", "--speed", "0.3")
    assert helix["end_depth"] == pytest.approx(helix["start_depth"] + 1.0)
    assert helix["centre_ne"][0] == pytest.approx(status["position_ned"][0] - 1.5, abs=0.3)
    gcs.ok("wait", "mission-complete", "--timeout", "60")
    status = gcs.ok("status")
    assert abs(status["depth"] - helix["end_depth"]) < 0.3
    centre = helix["centre_ne"]
    assert abs(math.dist(status["position_ned"][:2], centre) - 1.5) < 0.3     # ends on the circle

    gcs.ok("disarm")
    assert gcs.ok("status")["armed"] is False


def test_signing_key_is_needed_for_commands_on_a_signed_vehicle(tmp_path):
    key = tmp_path / "key"
    key.write_text("correct horse battery staple\n")
    port = free_port()
    proc = start_vehicle(tmp_path / "store", port, "--no-zenoh", "--signing-key", str(key))
    try:
        gcs = Gcs(port)
        signed = ["--signing-key", str(key)]
        assert gcs.ok(*signed, "param", "set", "FS_GCS_TIMEOUT", "60")["value"] == 60.0
        code, _, err = gcs.run("arm")                        # unsigned: the vehicle answers DENIED
        assert code == 1 and "arm refused (DENIED)" in err
        assert gcs.ok(*signed, "arm")["result"] == "ACCEPTED"
        assert gcs.ok(*signed, "disarm")["result"] == "ACCEPTED"
    finally:
        stop_vehicle(proc)
