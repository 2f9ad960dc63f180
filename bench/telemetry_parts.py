"""What each part of the vehicle's telemetry costs a control tick when a recorder is subscribed: the wall time of
each call, in process, with the publisher routed as a bundle subscriber makes it (every topic wanted, bundle only).

bench/telemetry_instructions.py counts the whole in instructions beside a real recorder; this one says where it
goes. A seeded vehicle hovering at 5 m flies `--sim` simulated seconds with VehicleTelemetry attached and routed as
if a recorder had subscribed (TelemetryPublisher.route(set(), True): nobody receives the puts, which zenoh then
sends nowhere), and each part is timed around its call with perf_counter_ns; the best of `--rounds` flights is
printed, in microseconds a tick (SCHED_LOOP_RATE, 50 Hz) and in milliseconds of the vehicle's CPU per simulated second.

    .venv/bin/python -P bench/telemetry_parts.py [--sim 40] [--rounds 3]

(-P: bench/zenoh.py beside this file must not stand in for the zenoh package.)
"""
from __future__ import annotations

import argparse
import collections
import socket
import time

from autopilot.telemetry.publisher import TelemetryPublisher
from sim.sitl import telemetry as vt
from sim.sitl.vehicle import SimulatedVehicle

PARTS = ("fill_block", "truth_vector", "on_samples", "publish_block", "due", "flush")


def flight(sim_s: float, endpoint: str) -> tuple[dict[str, float], int, float]:
    """({part: ns in all}, ticks, the vehicle thread's CPU ns) of one flight of sim_s after a 2 s warm-up."""
    v = SimulatedVehicle(store=None, eta=[0, 0, 5.0, 0, 0, 0], seed=3)
    pub = TelemetryPublisher(1, listen=(endpoint,))
    pub.bundle_min_wall_s = float("inf")            # one put per BUNDLE_MAX_S of simulated time, as at --speedup max
    tele = vt.VehicleTelemetry(v, pub)
    spent: collections.Counter = collections.Counter()

    def timed(owner, name):
        fn = getattr(owner, name)

        def call(*args):
            t0 = time.perf_counter_ns()
            out = fn(*args)
            spent[name] += time.perf_counter_ns() - t0
            return out
        setattr(owner, name, call)
    for owner, names in ((tele, ("fill_block", "on_samples")), (pub, ("publish_block", "due", "flush")),
                         (v.plant, ("truth_vector",))):
        for name in names:
            timed(owner, name)
    tele._refresh = lambda: None                     # the route below stands: nobody subscribes for real
    pub.route(set(), True)
    tele._wanted = {*vt._TICK_TOPICS, *vt._SENSOR_TOPIC_NAMES}
    tele._all_block = True
    v.control_hooks.append(tele.on_tick)
    v.sample_batch_hooks.append(tele.on_samples)
    ticks = [0]
    v.control_hooks.append(lambda _: ticks.__setitem__(0, ticks[0] + 1))
    try:
        v.run(2.0)
        spent.clear()
        ticks[0] = 0
        t0 = time.thread_time_ns()
        v.run(sim_s)
        return dict(spent), ticks[0], time.thread_time_ns() - t0
    finally:
        pub.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sim", type=float, default=40.0, help="simulated seconds a flight (default 40)")
    ap.add_argument("--rounds", type=int, default=3, help="flights; the best of each part is printed (default 3)")
    args = ap.parse_args()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    best: dict[str, float] = {}
    cpu, rate = [], 50.0
    for _ in range(args.rounds):
        spent, ticks, thread_ns = flight(args.sim, endpoint)
        cpu.append(thread_ns / args.sim / 1e6)
        rate = ticks / args.sim
        for name in PARTS:
            per_tick = spent.get(name, 0) / ticks / 1e3
            best[name] = min(best.get(name, per_tick), per_tick)
    print(f"vehicle thread with the bundle routed: {', '.join(f'{c:.2f}' for c in cpu)} ms CPU / simulated s")
    print(f"{'part':14s} {'us/tick':>8s} {'ms/sim s':>9s}   (best of {args.rounds}; truth_vector is inside fill_block,"
          " due and publish_block inside on_tick)")
    for name in PARTS:
        print(f"{name:14s} {best[name]:8.2f} {best[name] * rate / 1e3:9.3f}")


if __name__ == "__main__":
    main()
