"""MCAP recordings on a real flight: `rov-gcs record FILE.mcap --tlog` beside the vehicle, read back with the
`mcap` reader and the schemas stored in the file; the tlog the vehicle sent converted with `rov-gcs convert`;
both opened by Rerun's own `rerun mcap convert`; bad tlogs refused or converted as far as they go."""
from __future__ import annotations

import json
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import rerun_cli
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from pymavlink import mavutil

from gcs_tools import plot, record
from tests.gcs_helpers import ROV_GCS, RecordedFlight

pytestmark = pytest.mark.slow
RERUN = str(Path(rerun_cli.__file__).parent / "rerun")


def messages(path: Path) -> list[tuple]:
    """(schema name, schema encoding, topic, log_time, publish_time, decoded) of every message in the file."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(s.name, s.encoding, c.topic, m.log_time, m.publish_time, d)
                for s, c, m, d in reader.iter_decoded_messages()]


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mcap")
    mcap_path, tlog_path = tmp / "flight.mcap", tmp / "flight.tlog"
    with RecordedFlight(tmp, mcap_path, tlog_path, connect_timeout=30) as f:
        truth = record.Recorder(1, f.zenoh)
        truth.start()
        try:
            time.sleep(1.0)
            f.v.set_mode("GUIDED")
            f.v.arm()
            f.v.helix(radius=1.0, depth_per_turn=0.5, turns=1, speed=0.3)
            time.sleep(6.0)                               # some 60 s of flight at --speedup 10
            f.v.disarm()                                  # an event the recorder has surely heard
            time.sleep(1.0)
            meta = f.stop_recorder()
        finally:
            truth.stop()
        yield {"mcap": mcap_path, "tlog": tlog_path, "meta": meta, "truth": truth.arrays(), "tmp": tmp}


def test_every_channel_has_a_foxglove_or_telemetry_schema_and_decodes(flight):
    found = messages(flight["mcap"])
    schemas = {name for name, *_ in found}
    assert {"foxglove.FrameTransform", "foxglove.PoseInFrame", "foxglove.Log", "rov.telemetry.Truth",
            "rov.telemetry.Estimate", "rov.telemetry.ControlZ", "rov.telemetry.Thrusters"} <= schemas
    assert all(name.startswith(("foxglove.", "rov.telemetry.")) for name in schemas), schemas
    assert {enc for _, enc, *_ in found} == {"protobuf"}
    assert all(decoded is not None for *_, decoded in found)
    assert flight["meta"]["frames"]["truth"] > 100


def test_timestamps_are_simulated_time_and_increase(flight):
    by_topic: dict[str, list] = {}
    for name, _, topic, log_time, publish_time, decoded in messages(flight["mcap"]):
        by_topic.setdefault(topic, []).append(log_time)
        assert log_time == publish_time
        if name.startswith("rov.telemetry."):
            assert log_time == round(decoded.time_s * 1e9)       # the frame's own simulated time
    for topic, times in by_topic.items():
        assert np.all(np.diff(times) >= 0), topic
    assert np.all(np.diff(by_topic["/rov/1/truth"]) > 0)
    # simulated, not wall-clock: the vehicle's clock started at 0 a minute or two ago (wall time is ~1.8e18 ns)
    assert by_topic["/rov/1/truth"][-1] < 3600e9


def test_the_truth_pose_equals_the_zenoh_truth(flight):
    poses = [(t, d.pose.position) for name, _, topic, t, _, d in messages(flight["mcap"]) if topic == "/rov/1/truth/pose"]
    t_mcap = np.array([t for t, _ in poses]) / 1e9
    p_mcap = np.array([[p.x, p.y, p.z] for _, p in poses])
    order = np.argsort(flight["truth"]["truth.t"])
    t_zen, eta = flight["truth"]["truth.t"][order], flight["truth"]["truth.eta"][order]
    i = np.searchsorted(t_zen, t_mcap).clip(0, len(t_zen) - 1)
    same = np.abs(t_zen[i] - t_mcap) < 1e-9
    assert same.sum() > 100
    np.testing.assert_array_equal(p_mcap[same], eta[i[same], :3])


def test_plot_reads_the_mcap_as_it_reads_the_npz(flight, tmp_path):
    rec = record.load(flight["mcap"])
    assert {"truth", "estimate", "control/x", "status", "events", "thrusters"} <= set(rec.topics)
    assert rec["truth"]["eta"].shape == (len(rec["truth"]["t"]), 6)
    assert len(rec["events"]["text"]) > 0 and all(isinstance(t, str) for t in rec["events"]["text"])
    result = plot.plot_all(rec, tmp_path, progress=False)
    assert result["tracking"]["samples"] > 100


def tlog_depths(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """time_boot_ms-clock [s] and depth [m] of each VFR_HUD in a tlog, read with pymavlink (the clock is the
    last time_boot_ms before it, as the converter documents)."""
    log = mavutil.mavlink_connection(str(path), notimestamps=False)
    clock, t, d = None, [], []
    while (msg := log.recv_match(blocking=False)) is not None:
        if hasattr(msg, "time_boot_ms"):
            clock = msg.time_boot_ms / 1e3 if clock is None else max(clock, msg.time_boot_ms / 1e3)
        if msg.get_type() == "VFR_HUD" and clock is not None:
            t.append(clock)
            d.append(-msg.alt)
    return np.array(t), np.array(d)


def test_the_vehicles_tlog_converts_and_its_depth_is_the_tlogs(flight, tmp_path):
    out = tmp_path / "tlog.mcap"
    p = subprocess.run([ROV_GCS, "--json", "convert", str(flight["tlog"]), "--mcap", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    found = messages(out)
    assert {"foxglove.FrameTransform", "foxglove.PoseInFrame", "mavlink.ATTITUDE", "mavlink.SERVO_OUTPUT_RAW",
            "rov.mavlink.Depth"} <= {name for name, *_ in found}
    depth = [(t / 1e9, d.depth_m) for name, _, topic, t, _, d in found if topic == "/mavlink/1/depth"]
    t_tlog, d_tlog = tlog_depths(flight["tlog"])
    assert len(depth) == len(d_tlog) > 20
    np.testing.assert_allclose([t for t, _ in depth], t_tlog, atol=1e-9)
    np.testing.assert_array_equal([d for _, d in depth], d_tlog)


def test_rerun_opens_our_mcap_files(flight, tmp_path):
    converted = tmp_path / "tlog.mcap"
    subprocess.run([ROV_GCS, "convert", str(flight["tlog"]), "--mcap", str(converted)], check=True, timeout=120,
                   capture_output=True)
    from rerun.chunk import RrdReader
    for path in (flight["mcap"], converted):
        rrd = tmp_path / (path.stem + ".rrd")
        p = subprocess.run([RERUN, "mcap", "convert", str(path), "-o", str(rrd)], capture_output=True, text=True,
                           timeout=120)
        assert p.returncode == 0, p.stderr
        entities = {chunk.entity_path for chunk in RrdReader(str(rrd)).store().stream()}
        assert "/tf" in entities or any(e.endswith("/pose") for e in entities), sorted(entities)


def test_a_truncated_tlog_converts_what_it_holds(flight, tmp_path):
    data = flight["tlog"].read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[: len(data) // 2 + 7])           # ends inside a frame
    out = tmp_path / "cut.mcap"
    p = subprocess.run([ROV_GCS, "--json", "convert", str(cut), "--mcap", str(out)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert 0 < json.loads(p.stdout)["messages"] and messages(out)


def test_a_file_that_is_not_mavlink_is_refused_and_writes_nothing(tmp_path):
    junk = tmp_path / "junk.tlog"
    junk.write_bytes(bytes(range(256)) * 40)
    out = tmp_path / "junk.mcap"
    p = subprocess.run([ROV_GCS, "convert", str(junk), "--mcap", str(out)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert len(p.stderr.strip().splitlines()) == 1 and "no MAVLink messages" in p.stderr
    assert not out.exists() and not (tmp_path / "junk.mcap.part").exists()
