"""rov-gcs file formats and pure helpers: QGC WPL 110, .parm/.params, recordings, modes, signing keys."""
from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_tools import client, faults, paramfile, plot, record, waypoints
from gcs_tools.waypoints import Waypoint

MAVPROXY_WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t0.000000\t1
1\t0\t3\t16\t2.0\t0.5\t0\t0\t47.3978\t8.5457\t-5.0\t1
2\t0\t1\t18\t1\t0\t-3\t0\t4.25\t-1.5\t6.0\t1
3\t0\t2\t178\t1\t0.3\t-1\t0\t0\t0\t0\t1
"""


def test_waypoint_file_round_trip_and_wire_scaling(tmp_path):
    items = waypoints.parse(MAVPROXY_WPL)
    assert [w.command for w in items] == [16, 16, 18, 178]
    path = tmp_path / "m.waypoints"
    waypoints.write(path, items)
    assert waypoints.read(path) == items
    f = items[1].to_message_fields()
    assert (f["x"], f["y"], f["z"]) == (473978000, 85457000, -5.0)      # degrees * 1e7, altitude m
    f = items[2].to_message_fields()
    assert (f["x"], f["y"], f["param3"]) == (42500, -15000, -3.0)       # LOCAL_NED metres * 1e4
    msg = mavlink.MAVLink_mission_item_int_message(1, 1, 2, 1, 18, 0, 1, 1, 0, -3, 0, 42500, -15000, 6.0, 0)
    assert waypoints.from_message(msg) == items[2]


@pytest.mark.parametrize("text, problem", [
    ("QGC WPL 120\n", "line 1: expected 'QGC WPL 110'"),
    ("QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t1\t2\t3\n", "line 2: expected 12 fields"),
    ("QGC WPL 110\n1\t0\t0\t16\t0\t0\t0\t0\t1\t2\t3\t1\n", "line 2: item number 1, expected 0"),
    ("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\t0\tnorth\t2\t3\t1\n", "line 2: a field is not a number"),
    ("QGC WPL 110\n0\t0\t0\t16\t0\t0\t0\t0\tnan\t2\t3\t1\n", "x, y, z must be finite"),
    ("QGC WPL 110\n", "no mission items"),
])
def test_bad_waypoint_files_name_the_line(text, problem):
    with pytest.raises(waypoints.WaypointFileError) as e:
        waypoints.parse(text, "plan.txt")
    assert problem in str(e.value) and str(e.value).startswith("plan.txt: ")


def test_parm_reads_mavproxy_and_mission_planner_shapes(tmp_path):
    p = tmp_path / "a.parm"
    p.write_text("# saved\nWPNAV_SPEED      75.500000\nARMING_CHECK,0x1\nfs_gcs_enable 3  # comment\n")
    entries = paramfile.read(p)
    assert [(e.name, e.value, e.type) for e in entries] == [("WPNAV_SPEED", 75.5, None), ("ARMING_CHECK", 1.0, None),
                                                             ("FS_GCS_ENABLE", 3.0, None)]


def test_parameter_files_round_trip_both_formats(tmp_path):
    values = {"WPNAV_SPEED": (75.5, 9), "FS_GCS_ENABLE": (3.0, 2), "EK3_GBIAS_P_NSE": (1e-07, 9),
              "BATT_CAPACITY": (18000.0, 6)}
    for ext in (".parm", ".params"):
        path = tmp_path / f"x{ext}"
        paramfile.write(path, values, sysid=3)
        back = {e.name: e.value for e in paramfile.read(path)}
        assert all(paramfile.same_value(back[n], v) for n, (v, _) in values.items()) and set(back) == set(values)
    qgc = (tmp_path / "x.params").read_text().splitlines()
    assert "3\t1\tFS_GCS_ENABLE\t3\t2" in qgc and qgc[0].startswith("#")
    assert (tmp_path / "x.parm").read_text().splitlines()[0] == "BATT_CAPACITY    18000"


@pytest.mark.parametrize("name, text, problem", [
    ("a.parm", "WPNAV_SPEED fast\n", "line 1: WPNAV_SPEED: 'fast' is not a finite number"),
    ("a.parm", "WPNAV_SPEED 1 2\n", "line 1: expected 'NAME VALUE'"),
    ("a.parm", "WPNAV_SPEED 1\nWPNAV_SPEED 2\n", "line 2: WPNAV_SPEED appears again (first on line 1)"),
    ("a.parm", "WPNAV_SPEED inf\n", "not a finite number"),
    ("a.parm", "A_NAME_FAR_TOO_LONG_X 1\n", "is not a parameter name"),
    ("a.params", "1 1 WPNAV_SPEED 50\n", "line 1: expected 'sysid compid NAME VALUE TYPE'"),
    ("a.parm", "# only a comment\n", "no parameters in the file"),
    ("a.txt", "WPNAV_SPEED 50\n", "unknown parameter file type"),
])
def test_bad_parameter_files_are_refused_whole(tmp_path, name, text, problem):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(paramfile.ParamFileError) as e:
        paramfile.read(path)
    assert problem in str(e.value) and str(path) in str(e.value)


def test_parameter_diff_compares_at_float32():
    d = paramfile.diff({"A": 0.1, "B": 2.0, "C": 1.0}, {"A": float(np.float32(0.1)), "B": 2.5, "D": 4.0})
    assert d == {"changed": [("B", 2.0, 2.5)], "missing": ["C"], "not_in_file": ["D"]}


def test_mode_names_and_numbers():
    assert client.mode_number("alt_hold") == 2 and client.mode_number("19") == 19 and client.mode_number(21) == 21
    for bad in ("FLY", 5, "99"):
        with pytest.raises(client.BadInput, match="unknown mode"):
            client.mode_number(bad)


def test_signing_key_forms_match_the_vehicles(tmp_path):
    import hashlib
    raw = bytes(range(32))
    (tmp_path / "raw").write_bytes(raw)
    (tmp_path / "hex").write_text(raw.hex() + "\n")
    (tmp_path / "pass").write_text("correct horse\n")
    assert client.load_signing_key(tmp_path / "raw") == raw
    assert client.load_signing_key(tmp_path / "hex") == raw
    assert client.load_signing_key(tmp_path / "pass") == hashlib.sha256(b"correct horse").digest()
    (tmp_path / "empty").write_text("\n")
    with pytest.raises(client.BadInput, match="empty"):
        client.load_signing_key(tmp_path / "empty")


def test_bad_client_settings_are_refused():
    with pytest.raises(client.BadInput):
        client.Vehicle(timeout=0)
    with pytest.raises(client.BadInput):
        client.Vehicle(heartbeat_hz=1000)
    v = client.Vehicle()
    v.speedup = 10.0
    assert v.heartbeat_period() == pytest.approx(1 / 20)          # 2 Hz of the vehicle's clock
    v.speedup = 0.2
    assert v.heartbeat_period() == pytest.approx(1.0)             # never below 1 Hz of wall time


def _synthetic_recording(tmp_path, missing=()):
    """A recording built through Recorder with telemetry Messages (as the zenoh callback gets them);
    `missing` lists (axis, tick index) control frames left out."""
    from gcs_tools.telemetry import Message
    rec = record.Recorder(sysid=2, endpoint="tcp/127.0.0.1:1")
    t = np.arange(0.0, 10.0, 0.02)
    rng = np.random.default_rng(5)
    ref = np.column_stack([np.cos(t), np.sin(t), 0.1 * t])
    noise = rng.normal(0.0, 0.05, ref.shape)
    for i, ti in enumerate(t):
        eta = np.r_[ref[i] + noise[i], 0.0, 0.0, 0.0]
        rec._on_message(Message("truth", ti, i, {"eta": eta, "nu": np.zeros(6), "nu_dot": np.zeros(6),
                                                 "current_ned": np.zeros(3)}))
        for k, a in enumerate("xyz"):
            if (a, i) in missing:
                continue
            rec._on_message(Message(f"control/{a}", ti, i, {"setpoint": ref[i, k], "measurement": eta[k],
                                                            "error": 0.0, "p": 0.0, "i": 0.0, "d": 0.0,
                                                            "ff": 0.0, "output": 0.0}))
    rec._on_message(Message("events", 1.0, 0, {"severity": 6, "text": "Arming motors"}))
    rec.started = rec.stopped = 0.0
    path = tmp_path / "r.npz"
    rec.save(path)
    return path, noise


def test_recording_format_and_tracking_figures(tmp_path):
    path, noise = _synthetic_recording(tmp_path)
    rec = record.load(path)
    assert rec.meta["sysid"] == 2 and rec.meta["frames"]["truth"] == 500 and rec.meta["lost"]["truth"] == 0
    assert rec["events"]["text"].tolist() == ["Arming motors"]
    merit = plot.figures_of_merit(plot.tracking(rec))
    expected = np.sqrt(np.mean(noise ** 2, axis=0))
    assert [merit["rms_x_m"], merit["rms_y_m"], merit["rms_z_m"]] == pytest.approx(expected, rel=1e-9)
    assert merit["rms_3d_m"] == pytest.approx(math.sqrt(np.sum(expected ** 2)), rel=1e-9)
    with pytest.raises(KeyError, match="no 'thrusters' topic"):
        rec["thrusters"]


def test_tracking_pairs_the_axes_by_tick_time(tmp_path):
    """A recording that starts after one tick's control/x and stops before another's control/z (zenoh frames
    of a tick arrive one by one): the axes are paired on the ticks all three hold, never shifted by one."""
    path, noise = _synthetic_recording(tmp_path, missing={("z", 0), ("x", 499), ("y", 250)})
    track = plot.tracking(record.load(path))
    kept = np.setdiff1d(np.arange(500), [0, 250, 499])
    assert np.array_equal(track["t"], np.arange(0.0, 10.0, 0.02)[kept])
    np.testing.assert_allclose(track["error"], noise[kept], atol=1e-12)   # actual - reference


def test_not_a_recording_is_refused(tmp_path):
    bad = tmp_path / "x.npz"
    np.savez(bad, a=np.zeros(3))
    with pytest.raises(record.RecordingError, match="no recording metadata"):
        record.load(bad)
    np.savez(bad, meta=np.array(json.dumps({"format": "other", "version": 1})))
    with pytest.raises(record.RecordingError, match="format 'other'"):
        record.load(bad)
    (tmp_path / "y.npz").write_text("hello")
    with pytest.raises(record.RecordingError, match="not a recording: rov-gcs record writes MCAP or .npz files") as e:
        record.load(tmp_path / "y.npz")
    assert "this one is text" in str(e.value) and "pickle" not in str(e.value)
    (tmp_path / "z.npz").write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(record.RecordingError, match="not a readable recording"):
        record.load(tmp_path / "z.npz")




@pytest.mark.parametrize("kind, args, options, current, wanted", [
    ("thruster", ["3"], {"off": True}, {"SIM_ENGINE_FAIL": 1}, {"SIM_ENGINE_FAIL": 5, "SIM_ENGINE_MUL": 0.0}),
    ("thruster", ["3"], {}, {"SIM_ENGINE_FAIL": 0}, {"SIM_ENGINE_FAIL": 4, "SIM_ENGINE_MUL": 0.0}),
    ("thruster", ["1"], {"scale": 0.5}, {"SIM_ENGINE_FAIL": 0}, {"SIM_ENGINE_FAIL": 1, "SIM_ENGINE_MUL": 0.5}),
    ("thruster", ["3"], {"on": True}, {"SIM_ENGINE_FAIL": 5}, {"SIM_ENGINE_FAIL": 1}),
    ("thruster", ["3"], {"on": True}, {"SIM_ENGINE_FAIL": 4}, {"SIM_ENGINE_FAIL": 0, "SIM_ENGINE_MUL": 1.0}),
    ("dvl", ["dropout"], {}, {}, {"SIM_DVL_DISABLE": 1}),
    ("dvl", ["bias", "0.1", "0", "-0.05"], {}, {}, {"SIM_DVL_VBIAS_X": 0.1, "SIM_DVL_VBIAS_Y": 0.0, "SIM_DVL_VBIAS_Z": -0.05}),
    ("position", ["ok"], {}, {}, {"SIM_GPS_DISABLE": 0}),
    ("depth", ["bias", "0.5"], {}, {}, {"SIM_DEPTH_BIAS": 0.5}),
    ("leak", [], {}, {}, {"SIM_LEAK": 1}),
    ("leak", [], {"off": True}, {}, {"SIM_LEAK": 0}),
])
def test_fault_commands_are_the_sim_parameters_they_set(kind, args, options, current, wanted):
    assert faults.changes(kind, args, current, **options) == wanted


@pytest.mark.parametrize("kind, args, options, problem", [
    ("thruster", [], {}, "usage: fault thruster N"),
    ("thruster", ["3"], {"off": True, "on": True}, "one of --off, --on, --scale"),
    ("thruster", ["2"], {"scale": 1.5}, "in 0..1"),
    ("dvl", ["bias", "1"], {}, "needs 3 numbers"),
    ("depth", ["sideways"], {}, "usage: fault depth dropout | ok | bias D [m]"),
    ("gremlin", [], {}, "unknown fault 'gremlin'"),
])
def test_fault_command_lines_that_name_no_fault_are_refused(kind, args, options, problem):
    with pytest.raises(faults.FaultUsage, match=re.escape(problem)):
        faults.changes(kind, args, {}, **options)


def test_fault_clear_heals_every_fault_the_vehicle_has():
    current = {n: 1.0 for n in faults.HEALTHY}
    assert faults.changes("clear", [], current) == faults.HEALTHY


def test_the_ground_knows_every_fault_parameters_healthy_value():
    from sim.sitl import faults as vehicle_faults
    assert faults.HEALTHY == vehicle_faults.DEFAULTS
