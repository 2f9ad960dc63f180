"""`make demo` beside another vehicle: the demo flies only the vehicle it started, and fails loudly (exit 1,
a one-line reason) when its own vehicle cannot run, never touching the other one.

A real rov-vehicle (the "other" vehicle, on the ports a user's `make run` would hold, here free ones) and the
real demo (make and python -m gcs_tools.demo), each with its own scratch directory."""
from __future__ import annotations

import socket
import subprocess
import sys
from pathlib import Path

import pytest

from tests.gcs_helpers import Gcs, free_port, start_vehicle, stop_vehicle

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[1]
VENV = Path(sys.executable).parents[1]
SMALL = ["--radius", "1", "--depth-per-turn", "0.3", "--speed", "0.4"]


@pytest.fixture(scope="module")
def other(tmp_path_factory):
    """A vehicle already running as `make run` runs it (real time): MAVLink to udp PORT, zenoh on ZENOH. Up is
    enough (its heartbeat): the demo must refuse or avoid it, not fly it."""
    port, zenoh = free_port(), f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    proc = start_vehicle(tmp_path_factory.mktemp("other") / "store", port, "--zenoh-listen", zenoh, speedup=1)
    gcs = Gcs(port)
    gcs.ok("--timeout", "300", "status", timeout=330)        # its first heartbeat (a loaded machine: minutes)
    timeout_before = gcs.ok("param", "get", "FS_GCS_TIMEOUT")["value"]
    try:
        yield {"port": port, "zenoh": zenoh, "gcs": gcs, "fs_gcs_timeout": timeout_before}
    finally:
        stop_vehicle(proc)


def _untouched(other) -> None:
    status = other["gcs"].ok("status")
    assert status["armed"] is False and status["mode"] == "MANUAL"
    assert other["gcs"].ok("param", "get", "FS_GCS_TIMEOUT")["value"] == other["fs_gcs_timeout"]


def test_make_demo_on_the_other_vehicles_zenoh_fails_loudly(other, tmp_path):
    out = tmp_path / "demo-out"
    p = subprocess.run(["make", "-s", "-C", str(REPO), "-o", str(VENV / ".installed"), f"VENV={VENV}", "demo",
                        f"DEMO_DIR={out}", f"DEMO_ZENOH={other['zenoh']}", f"DEMO_ARGS={' '.join(SMALL)}"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode != 0, p.stdout
    reason = [line for line in p.stderr.splitlines() if line.startswith("demo: ")]
    assert reason and "the demo's vehicle exited" in reason[0] and "zenoh" in reason[0], p.stderr
    assert not (out / "plots").exists()
    _untouched(other)


def test_demo_on_the_other_vehicles_port_refuses_and_keeps_the_last_demos_output(other, tmp_path):
    last = tmp_path / "d" / "plots" / "trajectory.png"     # what a demo before this one wrote
    last.parent.mkdir(parents=True)
    last.write_bytes(b"the last demo's figure")
    p = subprocess.run([sys.executable, "-m", "gcs_tools.demo", "--out", str(tmp_path / "d"), "--port",
                        str(other["port"]), *SMALL], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert p.returncode == 1
    assert f"udp port {other['port']} already receives from" in p.stderr and "--port" in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert last.read_bytes() == b"the last demo's figure"  # a refusal changes nothing
    _untouched(other)


def test_demo_beside_another_vehicle_flies_its_own(other, tmp_path):
    p = subprocess.run([sys.executable, "-m", "gcs_tools.demo", "--out", str(tmp_path / "d"), *SMALL],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert "figures in" in p.stdout
    assert (tmp_path / "d" / "plots" / "trajectory.png").stat().st_size > 0
    assert (tmp_path / "d" / "helix.tlog").stat().st_size > 0
    _untouched(other)
