"""rov-gcs and other ground programs sharing vehicles and ports: two vehicles on one port (--sysid chooses,
and a run says whom it talked to), a udpin port another program holds (refused, not split), and the
recorder that beats (the vehicle's GCS failsafe holds off while only the recorder runs).

Real rov-vehicle processes at --speedup 10 on loopback, real rov-gcs runs, a real pymavlink listener."""
from __future__ import annotations

import json
import signal
import socket
import subprocess
import time

import pytest
from pymavlink import mavutil

from tests.gcs_helpers import ROV_GCS, Gcs, Lines, free_port, start_vehicle, stop_vehicle

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def two_vehicles(tmp_path_factory):
    """Vehicles of sysid 1 and 2 both sending to one udp port."""
    port = free_port()
    procs = [start_vehicle(tmp_path_factory.mktemp(f"vehicle{i}") / "store", port, "--no-zenoh", "--sysid", str(i))
             for i in (1, 2)]
    try:
        gcs = Gcs(port)
        for sysid in (1, 2):              # both up (a first start compiles; a loaded machine takes minutes)
            gcs.ok("--timeout", "300", "--sysid", str(sysid), "wait", "ready", "--timeout", "300", timeout=700)
        yield gcs
    finally:
        for p in procs:
            stop_vehicle(p)


def test_sysid_chooses_between_two_vehicles_on_one_port(two_vehicles):
    gcs = two_vehicles
    for sysid, other in ((1, 2), (2, 1)):
        code, status, err = gcs.run("--sysid", str(sysid), "status")
        assert code == 0, err
        assert status["sysid"] == sysid and status["component"] == 1
        # the run says whom it talked to once it heard both
        code, _, err = gcs.run("--sysid", str(sysid), "wait", "ready")
        assert code == 0
    # A command reaches only the vehicle chosen: vehicle 2 changes mode, vehicle 1 stays in MANUAL.
    assert gcs.ok("--sysid", "2", "mode", "GUIDED")["mode"] == "GUIDED"
    assert gcs.ok("--sysid", "2", "status")["mode"] == "GUIDED"
    assert gcs.ok("--sysid", "1", "status")["mode"] == "MANUAL"
    code, _, err = gcs.run("--sysid", "2", "--target-component", "1", "mode", "MANUAL")
    assert code == 0, err


def test_a_run_names_the_vehicle_when_it_hears_more_than_one(two_vehicles):
    code, status, err = two_vehicles.run("status")
    assert code == 0
    # status waits long enough (0.3 s wall = 3 s of the vehicles' clock) to hear both heartbeats
    other = 2 if status["sysid"] == 1 else 1
    assert status["others_heard"] == [[other, 1]]
    assert f"talked to sysid {status['sysid']} component 1; also heard sysid {other}" in err
    assert "--sysid N chooses" in err and "\n" not in err


def test_an_absent_sysid_names_the_ones_heard(two_vehicles):
    code, _, err = two_vehicles.run("--sysid", "7", "--timeout", "3", "status")
    assert code == 3
    assert "no vehicle heartbeat from sysid 7" in err and "heard only sysid 1 component 1, sysid 2 component 1" in err
    code, _, err = two_vehicles.run("--sysid", "300", "status")
    assert code == 2 and "1..255" in err


def _wait_log(path, text: str, timeout: float = 300.0) -> None:
    deadline = time.monotonic() + timeout
    while not (path.exists() and text in path.read_text(errors="replace")):
        assert time.monotonic() < deadline, f"no {text!r} in {path} within {timeout} s"
        time.sleep(0.2)


def test_two_vehicles_with_one_sysid_on_one_port_are_named_with_the_fix(tmp_path):
    """Both left at sysid 1 (each its own store): a run says so in one line, names the fix and exits 3; with
    the second restarted as --sysid 2 the same run works and names the other."""
    port = free_port()
    for name in ("one", "two"):
        (tmp_path / name).mkdir()
    procs = [start_vehicle(tmp_path / name / "store", port, "--no-zenoh") for name in ("one", "two")]
    try:
        for name in ("one", "two"):                  # both up: the console's connect line is printed once the
            _wait_log(tmp_path / name / "vehicle.log", "MAVLink udpout")     # endpoint sends
        gcs = Gcs(port)
        code, _, err = gcs.run("status", json_out=False)
        assert code == 3, err
        assert err.startswith(f"rov-gcs: two vehicles send as sysid 1 component 1 on udpin:127.0.0.1:{port} (")
        assert "start one of them with --sysid 2 (rov-vehicle --sysid 2)" in err and "\n" not in err
        code, _, err = gcs.run("mode", "GUIDED", json_out=False)
        assert code == 3 and "two vehicles send as sysid 1" in err and "\n" not in err
        stop_vehicle(procs.pop())
        procs.append(start_vehicle(tmp_path / "two" / "store", port, "--no-zenoh", "--sysid", "2"))
        gcs.ok("--timeout", "300", "--sysid", "2", "wait", "ready", "--timeout", "300", timeout=700)
        code, status, err = gcs.run("--sysid", "1", "status")
        assert code == 0, err
        assert status["others_heard"] == [[2, 1]] and "two vehicles" not in err
    finally:
        for p in procs:
            stop_vehicle(p)


def test_a_udpin_port_another_program_holds_is_refused_not_split(tmp_path):
    port = free_port()
    holder = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")   # as MAVProxy or a second rov-gcs would
    try:
        code, _, err = Gcs(port).run("--timeout", "2", "status")
        assert code == 3
        assert f"udpin:127.0.0.1:{port} is already in use by another program" in err
        assert f"--mavlink udpout:127.0.0.1:{port + 1}" in err and "\n" not in err
        p = subprocess.run([ROV_GCS, "--connect", f"udpin:127.0.0.1:{port}", "record", str(tmp_path / "r.npz"),
                            "--tlog", str(tmp_path / "r.tlog"), "--duration", "1"], capture_output=True, text=True,
                           timeout=60)
        assert p.returncode == 3 and "already in use" in p.stderr
        assert not (tmp_path / "r.npz").exists()
    finally:
        holder.close()


def _armed_after_recording(tmp_path, *record_options: str) -> tuple[bool, dict, str]:
    """Arm with one rov-gcs run, then only `rov-gcs record --tlog` runs (on the vehicle's second link) for
    longer than FS_GCS_TIMEOUT; returns whether the vehicle is still armed then, the recording's meta and
    the recorder's stderr."""
    tmp_path.mkdir()
    cmd_port, rec_port, zenoh = free_port(), free_port(), f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    # At --speedup 2 a 3 s FS_GCS_TIMEOUT is at least 1.5 s of wall time: a loaded machine's scheduling
    # jitter does not trip it, the 5 s without any other ground station does.
    proc = start_vehicle(tmp_path / "store", cmd_port, "--zenoh-listen", zenoh,
                         "--mavlink", f"udpout:127.0.0.1:{rec_port}", speedup=2)
    try:
        gcs = Gcs(cmd_port)
        gcs.wait_up()
        gcs.ok("param", "set", "FS_GCS_ENABLE", "2")          # disarm on GCS loss
        gcs.ok("param", "set", "FS_GCS_TIMEOUT", "3")
        rec = subprocess.Popen([ROV_GCS, "--connect", f"udpin:127.0.0.1:{rec_port}", "--json", "record",
                                str(tmp_path / "r.npz"), "--zenoh", zenoh, "--tlog",
                                str(tmp_path / "r.tlog"), "--duration", "20", *record_options],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        said = Lines(rec.stderr)             # the recorder is on the air (a loaded machine's start takes seconds)
        said.wait_for("rov-gcs record: recording to", 120)
        gcs.ok("arm")
        time.sleep(5.0)                      # only the recorder on the air
        armed = gcs.ok("status")["armed"]    # asked while the recorder still runs
        rec.send_signal(signal.SIGINT)       # Ctrl-C: it stops, saves and prints its result (--duration is the cap)
        out = rec.stdout.read()
        rec.wait(60)
        return armed, (json.loads(out) if rec.returncode == 0 else {}), "".join(said.lines)
    finally:
        stop_vehicle(proc)


def test_the_recorder_beats_so_the_gcs_failsafe_holds_off(tmp_path):
    armed, meta, err = _armed_after_recording(tmp_path / "beating")
    assert meta, err
    assert meta["heartbeat"] is True and meta["tlog_messages"] > 100
    assert armed, "the vehicle disarmed (GCS failsafe) while the recorder ran"
    armed, meta, err = _armed_after_recording(tmp_path / "passive", "--passive")
    assert "sends no heartbeat" in err
    assert not armed, "without a beating recorder the GCS failsafe should have disarmed the vehicle"
