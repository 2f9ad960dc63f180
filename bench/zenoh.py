"""Cost of the Zenoh telemetry: microseconds per frame (encode, publish, rate-limited skip) and what the
default rates cost per simulated second, in CPU time and bytes.

    .venv/bin/python bench/zenoh.py [--frames 20000] [--loop-hz 200]

Runs a real publisher on a free loopback port, first with nobody listening, then with a subscriber in
a separate process (which also counts what arrived). The per-second figures assume every topic is fed
at or above its rate (sensor topics are in fact fed at each sensor's own, often lower, rate) and that
the vehicle calls publish() for the periodic topics once per control tick at --loop-hz.
"""
from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

# This file is called zenoh.py: keep its own folder off the path so `import zenoh` finds the library.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]
_ROOT = _HERE.parent

from autopilot.telemetry import TOPICS, TelemetryPublisher  # noqa: E402
from autopilot.telemetry.encoding import HEADER_SIZE, FrameWriter  # noqa: E402
from autopilot.telemetry.topics import VARIABLE  # noqa: E402

N_THRUSTERS = 8  # BlueROV2 Heavy

SUBSCRIBER = """
import json, sys, threading, zenoh
c = zenoh.Config()
c.insert_json5("mode", '"client"'); c.insert_json5("scouting/multicast/enabled", "false")
c.insert_json5("connect/endpoints", json.dumps([sys.argv[1]]))
n = [0, 0]
def on(s):
    n[0] += 1; n[1] += len(s.payload.to_bytes())
s = zenoh.open(c); sub = s.declare_subscriber("rov/1/**", on)
print("READY", flush=True); sys.stdin.readline()
sub.undeclare(); s.close(); print(n[0], n[1], flush=True)
"""


def values_for(topic) -> list:
    n = topic.n_values(N_THRUSTERS if any(f.size == VARIABLE for f in topic.fields) else 0)
    return np.random.default_rng(0).normal(size=n).tolist() + (["Depth hold engaged"] if topic.text else [])


def per_call_us(fn, frames: int) -> float:
    fn(0)  # warm up
    start = time.perf_counter()
    for k in range(frames):
        fn(k)
    return (time.perf_counter() - start) / frames * 1e6


def measure(pub: TelemetryPublisher, frames: int) -> dict[str, float]:
    """publish() cost per frame that goes out (time advanced one period each call)."""
    out = {}
    for t in TOPICS:
        vals = values_for(t)
        period = 1.0 / t.rate_hz if t.rate_hz else 0.0
        base = 1000.0 * (len(out) + 1)
        out[t.name] = per_call_us(lambda k: pub.publish(t.name, base + k * period, vals), frames)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20000, help="frames per topic and measurement")
    ap.add_argument("--loop-hz", type=float, default=200.0, help="control-loop rate that calls publish()")
    ap.add_argument("--rtf-seconds", type=float, default=20.0, help="simulated seconds per real-time-factor run")
    args = ap.parse_args()

    encode_us = {}
    for t in TOPICS:
        w, vals = FrameWriter(t), values_for(t)
        numbers, text = (vals[:-1], vals[-1]) if t.text else (vals, None)
        arr = np.asarray(numbers)
        encode_us[t.name] = per_call_us(lambda k: w.encode(float(k), k, arr, text), args.frames)

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    with TelemetryPublisher(1, listen=(endpoint,)) as pub:
        alone_us = measure(pub, args.frames)
        skip_vals = values_for(TOPICS[0])
        skip_us = per_call_us(lambda k: pub.publish("truth", 1e6, skip_vals), args.frames)  # never due again
        sub = subprocess.Popen([sys.executable, "-c", SUBSCRIBER, endpoint], stdin=subprocess.PIPE,
                               stdout=subprocess.PIPE, text=True, cwd=_ROOT)
        assert sub.stdout.readline().strip() == "READY"
        deadline = time.monotonic() + 10
        while not all(pub.has_subscribers(t.name) for t in TOPICS) and time.monotonic() < deadline:
            time.sleep(0.01)
        sent_before = sum(st.sent for st in pub.stats.values())
        listened_us = measure(pub, args.frames)
        sent = sum(st.sent for st in pub.stats.values()) - sent_before
        time.sleep(1.0)  # let the subscriber drain its socket before it counts
        out, _ = sub.communicate("\n", timeout=30)
        received, received_bytes = map(int, out.split())

    print(f"zenoh telemetry, {len(TOPICS)} topics, {args.frames} frames each, thrusters N = {N_THRUSTERS}")
    print(f"{'topic':18s} {'rate Hz':>8s} {'bytes':>6s} {'encode us':>10s} {'publish us':>11s} {'w/ sub us':>10s}")
    cpu_s, cpu_listened_s, bytes_s, frames_s = 0.0, 0.0, 0.0, 0.0
    for t in TOPICS:
        vals = values_for(t)
        size = HEADER_SIZE + 8 * (len(vals) - t.text) + (len(vals[-1].encode()) if t.text else 0)
        rate = t.rate_hz or 1.0  # events: count one a second
        print(f"{t.name:18s} {t.rate_hz:8g} {size:6d} {encode_us[t.name]:10.2f} {alone_us[t.name]:11.2f} "
              f"{listened_us[t.name]:10.2f}")
        frames_s += rate
        bytes_s += rate * size
        cpu_s += rate * alone_us[t.name] * 1e-6
        cpu_listened_s += rate * listened_us[t.name] * 1e-6
    periodic = sum(1 for t in TOPICS if t.rate_hz and not t.name.startswith("sensors/"))
    skipped_s = sum(args.loop_hz - t.rate_hz for t in TOPICS
                    if t.rate_hz and not t.name.startswith("sensors/") and t.rate_hz < args.loop_hz)
    print(f"rate-limited skip: {skip_us:.2f} us per call")
    print(f"at the default rates (events at 1 Hz): {frames_s:.0f} frames and {bytes_s / 1e3:.1f} kB "
          f"({bytes_s * 8 / 1e6:.2f} Mbit) per simulated second of payload")
    print(f"CPU per simulated second: {cpu_s * 1e3:.2f} ms with nobody listening, {cpu_listened_s * 1e3:.2f} ms "
          f"with a subscriber, plus {skipped_s * skip_us * 1e-3:.2f} ms of skipped calls "
          f"({periodic} periodic topics called at {args.loop_hz:g} Hz)")
    print(f"i.e. {100 * (cpu_listened_s + skipped_s * skip_us * 1e-6):.2f} % of one core at real time; "
          f"at --speedup S multiply by S")
    print(f"subscriber process received {received} of {sent} frames ({received_bytes / 1e6:.2f} MB) "
          f"sent back to back (congestion control: drop)")
    real_time_factor(args.rtf_seconds)


def real_time_factor(seconds: float) -> None:
    """The whole vehicle (sim.sitl) run flat out, without and with its telemetry attached (sim/sitl/telemetry.py)."""
    try:
        from sim.sitl import SimulatedVehicle
        from sim.sitl.telemetry import attach_telemetry
    except ImportError as e:
        print(f"real-time factor: not measured, the vehicle does not import yet ({e})")
        return
    figures = {}
    for label in ("without telemetry", "with telemetry"):
        vehicle = SimulatedVehicle(seed=0)
        close = None
        if label == "with telemetry":
            with socket.socket() as s:          # a free port, released before zenoh binds it
                s.bind(("127.0.0.1", 0))
                port = s.getsockname()[1]
            close = attach_telemetry(vehicle, listen=[f"tcp/127.0.0.1:{port}"], connect=[], config_file=None)
        try:
            vehicle.run(1.0)  # warm up (numba, first samples)
            start = time.perf_counter()
            vehicle.run(seconds)
            figures[label] = seconds / (time.perf_counter() - start)
        finally:
            if close is not None:
                close()
    print("real-time factor over %g s: " % seconds + ", ".join(f"{k} {v:.1f}" for k, v in figures.items()) +
          f" ({100 * (1 - figures['with telemetry'] / figures['without telemetry']):.1f} % slower)")


if __name__ == "__main__":
    main()
