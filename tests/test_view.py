"""rov-gcs view on a real flight: a vehicle process publishing Zenoh telemetry, the view serving Rerun's web
viewer on loopback ports, headless Debian Chromium rendering it (a screenshot that is not the splash screen),
the --save recording read back with Rerun's reader against the Zenoh truth of the same run, and the view
living through a browser that disconnects and a vehicle that stops publishing."""
from __future__ import annotations

import io
import json
import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from gcs_tools import record
from gcs_tools.client import Vehicle
from tests.chromium import CHROMIUM, Chromium
from tests.gcs_helpers import ROV_GCS, Lines, free_port, start_vehicle, stop_vehicle

pytestmark = pytest.mark.slow
RENDER_TIMEOUT_S = 480        # the software rasteriser's first frame takes ~20 s on 2 idle cores, longer when loaded
ORANGE_PIXELS = 150           # pixels of the vehicle's colour (scene.TRUTH_RGB) the 3-D viewport must show


def orange_in_viewport(png: bytes) -> int:
    """Pixels of the vehicle's orange inside the 3-D view (left 58 % of the window, below the top bar)."""
    img = imread(io.BytesIO(png))[..., :3] * 255.0
    h, w = img.shape[:2]
    r, g, b = (img[60:h - 40, : int(w * 0.58), i] for i in range(3))
    return int(np.sum((r > 120) & (g > 0.3 * r) & (g < 0.65 * r) & (b < 0.3 * r)))


def loopback_listeners(ports: set[int]) -> dict[int, str]:
    """Local address of each listening TCP socket on one of `ports` (from /proc/net/tcp and tcp6)."""
    found = {}
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, port = local.rsplit(":", 1)
            if state == "0A" and int(port, 16) in ports:
                found[int(port, 16)] = addr
    return found


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    if CHROMIUM is None:
        pytest.skip("Debian's chromium is not installed (apt-get install chromium; .ci/run installs it)")
    tmp = tmp_path_factory.mktemp("view")
    cmd_port, zenoh_port = free_port(), free_port(socket.SOCK_STREAM)
    grpc_port, web_port = free_port(socket.SOCK_STREAM), free_port(socket.SOCK_STREAM)
    zenoh = f"tcp/127.0.0.1:{zenoh_port}"
    # at 3x: the view draws every topic (45 ms of CPU a simulated second at 10x, docs/view.md) on a machine the other
    # test workers share; the picture and the data checks need the flight, not its speed
    vehicle = start_vehicle(tmp / "store", cmd_port, "--zenoh-listen", zenoh, "--depth", "2", speedup=3)
    truth = record.Recorder(1, zenoh)
    rrd = tmp / "view.rrd"
    view = browser = None
    out: dict = {"tmp": tmp}
    try:
        with Vehicle(f"udpin:127.0.0.1:{cmd_port}", timeout=30) as v:
            view = subprocess.Popen([ROV_GCS, "--json", "view", "--web", "--zenoh", zenoh, "--grpc-port", str(grpc_port),
                                     "--web-port", str(web_port), "--save", str(rrd), "--stale", "3"],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            err = Lines(view.stderr)
            said = json.loads(err.wait_for("open http", 60))["note"]    # under --json a note is JSON too
            url = said.split("open ", 1)[1].strip()
            truth.start()
            out["listeners"] = loopback_listeners({grpc_port, web_port})
            v.set_mode("GUIDED")
            v.arm()
            out["helix"] = v.helix(radius=1.5, depth_per_turn=0.5, turns=2, speed=0.3)
            # the software rasteriser's work grows with the pixels: the README's picture full size, the test's smaller
            browser = Chromium(url, *((1600, 900) if os.environ.get("VIEW_SCREENSHOT") else (1120, 630)))
            deadline, best = time.monotonic() + RENDER_TIMEOUT_S, (-1, b"")
            while time.monotonic() < deadline:
                time.sleep(3)
                try:
                    png = browser.screenshot()
                except TimeoutError:                   # a starved renderer: try again until the deadline
                    continue
                count = orange_in_viewport(png)
                best = max(best, (count, png))
                if count >= ORANGE_PIXELS:
                    time.sleep(6)                  # a few more seconds of flight and trail for the picture
                    try:
                        later = browser.screenshot()
                        best = max(best, (orange_in_viewport(later), later))
                    except TimeoutError:           # a starved renderer: the first picture stands
                        pass
                    break
            out["orange"], out["png"] = best
            (tmp / "view.png").write_bytes(best[1])
            if os.environ.get("VIEW_SCREENSHOT") and best[0] >= ORANGE_PIXELS:   # how docs/img/view.png is made
                shutil.copy(tmp / "view.png", os.environ["VIEW_SCREENSHOT"])
            browser.close()                                # the viewer disconnects ...
            browser = None
            time.sleep(3)
            out["alive_after_disconnect"] = view.poll() is None
        stop_vehicle(vehicle)                              # ... and the vehicle stops publishing
        # the view says so --stale 3 s after the last frame it drew: a view starved of CPU (three test workers beside
        # Chromium's software rasteriser) still draws a backlog first, seen to pass 30 s under extra load
        out["stall"] = err.wait_for("telemetry stopped", 120)
        out["alive_after_stall"] = view.poll() is None
        truth.stop()
        view.send_signal(signal.SIGINT)
        stdout, _ = view.communicate(timeout=60)
        out["code"], out["result"] = view.returncode, json.loads(stdout.strip().splitlines()[-1])
        out["stderr"], out["rrd"], out["truth"] = err.lines, rrd, truth.arrays()
        yield out
    finally:
        if browser is not None:
            browser.close()
        if view is not None and view.poll() is None:
            view.kill()
            view.wait()
        truth.stop()
        stop_vehicle(vehicle)


def test_the_browser_renders_the_vehicle(flight):
    assert flight["orange"] >= ORANGE_PIXELS, f"3-D view not rendered (splash screen?): see {flight['tmp']}/view.png"


def test_the_viewer_listens_on_loopback_only(flight):
    assert len(flight["listeners"]) == 2, flight["listeners"]
    assert set(flight["listeners"].values()) == {"0100007F"}       # 127.0.0.1 in /proc/net/tcp's byte order


def test_the_view_outlives_a_disconnected_browser_and_a_silent_vehicle(flight):
    assert flight["alive_after_disconnect"] and flight["alive_after_stall"]
    assert "still serving" in flight["stall"]
    assert flight["code"] == 0, flight["stderr"]
    frames = flight["result"]["vehicles"]["1"]["frames"]
    assert set(frames) >= {"truth", "estimate", "control/z", "thrusters", "status", "sensors/imu"}


def rrd_translations(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """(sim_time [s], translation (n, 3)) of every Transform3D logged on entity, read with Rerun's own reader."""
    from rerun.chunk import RrdReader
    times, points = [], []
    for chunk in RrdReader(str(path)).store().stream():
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch().to_pydict()
        times += [t.value / 1e9 for t in batch["sim_time"]]
        points += [row[0] for row in batch["Transform3D:translation"]]
    order = np.argsort(times)
    return np.asarray(times)[order], np.asarray(points, dtype=np.float32)[order]


def test_saved_positions_equal_the_zenoh_truth_at_the_same_times(flight):
    t_rrd, p_rrd = rrd_translations(flight["rrd"], "/world/rov1/truth")
    order = np.argsort(flight["truth"]["truth.t"])
    t_zen, eta = flight["truth"]["truth.t"][order], flight["truth"]["truth.eta"][order]
    assert len(t_rrd) > 500
    common, i_rrd, i_zen = np.intersect1d(np.round(t_rrd * 1e6), np.round(t_zen * 1e6), return_indices=True)
    assert len(common) > 500                                            # both heard the same frames (a loaded
    # machine may drop a few frames in either subscriber: zenoh congestion control is "drop")
    np.testing.assert_array_equal(p_rrd[i_rrd], eta[i_zen, :3].astype(np.float32))
    assert np.ptp(p_rrd[:, 0]) > 1.0                                    # the helix moved it


def test_a_port_in_use_is_refused_with_one_line(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        p = subprocess.run([ROV_GCS, "view", "--web", "--grpc-port", str(port), "--web-port", str(free_port(socket.SOCK_STREAM)),
                            "--duration", "1"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert len(p.stderr.strip().splitlines()) == 1 and f"port {port}" in p.stderr and "--grpc-port" in p.stderr
