"""rov-gcs view's recordings read back with Rerun's reader (no browser): two vehicle processes with their own sysids
and Zenoh ports in one view, each entity tree holding its own vehicle's Zenoh truth; a mission file's planned path
drawn where the autopilot flies it (autopilot.geo, the vehicle's own conversion), and bad mission files refused."""
from __future__ import annotations

import json
import math
import signal
import socket
import subprocess
import time
from collections import defaultdict

import numpy as np
import pytest

from autopilot.geo import GeoOrigin
from autopilot.telemetry import TelemetryPublisher
from gcs_tools import processes, record
from tests.gcs_helpers import ROV_GCS, Lines, free_port, start_vehicle, stop_vehicle

HOME = (47.397742, 8.545594, 0.0)


def rrd_batches(path) -> dict[str, list]:
    from rerun.chunk import RrdReader
    out = defaultdict(list)
    for chunk in RrdReader(str(path)).store().stream():
        out[chunk.entity_path].append(chunk.to_record_batch().to_pydict())
    return dict(out)


def wait_listening(port: int, timeout: float = 300) -> None:
    """Until something accepts TCP connections on 127.0.0.1:port (a vehicle's zenoh; a first start compiles)."""
    if not processes.wait_listening(port, timeout):
        raise AssertionError(f"nothing listens on port {port} within {timeout} s")


def translations(batches) -> tuple[np.ndarray, np.ndarray]:
    rows = sorted((t.value / 1e9, row[0]) for b in batches if "Transform3D:translation" in b
                  for t, row in zip(b["sim_time"], b["Transform3D:translation"]))
    return np.array([t for t, _ in rows]), np.array([p for _, p in rows], dtype=np.float32)


@pytest.mark.slow
def test_two_vehicles_on_their_own_ports_in_one_view_each_with_its_own_truth(tmp_path):
    ports = {1: free_port(socket.SOCK_STREAM), 2: free_port(socket.SOCK_STREAM)}
    zenoh = {s: f"tcp/127.0.0.1:{p}" for s, p in ports.items()}
    vehicles, recorders, view = {}, {}, None
    rrd = tmp_path / "two.rrd"
    try:
        for sysid, depth in ((1, "1"), (2, "6")):
            (tmp_path / f"v{sysid}").mkdir()
            vehicles[sysid] = start_vehicle(tmp_path / f"v{sysid}" / "store", free_port(), "--sysid", str(sysid),
                                            "--zenoh-listen", zenoh[sysid], "--depth", depth)
        for port in ports.values():
            wait_listening(port)
        view = subprocess.Popen([ROV_GCS, "--json", "view", "--sysid", "1", "2", "--zenoh", zenoh[1], "--zenoh",
                                 zenoh[2], "--save", str(rrd), "--stale", "600"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        err = Lines(view.stderr)
        err.wait_for("listening for rov1, rov2", 120)
        for sysid in (1, 2):
            recorders[sysid] = record.Recorder(sysid, zenoh[sysid]).start()
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline and not all(r.frames > 5000 for r in recorders.values()):
            time.sleep(0.5)                                 # about 6 s of each vehicle's telemetry
        view.send_signal(signal.SIGINT)
        out, _ = view.communicate(timeout=120)
        assert view.returncode == 0, err.lines
        result = json.loads(out.strip().splitlines()[-1])
    finally:
        for r in recorders.values():
            r.stop()
        if view is not None and view.poll() is None:
            view.kill()
            view.wait()
        for v in vehicles.values():
            stop_vehicle(v)
    assert set(result["vehicles"]) == {"1", "2"}
    batches = rrd_batches(rrd)
    depths = {}
    for sysid in (1, 2):
        assert {f"/world/rov{sysid}/truth", f"/world/rov{sysid}/estimate", f"/rov{sysid}/dof/z/truth",
                f"/rov{sysid}/ekf/innovations/height", f"/rov{sysid}/ekf/innovations/velocity"} <= set(batches)
        height = [v for b in batches[f"/rov{sysid}/ekf/innovations/height"] for row in b.get("Scalars:scalars", [])
                  if row is not None for v in row if v is not None and math.isfinite(v)]
        assert height and np.all(np.abs(height) < 0.5), height[:5]   # the EKF's depth innovations, drawn
        t_rrd, p_rrd = translations(batches[f"/world/rov{sysid}/truth"])
        truth = recorders[sysid].arrays()
        order = np.argsort(truth["truth.t"])
        t_zen, eta = truth["truth.t"][order], truth["truth.eta"][order]
        common, i_rrd, i_zen = np.intersect1d(np.round(t_rrd * 1e6), np.round(t_zen * 1e6), return_indices=True)
        assert len(common) > 100, (sysid, len(t_rrd), len(t_zen))    # both heard the same frames (zenoh may drop
        # a few under load in either subscriber: congestion control "drop")
        np.testing.assert_array_equal(p_rrd[i_rrd], eta[i_zen, :3].astype(np.float32))
        depths[sysid] = float(p_rrd[0, 2])
    assert depths[2] - depths[1] > 2.0          # two different vehicles (started at 1 and 6 m), not one twice


PLAN = {
    "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
    "mission": {
        "plannedHomePosition": list(HOME), "vehicleType": 12, "firmwareType": 3, "cruiseSpeed": 0.5, "hoverSpeed": 0.5,
        "items": [
            {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True, "doJumpId": 1,
             "params": [0, 0, 0, None, HOME[0] + 9e-5, HOME[1], -2.0]},
            {"type": "SimpleItem", "command": 178, "frame": 2, "autoContinue": True, "doJumpId": 2,
             "params": [1, 0.4, -1, 0, 0, 0, 0]},
            {"type": "SimpleItem", "command": 16, "frame": 3, "autoContinue": True, "doJumpId": 3,
             "params": [0, 0, 0, None, HOME[0] + 9e-5, HOME[1] + 1.3e-4, -3.0]},
            {"type": "SimpleItem", "command": 18, "frame": 3, "autoContinue": True, "doJumpId": 4,
             "params": [2, 0, 3.0, 0, HOME[0], HOME[1] + 1.3e-4, -5.0]},
        ]},
    "geoFence": {"circles": [], "polygons": [], "version": 2}, "rallyPoints": {"points": [], "version": 2},
}


@pytest.mark.slow
def test_a_mission_plan_is_drawn_where_the_autopilot_flies_it(tmp_path):
    plan, rrd = tmp_path / "dive.plan", tmp_path / "mission.rrd"
    plan.write_text(json.dumps(PLAN))
    endpoint = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    with TelemetryPublisher(1, listen=(endpoint,)):          # a zenoh network to join (no vehicle needed)
        p = subprocess.run([ROV_GCS, "view", "--mission", str(plan), "--save", str(rrd), "--duration", "2",
                            "--zenoh", endpoint], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    batches = rrd_batches(rrd)
    points = np.array(batches["/world/mission/waypoints"][0]["Points3D:positions"][0])
    path = np.array(batches["/world/mission"][0]["LineStrips3D:strips"][0][0])
    origin = GeoOrigin(*HOME)
    nav = [it for it in PLAN["mission"]["items"] if it["command"] in (16, 18)]
    expected = [origin.ned_from_geo(it["params"][4], it["params"][5], HOME[2]) for it in nav]
    expected = np.array([[n, e, -it["params"][6]] for (n, e, _), it in zip(expected, nav)])
    np.testing.assert_allclose(points, expected, atol=1e-4)      # float32 of tens of metres
    np.testing.assert_allclose(path[0], [0, 0, 0], atol=1e-6)    # from home at the surface
    np.testing.assert_allclose(path[1:3], expected[:2], atol=1e-4)
    turns = path[3:]                       # from the circle point nearest the entry (the lead-in): 2 turns of 3 m
    centre = expected[2]
    np.testing.assert_allclose(np.hypot(turns[:, 0] - centre[0], turns[:, 1] - centre[1]), 3.0, atol=1e-4)
    assert turns[0, 2] == pytest.approx(3.0, abs=1e-4) and turns[-1, 2] == pytest.approx(5.0, abs=1e-4)
    angle = np.unwrap(np.arctan2(turns[:, 1] - centre[1], turns[:, 0] - centre[0]))
    assert angle[-1] - angle[0] == pytest.approx(2 * 2 * math.pi, abs=1e-3)     # param3 > 0: clockwise from above


@pytest.mark.slow
@pytest.mark.parametrize("text, message", [("{", "not a QGC .plan file"),
                                           (json.dumps({"mission": {"plannedHomePosition": list(HOME), "items": [
                                               {"type": "ComplexItem", "complexItemType": "survey"}]}}),
                                            "only SimpleItems")])
def test_a_bad_mission_file_is_refused_in_one_line(tmp_path, text, message):
    plan = tmp_path / "bad.plan"
    plan.write_text(text)
    p = subprocess.run([ROV_GCS, "view", "--mission", str(plan), "--save", str(tmp_path / "x.rrd"), "--duration", "1"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and message in p.stderr, p.stderr
    assert not (tmp_path / "x.rrd").exists()


def test_a_waypoints_file_gives_the_same_path_as_the_same_plan(tmp_path):
    """QGC WPL 110 and .plan are two spellings of one mission: item 0 is home in both."""
    from gcs_tools import waypoints
    from gcs_tools.view.mission import planned_path, read_mission
    plan = tmp_path / "dive.plan"
    plan.write_text(json.dumps(PLAN))
    items, home = read_mission(plan)
    wp = tmp_path / "dive.waypoints"
    waypoints.write(wp, items)
    items2, home2 = read_mission(wp)
    assert home2 == pytest.approx(home)
    for a, b in zip(planned_path(items, home), planned_path(items2, home2)):
        np.testing.assert_allclose(a, b, atol=2e-3)       # the file keeps 1e-8 degree (1 mm)
    # another NED origin (rov-vehicle --home) moves the whole path by the offset of home in it
    shifted, _ = planned_path(items, home, origin=(HOME[0] - 1e-4, HOME[1]))
    offset = GeoOrigin(HOME[0] - 1e-4, HOME[1]).ned_from_geo(HOME[0], HOME[1], 0.0)
    delta = shifted - planned_path(items, home)[0]
    np.testing.assert_allclose(delta, np.broadcast_to(offset, delta.shape), atol=2e-3)


def test_the_view_draws_the_yaw_through_180_deg_without_a_jump(tmp_path):
    """A vehicle turning from 150 to 250 deg: its truth and control/yaw frames (the wire format, decoded by the
    ground decoder) go through the view's series into a real .rrd; the yaw estimate and truth read back are the
    continuous turn with the set-point drawn beside the estimate; positions are drawn as they are."""
    import uuid

    import rerun as rr

    from autopilot.telemetry.encoding import FrameWriter
    from autopilot.telemetry.topics import BY_NAME
    from gcs_tools import telemetry
    from gcs_tools.angles import wrap_pi
    from gcs_tools.view.columns import Columns
    from gcs_tools.view.series import VehicleSeries
    path = tmp_path / "turn.rrd"
    rec = rr.RecordingStream("rov-test", recording_id=str(uuid.uuid4()))
    rec.set_sinks(rr.FileSink(str(path)))
    columns = Columns(rec)
    series = VehicleSeries(1, tuple(f"t{k}" for k in range(8)), columns)
    turn = np.radians(np.arange(150.0, 250.0, 2.0))
    times = 0.02 * np.arange(len(turn))
    truth_w, yaw_w = FrameWriter(BY_NAME["truth"]), FrameWriter(BY_NAME["control/yaw"])
    for k, (t, psi) in enumerate(zip(times, turn)):
        eta = [1.0, 2.0, 3.0, 0.1, -0.1, float(wrap_pi(psi))]
        series.on_message(telemetry.decode("rov/1/truth", truth_w.encode(t, k, eta + [0.0] * 15)))
        loop = [float(wrap_pi(psi + 0.05)), float(wrap_pi(psi)), 0.05, 1.0, 0.0, 0.0, 0.0, 1.0]
        series.on_message(telemetry.decode("rov/1/control/yaw", yaw_w.encode(t, k, loop)))
    columns.flush()
    rec.flush()
    rec.disconnect()
    batches = rrd_batches(path)

    def rows(entity):
        got = sorted((t.value / 1e9, row) for b in batches[entity] if "Scalars:scalars" in b
                     for t, row in zip(b["sim_time"], b["Scalars:scalars"]))
        return np.array([t for t, _ in got]), np.array([r for _, r in got])
    t, truth = rows("/rov1/dof/yaw/truth")
    np.testing.assert_allclose(t, times, atol=1e-9)
    np.testing.assert_allclose(truth[:, 0], turn, atol=1e-6)          # continuous through 180 deg
    t, loop = rows("/rov1/dof/yaw/loop")
    np.testing.assert_allclose(loop[:, 1], turn, atol=1e-6)           # the estimate
    np.testing.assert_allclose(loop[:, 0], turn + 0.05, atol=1e-6)    # the set-point on the same turn
    _, x = rows("/rov1/dof/x/truth")
    np.testing.assert_allclose(x[:, 0], 1.0)                          # positions as they are
