"""rov-vehicle as a process: starts, streams, refuses bad options clearly, and exits cleanly on SIGINT/SIGTERM."""
from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest
from pymavlink import mavutil

from gcs_tools.processes import free_port

pytestmark = pytest.mark.slow    # rov-vehicle subprocesses


def start(tmp_path, *extra):
    port = free_port()
    cmd = [sys.executable, "-m", "sim.sitl", "--no-zenoh", "--speedup", "5", "--store", str(tmp_path / "store"),
           "--mavlink", f"udpout:127.0.0.1:{port}", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True), port


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_streams_then_exits_cleanly_on_signal(tmp_path, sig):
    proc, port = start(tmp_path)
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    try:
        hb = gcs.wait_heartbeat(timeout=30)
        assert hb is not None and hb.type == mavutil.mavlink.MAV_TYPE_SUBMARINE
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=20)
        assert proc.returncode == 0, out
        assert "stopped at t=" in out
    finally:
        gcs.close()
        if proc.poll() is None:
            proc.kill()


@pytest.mark.parametrize("args,message", [
    (["--speedup", "fast"], "--speedup"), (["--current", "1,2"], "--current"),
    (["--vehicle", "no_such_vehicle"], "no_such_vehicle"), (["--params", "/nonexistent.parm"], "nonexistent")])
def test_bad_options_fail_with_a_clear_message(tmp_path, args, message):
    proc, _ = start(tmp_path, *args)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode != 0
    assert message in out
