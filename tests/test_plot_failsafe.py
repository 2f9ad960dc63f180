"""`rov-gcs plot` of a run that failsafed: the disarm and the mode changes are marked on the time axes, and
the tracking figures cover the segment armed in AUTO, not the sinking after the failsafe. A real flight:
rov-vehicle with Zenoh on loopback, a real Recorder, the GCS dropped mid-helix (FS_GCS_ENABLE 2: disarm)."""
from __future__ import annotations

import json
import socket
import subprocess
import time

import numpy as np
import pytest
from matplotlib.image import imread
from pymavlink import mavutil

from gcs_tools import plot, record
from gcs_tools.client import Vehicle
from gcs_tools.lab.metrics import tracking_error
from tests.gcs_helpers import ROV_GCS, free_port, start_vehicle, stop_vehicle

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def failsafed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("failsafe")
    port, zenoh_port = free_port(), free_port(socket.SOCK_STREAM)
    zenoh = f"tcp/127.0.0.1:{zenoh_port}"
    vehicle = start_vehicle(tmp / "store", port, "--zenoh-listen", zenoh, "--depth", "1")
    rec = record.Recorder(1, zenoh)
    try:
        with Vehicle(f"udpin:127.0.0.1:{port}", timeout=120) as v:
            v.wait_ready(timeout=120)
            rec.start()
            time.sleep(1.0)
            v.set_mode("GUIDED")
            v.arm()
            helix = v.helix(radius=1.0, depth_per_turn=0.5, turns=1, speed=0.3)     # AUTO holds its end after
            v.wait_for(lambda s: s["HEARTBEAT"].custom_mode == plot.AUTO, timeout=30, what="AUTO")
            time.sleep(2.0)
        # The GCS is gone: FS_GCS_TIMEOUT (5 s, of wall time under rov-vehicle) later the vehicle disarms, in
        # AUTO. A passive pymavlink listener (it sends no heartbeat) waits for it.
        watcher = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
        try:
            deadline = time.monotonic() + 90
            while time.monotonic() < deadline:
                hb = watcher.recv_match(type="HEARTBEAT", blocking=True, timeout=5)
                if hb is not None and not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                    break
            else:
                pytest.fail("the vehicle did not disarm on losing the GCS")
        finally:
            watcher.close()
        time.sleep(1.0)
        rec.stop()
        path = tmp / "failsafed.npz"
        rec.save(path)
        yield {"rec": path, "dir": tmp, "helix": helix}
    finally:
        rec.stop()
        stop_vehicle(vehicle)


def test_the_timeline_holds_the_mode_changes_and_the_failsafe_disarm(failsafed):
    marks = plot.timeline(record.load(failsafed["rec"]))
    texts = [m["text"] for m in marks]
    assert "GUIDED" in texts and "AUTO" in texts and "armed" in texts and "disarmed" in texts
    assert "failsafe: GCS lost" in texts
    when = {m["text"]: m["t"] for m in marks}
    assert when["GUIDED"] <= when["armed"] <= when["AUTO"] < when["failsafe: GCS lost"] <= when["disarmed"]


def test_plot_reports_the_tracking_segment_and_marks_the_disarm(failsafed):
    out = failsafed["dir"] / "plots"
    p = subprocess.run([ROV_GCS, "plot", str(failsafed["rec"]), "--out", str(out), "--no-progress"],
                       capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, p.stderr
    saved = json.loads((out / "tracking.json").read_text())
    rec = record.load(failsafed["rec"])
    marks = {m["text"]: m["t"] for m in plot.timeline(rec)}
    assert saved["modes"] == "auto" and saved["segment"].startswith("AUTO and armed, ")
    assert "segment: AUTO and armed" in p.stdout and "disarmed" in p.stdout.split("timeline:")[1]
    # The statistics are those of the samples armed in AUTO: none after the disarm, and computed as
    # actual - reference from the raw arrays here.
    track = plot.tracking(rec)
    assert track["t"][0] >= marks["AUTO"] and track["t"][-1] < marks["disarmed"]
    by_t = [dict(zip(rec[f"control/{a}"]["t"].tolist(), rec[f"control/{a}"]["setpoint"].tolist())) for a in "xyz"]
    status = rec["status"]
    t = np.array(sorted(set(by_t[0]) & set(by_t[1]) & set(by_t[2])))
    i = np.searchsorted(status["t"], t, side="right") - 1
    ok = (i >= 0) & (status["mode"][np.clip(i, 0, None)] == plot.AUTO) & (status["armed"][np.clip(i, 0, None)] > 0.5)
    ref = np.array([[axis[ti] for axis in by_t] for ti in t[ok]])
    actual = np.column_stack([np.interp(t[ok], rec["truth"]["t"], rec["truth"]["eta"][:, k]) for k in range(3)])
    e = actual - ref
    assert saved["samples"] == int(ok.sum()) > 100
    assert saved["mean_x_m"] == pytest.approx(float(np.mean(e[:, 0])), abs=1e-9)      # the sign, not only RMS
    assert saved["rms_z_m"] == pytest.approx(float(np.sqrt(np.mean(e[:, 2] ** 2))), rel=1e-9)
    np.testing.assert_array_equal(track["error"], tracking_error(actual, ref))
    assert saved["error_sign"] == "actual - reference"
    # After the disarm the vehicle sinks (W > B): with every sample the figures would be far worse.
    everything = plot.figures_of_merit(plot.tracking(rec, all_modes=True))
    assert everything["samples"] > saved["samples"] and everything["max_z_m"] > saved["max_z_m"]
    # The figures: the disarm drawn on every time axis of attitude.png, images written and not blank.
    fig = plot.fig_attitude(rec, plot.timeline(rec), (track["t"][0], track["t"][-1]))
    for ax in fig.axes:
        xs = [line.get_xdata()[0] for line in ax.lines if len(line.get_xdata()) == 2
              and line.get_xdata()[0] == line.get_xdata()[1]]
        assert marks["disarmed"] in xs and marks["AUTO"] in xs
        assert ax.get_xlabel() in ("", "time [s, vehicle clock]") and ax.get_ylabel().endswith("]")
    for name in ("trajectory", "errors", "attitude", "thrusters"):
        image = imread(out / f"{name}.png")
        assert image.shape[0] > 300 and np.std(image[..., :3]) > 0.05
