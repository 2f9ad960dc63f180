"""rov-lab step|helix --connect against our own rov-vehicle (real MAVLink, the truth from its Zenoh telemetry),
short flights, each beside the same flight --in-process (gcs_tools/lab/local.py: the same code on our
SimulatedVehicle, same seed and world): the connected figures agree with the in-process ones within noise.

Why the two are not bit-equal, and the tolerances (docs/ardupilot.md, "Against our own rov-vehicle"): the
flights are the same commands on the same seeded plant, sensors and current, but over the link each command
lands on the simulated clock a little later (the client acts on the last ATTITUDE it read, and its message
takes a wall-clock latency, times --speedup, to arrive), so the holds last a little longer and each step or
the mission starts some control ticks later against the same sensor noise: a draw of the noise as another
seed is. "Within noise" is then the spread of the same in-process flight over seeds: TOL is twice its
standard deviation over seeds 0-6 (measured on these short flights; docs/ardupilot.md quotes them), or,
where a figure did not move with the seed, one truth sample (0.02 s) plus a command's latency at 5x.
"""
from __future__ import annotations

import json
import subprocess
import socket

import pytest

from gcs_tools.lab import cli
from tests.gcs_helpers import VENV_BIN, free_port, start_vehicle, stop_vehicle

pytestmark = pytest.mark.slow

ROV_LAB = str(VENV_BIN / "rov-lab")
SPEEDUP = 5                                         # simulated s per wall s of the rov-vehicle
WORLD = {"seed": "2", "current": "0.1,0.05,0", "depth": "4.5"}
STEP = ["--steps", "z", "--step-s", "12", "--hold-s", "6"]
HELIX = ["--radius", "2", "--depth-per-rad", "0.1", "--turns", "0.3", "--speed", "0.3", "--hold-s", "6"]
# |connected - in-process| allowed, per figure (module docstring). In-process over seeds 0-6, these short
# flights: rise 1.44 s every seed; overshoot 4.4-5.0 % (std 0.27), steady error 0.04-0.56 % (std 0.19); the
# settling time 1.9 s or 2.85 s (the overshoot peaks either side of the 5 % band: 1 s covers that jump);
# helix RMS std 0.034 m (x), 0.047 m (y), 0.002 m (z); its duration 16.76 s every seed, but a connected
# client sees the end through MISSION_CURRENT (2 Hz) after waiting for AUTO on the heartbeat: 1 s.
TOL = {"rise_time_s": 0.1, "settling_time_s": 1.0, "overshoot_pct": 0.55, "steady_error_pct": 0.4,
       "rms_m": {"x": 0.07, "y": 0.095, "z": 0.005}, "duration_s": 1.0}


def fly_both(tmp_path, what: str, extra: list[str]) -> tuple[dict, dict]:
    """The flight on a rov-vehicle of its own (--connect), then in-process on the same world; both JSONs."""
    port, zport = free_port(), free_port(socket.SOCK_STREAM)
    store = tmp_path / what / "store"
    store.parent.mkdir()
    proc = start_vehicle(store, port, "-w", "--seed", WORLD["seed"], "--current", WORLD["current"], "--depth",
                         WORLD["depth"], "--zenoh-listen", f"tcp/127.0.0.1:{zport}", speedup=SPEEDUP)
    out = tmp_path / what
    try:
        p = subprocess.run([ROV_LAB, what, "--connect", f"udpin:127.0.0.1:{port}", "--zenoh",
                            f"tcp/127.0.0.1:{zport}", *extra, "--json", str(out / "connected.json"), "--out",
                            str(out / "connected"), "--quiet", "--timeout", "120"],
                           capture_output=True, text=True, timeout=900)
    finally:
        stop_vehicle(proc)
    assert p.returncode == 0, p.stderr + (store.parent / "vehicle.log").read_text()[-3000:]
    assert cli.main([what, "--in-process", "--seed", WORLD["seed"], "--current", WORLD["current"],
                     "--start-depth", WORLD["depth"], *extra, "--json", str(out / "in_process.json"),
                     "--out", str(out / "in_process"), "--quiet"]) == 0
    return (json.loads((out / "connected.json").read_text()), json.loads((out / "in_process.json").read_text()))


def test_a_connected_depth_step_on_our_vehicle_agrees_with_the_same_step_in_process(tmp_path):
    connected, local = fly_both(tmp_path, "step", STEP)
    assert connected["flown"] == "connected" and local["flown"] == "in-process"
    c, l = connected["z"], local["z"]
    for run in (c, l):
        assert run["series"]["target"] == pytest.approx(run["initial"] + 1.0)
    assert c["rise_time_s"] < 10 and c["steady_error_pct"] < 10            # it did step (on the truth)
    for key in ("rise_time_s", "settling_time_s", "overshoot_pct", "steady_error_pct"):
        assert abs(c[key] - l[key]) <= TOL[key], (key, c[key], l[key])
    # the holds before it: both at the dive depth on the truth, ALT_HOLD's depth zero the same
    assert abs(c["initial"] - l["initial"]) < 0.1
    assert connected["offsets"]["depth_offset_m"] == pytest.approx(local["offsets"]["depth_offset_m"], abs=0.05)


def test_a_connected_helix_on_our_vehicle_agrees_with_the_same_helix_in_process(tmp_path):
    connected, local = fly_both(tmp_path, "helix", HELIX)
    assert connected["settings"] == local["settings"] and connected["settings"]["waypoints"] == 7
    for axis in "xyz":
        assert abs(connected["rms_m"][axis] - local["rms_m"][axis]) <= TOL["rms_m"][axis], (
            axis, connected["rms_m"], local["rms_m"])
    assert max(connected["rms_m"].values()) < 0.3                          # it did fly the helix
    assert abs(connected["duration_s"] - local["duration_s"]) <= TOL["duration_s"]
