"""rov-lab step|helix --connect against our own rov-vehicle (real MAVLink, the truth from its Zenoh telemetry),
short flights, each beside the same flight --in-process (gcs_tools/lab/local.py: the same code on our
SimulatedVehicle, same seed and world): the connected figures agree with the in-process ones within noise.

Why the two are not bit-equal, and the tolerances (docs/ardupilot.md, "Against our own rov-vehicle"): the
flights are the same commands on the same seeded plant, sensors and current from the same vehicle time, but
over the link each command lands on the simulated clock a little later (the client acts on the last ATTITUDE
it read, and its message takes a wall-clock latency, times --speedup, to arrive). So the connected response
is the in-process one shifted by that latency (a few control ticks; measured 0.04 s at 5x), plus what the
shift does against the same sensor noise, which is a draw of the noise as another seed is. The test finds the
shift, bounds it, and holds the shifted responses and the figures to the in-process flight's spread over
seeds 0-6 (measured on these short flights; TOL says each and why).
"""
from __future__ import annotations

import json
import subprocess
import socket

import numpy as np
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
# flights: rise 1.44 s every seed; overshoot 4.4-5.0 % (std 0.27), steady error 0.04-0.56 % (std 0.19): TOL is
# twice the std. The depth responses of two seeds differ by 0.8-4.2 mm RMS: the shifted connected response
# may differ by 5 mm. The settling time is 1.9 s or 2.85 s across seeds: the overshoot peaks on the 5 % band's
# edge, so it is compared only where both overshoots are clear of the edge. Helix RMS std 0.034 m (x), 0.047 m
# (y), 0.002 m (z): twice; its duration is 16.76 s every seed, but a connected client sees the end through
# MISSION_CURRENT (2 Hz) after waiting for AUTO on the heartbeat: 1 s. Command latency: at most 0.5 s of
# simulated time (measured 0.04 s; a loaded machine's 100 ms of wall latency at 5x is 0.5 s).
TOL = {"rise_time_s": 0.1, "overshoot_pct": 0.55, "steady_error_pct": 0.4, "response_rms_m": 0.005,
       "settling_edge_pct": 0.5, "settling_time_s": 0.3, "latency_s": 0.5,
       "rms_m": {"x": 0.07, "y": 0.095, "z": 0.005}, "duration_s": 1.0}


def fly_both(tmp_path, what: str, extra: list[str], connected_extra: tuple = ()) -> tuple[dict, dict]:
    """The flight on a rov-vehicle of its own (--connect, with connected_extra), then in-process on the same world
    from the same vehicle time (the connected vehicle drifted, disarmed, until its client began); both JSONs."""
    port, zport = free_port(), free_port(socket.SOCK_STREAM)
    store = tmp_path / what / "store"
    store.parent.mkdir()
    proc = start_vehicle(store, port, "-w", "--seed", WORLD["seed"], "--current", WORLD["current"], "--depth",
                         WORLD["depth"], "--zenoh-listen", f"tcp/127.0.0.1:{zport}", speedup=SPEEDUP)
    out = tmp_path / what
    try:
        p = subprocess.run([ROV_LAB, what, "--connect", f"udpin:127.0.0.1:{port}", "--zenoh",
                            f"tcp/127.0.0.1:{zport}", *extra, *connected_extra, "--json", str(out / "connected.json"), "--out",
                            str(out / "connected"), "--quiet", "--timeout", "120"],
                           capture_output=True, text=True, timeout=900)
    finally:
        stop_vehicle(proc)
    assert p.returncode == 0, p.stderr + (store.parent / "vehicle.log").read_text()[-3000:]
    start = json.loads((out / "connected.json").read_text())["offsets"]["start_time_s"]
    assert cli.main([what, "--in-process", "--seed", WORLD["seed"], "--current", WORLD["current"],
                     "--start-depth", WORLD["depth"], "--start-time", str(start), *extra, "--json", str(out / "in_process.json"),
                     "--out", str(out / "in_process"), "--quiet"]) == 0
    return (json.loads((out / "connected.json").read_text()), json.loads((out / "in_process.json").read_text()))


def latency(connected: dict, local: dict) -> tuple[float, float]:
    """The shift [s] (0..1 s, 0.01 s apart) that best lays the connected step response onto the in-process one
    (each from its own start, the recorded 10 Hz series), and the RMS difference [m] left after it."""
    tc, yc = np.array(connected["series"]["t"]), np.array(connected["series"]["y"]) - connected["initial"]
    tl, yl = np.array(local["series"]["t"]), np.array(local["series"]["y"]) - local["initial"]
    inside = (tl > 1.0) & (tl < min(tc[-1], tl[-1]) - 1.0)
    fits = [(float(np.sqrt(np.mean((np.interp(tl[inside], tc - shift, yc) - yl[inside]) ** 2))), shift)
            for shift in np.arange(0.0, 1.0, 0.01)]
    residual, shift = min(fits)
    return float(shift), residual


def test_a_connected_depth_step_on_our_vehicle_agrees_with_the_same_step_in_process(tmp_path):
    mcap = tmp_path / "connected.mcap"
    connected, local = fly_both(tmp_path, "step", STEP, ("--mcap", str(mcap)))
    assert connected["flown"] == "connected" and local["flown"] == "in-process"
    c, l = connected["z"], local["z"]
    for run in (c, l):
        assert run["series"]["target"] == pytest.approx(run["initial"] + 1.0)
    assert c["rise_time_s"] < 10 and c["steady_error_pct"] < 10            # it did step (on the truth)
    for key in ("rise_time_s", "overshoot_pct", "steady_error_pct"):
        assert abs(c[key] - l[key]) <= TOL[key], (key, c[key], l[key])
    if min(abs(c["overshoot_pct"] - 5.0), abs(l["overshoot_pct"] - 5.0)) > TOL["settling_edge_pct"]:
        assert abs(c["settling_time_s"] - l["settling_time_s"]) <= TOL["settling_time_s"], (c, l)
    shift, residual = latency(c, l)
    assert 0.0 <= shift <= TOL["latency_s"] and residual <= TOL["response_rms_m"], (shift, residual)
    # the holds before it: both at the dive depth on the truth, ALT_HOLD's depth zero the same
    assert abs(c["initial"] - l["initial"]) < 0.1
    assert connected["offsets"]["depth_offset_m"] == pytest.approx(local["offsets"]["depth_offset_m"], abs=0.05)
    # --mcap recorded the connected step (its truth from Zenoh, on the vehicle's simulated time since the step)
    from tests.test_lab_recordings import lab_runs
    run = lab_runs(mcap)["step_z"]
    t, z = np.array([d.time_s for _, d in run]), np.array([d.position[2] for _, d in run])
    np.testing.assert_allclose(z[np.searchsorted(t, c["series"]["t"])], c["series"]["y"], atol=1e-9)
    assert all(d.reference[2] == pytest.approx(c["series"]["target"]) for _, d in run)


def test_a_connected_helix_on_our_vehicle_agrees_with_the_same_helix_in_process(tmp_path):
    connected, local = fly_both(tmp_path, "helix", HELIX)
    assert connected["settings"] == local["settings"] and connected["settings"]["waypoints"] == 7
    for axis in "xyz":
        assert abs(connected["rms_m"][axis] - local["rms_m"][axis]) <= TOL["rms_m"][axis], (
            axis, connected["rms_m"], local["rms_m"])
    assert max(connected["rms_m"].values()) < 0.3                          # it did fly the helix
    assert abs(connected["duration_s"] - local["duration_s"]) <= TOL["duration_s"]
