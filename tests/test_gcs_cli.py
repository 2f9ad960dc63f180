"""rov-gcs end to end against a real rov-vehicle at --speedup 10 on loopback (no zenoh).

The tests share one vehicle and run in file order: failures while disarmed first, then the parameter
round trip, then the flight (arm, mode, depth, goto, mission, helix, disarm).
"""
from __future__ import annotations

import math
import subprocess
from pathlib import Path

import pytest

from gcs_tools import faults, paramfile, waypoints
from tests.gcs_helpers import ROV_GCS, Gcs, free_port, start_vehicle, stop_vehicle

REPO = Path(__file__).resolve().parents[1]


pytestmark = pytest.mark.slow    # rov-vehicle and rov-gcs subprocesses

@pytest.fixture(scope="module")
def gcs(tmp_path_factory):
    port = free_port()
    proc = start_vehicle(tmp_path_factory.mktemp("vehicle") / "store", port, "--no-zenoh")
    try:
        gcs = Gcs(port)
        gcs.wait_up()
        yield gcs
    finally:
        stop_vehicle(proc)


def test_no_vehicle_is_a_clear_failure():
    code, _, err = Gcs(free_port()).run("--timeout", "1", "status")
    assert code == 3
    assert "no vehicle heartbeat" in err and "\n" not in err


@pytest.mark.parametrize("command, shown", [
    ("helix", ["--speed M/S", "path speed [m/s] (default: 0.5)", "--radius M", "radius [m] (default: 100.0)",
               "--depth-per-rad M"]),
    ("wait", ["wall seconds (default: 60.0)"]),
    ("drive", ["surge stick, -1..1 (+ ahead) (default: 0.0)", "vehicle seconds (default: 3.0)"]),
    ("goto", ["--yaw DEG", "heading [deg clockwise from north]"]),
])
def test_subcommand_help_shows_defaults_and_units(command, shown):
    p = subprocess.run([ROV_GCS, command, "--help"], capture_output=True, text=True, timeout=30)
    text = " ".join(p.stdout.split())          # argparse wraps lines where it likes
    assert p.returncode == 0
    for part in shown:
        assert part in text, part
    assert "(default: None)" not in text and "(default: False)" not in text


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


def test_param_load_of_the_readmes_defaults_skips_read_only_entries(gcs):
    gcs.ok("param", "set", "WPNAV_RADIUS", "70")
    code, loaded, err = gcs.run("param", "load", str(REPO / "params" / "defaults.parm"))
    assert code == 0, err
    assert ["WPNAV_RADIUS", 70.0, 50.0] in loaded["changes"]
    skipped = dict(loaded["skipped"])
    assert "STAT_BOOTCNT" in skipped and "read-only" in skipped["STAT_BOOTCNT"]     # the file's 0, a fresh count
    assert gcs.ok("param", "get", "WPNAV_RADIUS")["value"] == 50.0
    code, _, err = gcs.run("param", "load", str(REPO / "params" / "defaults.parm"), json_out=False)
    assert code == 0


@pytest.mark.parametrize("text, code, reason", [
    ("WPNAV_RADIUS 70\nNO_SUCH_PARAM 1\n", 2, "line 2: unknown parameter 'NO_SUCH_PARAM'"),
    ("WPNAV_RADIUS 70\nFRAME_CONFIG 2.5\n", 2, "FRAME_CONFIG: 2.5 is not an integer the parameter can hold"),
    ("WPNAV_RADIUS 70\nFS_GCS_TIMEOUT 1000\n", 1, "FS_GCS_TIMEOUT 1000 refused"),     # the vehicle's range
])
def test_param_load_is_all_or_nothing(gcs, tmp_path, text, code, reason):
    bad = tmp_path / "bad.parm"
    bad.write_text(text)
    got, _, err = gcs.run("param", "load", str(bad))
    assert got == code and reason in err and "nothing" in err and "\n" not in err
    assert gcs.ok("param", "get", "WPNAV_RADIUS")["value"] == 50.0       # the good line was not kept


def test_fault_injection_sets_the_sim_parameters_and_the_vehicle_feels_it(gcs):
    assert gcs.ok("fault", "thruster", "3", "--off")["set"] == {"SIM_ENGINE_FAIL": 4, "SIM_ENGINE_MUL": 0.0}
    assert gcs.ok("param", "get", "SIM_ENGINE_FAIL")["value"] == 4.0
    gcs.ok("fault", "leak")
    gcs.ok("wait", "ready")
    code, _, err = gcs.run("arm")                         # the leak failsafe is on: arming is refused or warned
    texts = gcs.ok("status").get("last_text", "")
    assert "Leak" in texts or (code == 1 and "leak" in err.lower()), (code, err, texts)
    if code == 0:
        gcs.ok("disarm")
    shown = gcs.ok("fault", "show")["params"]
    assert shown["SIM_LEAK"] == 1.0 and shown["SIM_ENGINE_MUL"] == 0.0
    gcs.ok("fault", "clear")
    assert all(v == faults.HEALTHY[n] for n, v in gcs.ok("fault", "show")["params"].items())
    code, _, err = gcs.run("fault", "gremlin")
    assert code == 2 and "unknown fault 'gremlin'" in err


def test_flight_arm_mode_depth_goto_mission_helix_disarm(gcs, tmp_path):
    # Separate rov-gcs runs leave gaps without a heartbeat: 60 s of vehicle time is 6 s of wall time.
    gcs.ok("param", "set", "FS_GCS_TIMEOUT", "60")
    assert gcs.ok("arm")["result"] == "ACCEPTED"
    code, _, err = gcs.run("depth", "2")              # MANUAL takes no depth target: said so, with the way out
    assert code == 1 and "the vehicle is in MANUAL" in err and "rov-gcs mode ALT_HOLD first" in err, err
    assert gcs.ok("mode", "GUIDED")["mode"] == "GUIDED"
    status = gcs.ok("status")
    assert status["armed"] is True and status["mode"] == "GUIDED"

    gcs.ok("depth", "2")
    gcs.ok("wait", "depth", "2", "--tol", "0.15", "--timeout", "30")
    assert abs(gcs.ok("status")["depth"] - 2.0) < 0.2

    code, _, err = gcs.run("depth", "-3")
    assert code == 1 and "rov-gcs: depth -3 m refused: " in err and "above the surface" in err
    assert gcs.ok("goto", "3", "2", "2.5", "--yaw", "90")["yaw_deg"] == 90.0      # echoed as typed: degrees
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

    # Joystick driving: ALT_HOLD holds depth and heading, the surge stick moves the vehicle ahead.
    gcs.ok("mode", "ALT_HOLD")
    before = gcs.ok("status")
    drove = gcs.ok("drive", "--forward", "0.6", "--duration", "6")
    assert drove["sticks"]["forward"] == 0.6
    heading = math.radians(before["attitude_deg"][2])
    moved = [a - b for a, b in zip(drove["position_ned"], before["position_ned"])]
    assert moved[0] * math.cos(heading) + moved[1] * math.sin(heading) > 0.5      # ahead along the heading
    assert abs(moved[2]) < 0.3
    code, _, err = gcs.run("drive", "--forward", "2")
    assert code == 2 and "-1..1" in err

    gcs.ok("disarm")
    assert gcs.ok("status")["armed"] is False


def test_param_reset_restores_the_defaults_and_keeps_the_statistics(gcs):
    gcs.ok("param", "set", "WPNAV_RADIUS", "80")
    boots = gcs.ok("param", "get", "STAT_BOOTCNT")["value"]
    reset = gcs.ok("param", "reset")
    assert reset["result"] == "ACCEPTED" and reset["rebooted"] is False
    assert gcs.ok("param", "get", "WPNAV_RADIUS")["value"] == 50.0
    assert gcs.ok("param", "get", "STAT_BOOTCNT")["value"] == boots
    assert gcs.ok("param", "reset", "--reboot")["rebooted"] is True
    gcs.ok("param", "set", "FS_GCS_TIMEOUT", "60")


def test_signing_key_is_needed_for_commands_on_a_signed_vehicle(tmp_path):
    key = tmp_path / "key"
    key.write_text("correct horse battery staple\n")
    port = free_port()
    proc = start_vehicle(tmp_path / "store", port, "--no-zenoh", "--signing-key", str(key))
    try:
        gcs = Gcs(port)
        gcs.wait_up()
        signed = ["--signing-key", str(key)]
        assert gcs.ok(*signed, "param", "set", "FS_GCS_TIMEOUT", "60")["value"] == 60.0
        code, _, err = gcs.run("arm")                        # unsigned: the vehicle answers DENIED
        assert code == 1 and "arm refused (DENIED)" in err
        assert gcs.ok(*signed, "arm")["result"] == "ACCEPTED"
        assert gcs.ok(*signed, "disarm")["result"] == "ACCEPTED"
    finally:
        stop_vehicle(proc)
