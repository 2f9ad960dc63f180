"""A recording that spans a reboot keeps one timeline: gcs_tools/boot_clock.py, and what uses it (rov-gcs convert,
the recorder's .npz and MCAP)."""
from __future__ import annotations

import json
import struct
import subprocess

import numpy as np
import pytest
from mcap.reader import make_reader
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_tools import record, telemetry
from gcs_tools.boot_clock import REBOOT_BACK_S, BootClock
from tests.gcs_helpers import ROV_GCS


def test_without_a_reboot_the_timeline_is_the_vehicles_clock():
    clock = BootClock()
    times = [(s, t) for t in np.arange(0.0, 5.0, 0.1) for s in ("a", "b")]
    times.insert(7, ("b", 0.15))                  # a stream behind the others, by less than the margin
    assert [clock.time(s, t) for s, t in times] == [t for _, t in times]
    assert clock.reboots == []


def test_a_reboot_goes_on_where_the_last_boot_ended():
    clock = BootClock()
    for t in (0.0, 1.0, 2.0, 3.0):
        clock.time("a", t)
        clock.time("b", t + 0.02)
    assert clock.time("a", 0.1) == pytest.approx(3.02 + 0.1)       # a's clock went back: a new boot
    assert clock.time("b", 0.12) == pytest.approx(3.02 + 0.12)     # b is in the new boot too, not another one
    assert clock.time("c", 0.2) == pytest.approx(3.22)             # a stream first heard now: the present boot
    assert clock.reboots == [(pytest.approx(3.02), 3.0)]
    assert clock.time("a", 0.1 - REBOOT_BACK_S / 2) < clock.time("a", 0.2)   # small steps back are not boots


def _tlog(path, boots):
    """A tlog of a vehicle (sysid 1) that boots len(boots) times, running each boot's seconds: HEARTBEAT,
    ATTITUDE and SCALED_PRESSURE2 sampled 30 ms before it is sent, at 10 Hz."""
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    wall, out = 1_700_000_000_000_000, bytearray()
    for seconds in boots:
        for k in range(int(seconds * 10)):
            ms = 100 * k
            for msg in (mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_SUBMARINE, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                          0, 19, 4, 3),
                        mavlink.MAVLink_attitude_message(ms, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0),
                        mavlink.MAVLink_scaled_pressure2_message(max(0, ms - 30), 1100.0, 0.0, 2000)):
                wall += 3000
                out += struct.pack(">Q", wall) + msg.pack(mav)
    path.write_bytes(bytes(out))


def _log_times(path, topic):
    with open(path, "rb") as f:
        return [m.log_time / 1e9 for _, ch, m in make_reader(f).iter_messages(log_time_order=False)
                if ch.topic == topic]


def test_convert_stamps_each_message_on_its_own_clock_across_a_reboot(tmp_path):
    src, out = tmp_path / "reboot.tlog", tmp_path / "reboot.mcap"
    _tlog(src, [5.0, 3.0])
    p = subprocess.run([ROV_GCS, "--json", "convert", str(src), "--mcap", str(out)], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    attitude = _log_times(out, "/mavlink/1/ATTITUDE")
    pressure = _log_times(out, "/mavlink/1/SCALED_PRESSURE2")
    assert len(attitude) == 80 and np.all(np.diff(attitude) >= 0)      # one timeline, never going back
    np.testing.assert_allclose(attitude[:50], np.arange(50) * 0.1, atol=1e-9)
    np.testing.assert_allclose(attitude[50:], 4.9 + np.arange(30) * 0.1, atol=1e-9)   # from where boot 1 ended
    np.testing.assert_allclose(pressure[1:50], np.arange(1, 50) * 0.1 - 0.03, atol=1e-9)   # its own time_boot_ms
    with open(out, "rb") as f:
        logs = [m.data for _, ch, m in make_reader(f).iter_messages() if ch.topic == "/mavlink/1/log"]
    assert len(logs) == 1 and b"started again from 0" in logs[0]


def test_convert_refuses_random_bytes_its_own_input_and_a_folder(tmp_path):
    junk = tmp_path / "random.tlog"
    junk.write_bytes(np.random.default_rng(5).integers(0, 256, 200_000, dtype=np.uint8).tobytes())
    good = tmp_path / "good.tlog"
    _tlog(good, [2.0])
    before = good.read_bytes()
    (tmp_path / "folder.mcap").mkdir()
    for src, out, says in ((junk, tmp_path / "random.mcap", "no MAVLink messages"),
                           (good, good, "overwrite"), (good, tmp_path / "folder.mcap", "is a folder")):
        p = subprocess.run([ROV_GCS, "convert", str(src), "--mcap", str(out)], capture_output=True, text=True,
                           timeout=60)
        assert p.returncode == 2 and says in p.stderr, p.stderr
    assert good.read_bytes() == before
    assert sorted(f.name for f in tmp_path.iterdir()) == ["folder.mcap", "good.tlog", "random.tlog"]


def _frames(topic, times):
    return [telemetry.Message(topic, t, k, {"value": t}) for k, t in enumerate(times)]


def test_the_recorders_npz_keeps_one_timeline_across_a_reboot(tmp_path):
    rec = record.Recorder(1)
    for m in [*_frames("truth", [0.0, 1.0, 2.0]), *_frames("truth", [0.02, 1.02])]:
        rec._on_message(m)
    arrays = rec.arrays()
    np.testing.assert_allclose(arrays["truth.t"], [0.0, 1.0, 2.0, 2.02, 3.02])
    np.testing.assert_allclose(arrays["truth.value"], [0.0, 1.0, 2.0, 0.02, 1.02])   # the fields as sent
    assert json.loads(str(arrays["meta"]))["reboots"] == [{"at_s": 2.0, "clock_before_s": 2.0}]


def test_a_recording_that_cannot_start_leaves_no_file(tmp_path):
    out = tmp_path / "x.mcap"
    p = subprocess.run([ROV_GCS, "--json", "record", str(out), "--zenoh", "tcp/127.0.0.1:1", "--duration", "2"],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 3, p.stderr
    lines = [json.loads(line) for line in p.stderr.splitlines()]          # every line of stderr is JSON
    assert "note" in lines[0] and "error" in lines[-1]
    assert list(tmp_path.iterdir()) == []
