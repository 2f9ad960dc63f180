"""rov-gcs record and plot on a real flight: zenoh telemetry (loopback, multicast scouting off) and the
MAVLink stream as a .tlog, recorded while a small helix is flown, then turned into figures whose data
are checked against the recording."""
from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest
from matplotlib.image import imread
from pymavlink import mavutil

from gcs_tools import plot, record, tlog
from tests.gcs_helpers import ROV_GCS, RecordedFlight


pytestmark = pytest.mark.slow    # rov-vehicle and rov-gcs subprocesses
RADIUS, DEPTH_PER_TURN = 1.0, 0.5


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """Fly a helix while `rov-gcs record` runs; returns the paths of the recording and the tlog."""
    tmp = tmp_path_factory.mktemp("flight")
    rec_path, tlog_path = tmp / "flight.npz", tmp / "flight.tlog"
    with RecordedFlight(tmp, rec_path, tlog_path) as f:
        time.sleep(0.5)
        f.v.set_mode("GUIDED")
        time.sleep(2.0)                        # GUIDED long enough to be recorded by a slow-starting recorder
        f.v.arm()
        helix = f.v.helix(radius=RADIUS, depth_per_turn=DEPTH_PER_TURN, turns=1, speed=0.3)
        f.v.wait_mission_complete(timeout=60)
        f.v.disarm()
        time.sleep(0.5)
        meta = f.stop_recorder()
        yield {"rec": rec_path, "tlog": tlog_path, "meta": meta, "helix": helix, "dir": tmp}


def test_recording_holds_the_flight(flight):
    rec = record.load(flight["rec"])
    for topic in ("truth", "estimate", "control/x", "control/z", "control/yaw", "thrusters", "status", "events"):
        assert topic in rec.topics
    assert flight["meta"]["frames"]["truth"] > 500
    truth = rec["truth"]
    assert np.all(np.diff(truth["t"]) > 0)
    assert truth["eta"].shape == (len(truth["t"]), 6)
    modes = set(rec["status"]["mode"].astype(int))
    assert {4, 3} <= modes                                    # GUIDED, then AUTO for the helix
    assert any("Mission complete" in text for text in rec["events"]["text"])
    # The vehicle went round the helix: truth spans the circle and descended by DEPTH_PER_TURN.
    h = flight["helix"]
    status = rec["status"]
    flying = (status["mode"] == 3) & (status["armed"] > 0.5)   # AUTO and armed: disarmed, the sub sinks (W > B)
    in_auto = np.interp(truth["t"], status["t"], flying.astype(float)) == 1.0
    ne = truth["eta"][in_auto, :2] - np.array(h["centre_ne"])
    bearings = np.arctan2(ne[:, 1], ne[:, 0])
    assert np.ptp(bearings) > 1.9 * math.pi
    assert truth["eta"][in_auto, 2][-1] - h["start_depth"] == pytest.approx(DEPTH_PER_TURN, abs=0.15)


def test_tlog_is_read_by_pymavlink_and_mavlogdump(flight):
    log = mavutil.mavlink_connection(str(flight["tlog"]))
    kinds = {}
    while (m := log.recv_match()) is not None:
        kinds[m.get_type()] = kinds.get(m.get_type(), 0) + 1
    assert kinds.get("HEARTBEAT", 0) > 5 and kinds.get("ATTITUDE", 0) > 50
    assert flight["meta"]["tlog_messages"] == sum(kinds.values())
    dump = subprocess.run([sys.executable, "-m", "pymavlink.tools.mavlogdump", "--types", "HEARTBEAT",
                           str(flight["tlog"])], capture_output=True, text=True, timeout=60)
    if dump.returncode != 0:     # older pymavlink: mavlogdump is a script, not a module
        dump = subprocess.run([str(mavutil.__file__).replace("mavutil.py", "tools/mavlogdump.py"), "--types",
                               "HEARTBEAT", str(flight["tlog"])], capture_output=True, text=True, timeout=60)
    lines = [ln for ln in dump.stdout.splitlines() if "HEARTBEAT" in ln]
    assert len(lines) == kinds["HEARTBEAT"]


def saved_modes(flight) -> str:
    return json.loads((flight["dir"] / "plots" / "tracking.json").read_text())["modes"]


def test_plots_hold_the_recorded_data(flight):
    out = flight["dir"] / "plots"
    p = subprocess.run([ROV_GCS, "--json", "plot", str(flight["rec"]), "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "plotting" not in p.stderr                                 # no progress bar when stderr is a pipe
    result = json.loads(p.stdout)
    for name in ("trajectory", "errors", "attitude", "thrusters"):
        image = imread(out / f"{name}.png")
        assert image.ndim == 3 and image.shape[0] > 300 and image.shape[1] > 500
        assert np.std(image[..., :3]) > 0.05                         # not a blank canvas
    # tracking.json against the error computed here from the raw arrays.
    rec = record.load(flight["rec"])
    # the ticks all three loops recorded (the recording may stop between one tick's control/x and control/z)
    by_t = [dict(zip(rec[f"control/{a}"]["t"].tolist(), rec[f"control/{a}"]["setpoint"].tolist())) for a in "xyz"]
    t = np.array(sorted(set(by_t[0]) & set(by_t[1]) & set(by_t[2])))
    ref = np.array([[axis[ti] for axis in by_t] for ti in t])
    actual = np.column_stack([np.interp(t, rec["truth"]["t"], rec["truth"]["eta"][:, i]) for i in range(3)])
    status = rec["status"]
    last_status = np.searchsorted(status["t"], t, side="right") - 1
    at = np.clip(last_status, 0, None)
    in_auto = (last_status >= 0) & (status["mode"][at] == 3) & (status["armed"][at] > 0.5)
    keep = np.all(np.isfinite(ref), axis=1) & in_auto            # the helix armed, not the dive before it
    assert keep.sum() > 500 and saved_modes(flight) == "auto"
    rms = np.sqrt(np.mean((ref[keep] - actual[keep]) ** 2, axis=0))
    saved = json.loads((out / "tracking.json").read_text())
    assert saved == result["tracking"]
    assert [saved["rms_x_m"], saved["rms_y_m"], saved["rms_z_m"]] == pytest.approx(rms, rel=1e-9)
    assert saved["rms_3d_m"] < 0.3 and saved["samples"] == int(keep.sum())
    # The figures' lines are the recording's values.
    track = plot.tracking(rec)
    ax = plot.fig_trajectory(track).axes[0]
    ref_line, path_line = ax.lines[0], ax.lines[1]
    np.testing.assert_array_equal(ref_line.get_data_3d()[2], ref[keep, 2])
    np.testing.assert_array_equal(path_line.get_data_3d()[0], actual[keep, 0])
    th_ax = plot.fig_thrusters(rec).axes[0]
    assert len(th_ax.lines) == rec["thrusters"]["u"].shape[1] == 8
    np.testing.assert_array_equal(th_ax.lines[3].get_ydata(), rec["thrusters"]["u"][:, 3])
    hist_counts = [sum(patch.get_height() for patch in a.patches) for a in plot.fig_errors(track).axes[3:]]
    assert hist_counts == [keep.sum()] * 3


def test_plot_progress_bar_on_a_terminal(flight, tmp_path, terminal_stderr):
    terminal_stderr.attach()
    result = plot.plot_all(record.load(flight["rec"]), tmp_path)
    shown = terminal_stderr.written()
    assert "plotting: 100%" in shown and "6/6" in shown and "tracking.json" in shown
    assert "step/s" in shown or "s/step" in shown                  # tqdm's rate
    assert len(result["files"]) == 5
    plot.plot_all(record.load(flight["rec"]), tmp_path / "quiet", progress=False)     # rov-gcs plot --no-progress
    assert terminal_stderr.written() == ""


def test_plot_reads_the_tlog(flight):
    log = tlog.read(flight["tlog"])
    assert log["sysid"] == 1 and len(log["attitude"]) > 100 and len(log["position"]) > 100
    modes = set(log["mode"][:, 1].astype(int))
    assert {4, 3} <= modes                                       # GUIDED, then the helix in AUTO
    assert set(log["mode"][:, 2]) == {0.0, 1.0}                  # disarmed and armed
    assert np.all(np.diff(log["attitude"][:, 0]) >= 0)           # the vehicle's clock, in order
    out = flight["dir"] / "tlog-plots"
    p = subprocess.run([ROV_GCS, "--json", "plot", str(flight["tlog"]), "--out", str(out)], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    result = json.loads(p.stdout)
    assert result["tracking"]["modes"] == "auto" and result["tracking"]["samples"] > 10
    # The helix as the tlog saw it: set-points on the circle, the estimate within a few cm of them.
    assert result["tracking"]["rms_3d_m"] < 0.2
    # the timeline, as a recording's tracking.json has it: GUIDED, armed, AUTO (the helix), disarmed, in that order
    marks = [(m["kind"], m["text"]) for m in result["tracking"]["timeline"] if m["kind"] != "event"]
    assert [m for m in marks if m in {("mode", "GUIDED"), ("arm", "armed"), ("mode", "AUTO"), ("disarm", "disarmed")}
            ] == [("mode", "GUIDED"), ("arm", "armed"), ("mode", "AUTO"), ("disarm", "disarmed")], marks
    assert json.loads((out / "tracking.json").read_text())["timeline"] == result["tracking"]["timeline"]
    for name in ("attitude", "position", "track"):
        assert imread(out / f"{name}.png").shape[0] > 100


def test_a_reboot_and_a_stopped_vehicle_in_one_recording(tmp_path):
    """The vehicle reboots while recorded, then stops: the MCAP keeps one timeline (its clock restarted; the
    recording goes on where the first boot ended), the recorder says the telemetry stopped and still writes a
    complete file, and the tlog converts onto the same timeline."""
    from mcap.reader import make_reader

    from tests.gcs_helpers import stop_vehicle
    out, tlog_path = tmp_path / "reboot.mcap", tmp_path / "reboot.tlog"
    with RecordedFlight(tmp_path, out, tlog_path) as f:
        time.sleep(2.0)
        f.v.reboot()
        time.sleep(2.0)
        stop_vehicle(f.vehicle)
        f.vehicle = None
        assert f.err.wait_for("telemetry stopped", 60), f.err.lines
        meta = f.stop_recorder()
    assert len(meta["reboots"]) == 1 and meta["reboots"][0]["clock_before_s"] > 5.0, meta
    with open(out, "rb") as fh:
        times: dict[str, list] = {}
        for _, ch, m in make_reader(fh).iter_messages(log_time_order=False):
            times.setdefault(ch.topic, []).append(m.log_time)
    for topic in ("/rov/1/truth", "/rov/1/estimate", "/rov/1/status"):
        assert np.all(np.diff(times[topic]) >= 0), topic           # never back to 0
    assert times["/rov/1/truth"][-1] / 1e9 > meta["reboots"][0]["at_s"] + 5.0    # the second boot, after the first
    converted = tmp_path / "converted.mcap"
    subprocess.run([ROV_GCS, "convert", str(tlog_path), "--mcap", str(converted)], check=True, timeout=120,
                   capture_output=True)
    with open(converted, "rb") as fh:
        attitude = [m.log_time for _, ch, m in make_reader(fh).iter_messages(log_time_order=False)
                    if ch.topic == "/mavlink/1/ATTITUDE"]
    assert np.all(np.diff(attitude) >= 0) and attitude[-1] / 1e9 > meta["reboots"][0]["at_s"] + 5.0
    # disarmed in MANUAL throughout: no set-points to track, and the figures that need none still come
    folder = tmp_path / "plots"
    p = subprocess.run([ROV_GCS, "--json", "plot", str(out), "--out", str(folder), "--no-progress"],
                       capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr
    assert {f.name for f in folder.iterdir()} == {"attitude.png", "thrusters.png"}
    assert "no tracking figures" in json.loads(p.stderr.strip().splitlines()[-1])["note"]
    assert json.loads(p.stdout)["tracking"] is None
