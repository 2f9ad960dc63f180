"""Where the MAVLink endpoint's time goes at --speedup max: prints figures, asserts nothing.

Wall-clock figures on a shared 2-core VM swing by tens of percent, so every configuration runs interleaved with
the others, N times, and the minimum is reported (the run least disturbed by the machine):

- off:          the vehicle alone (no endpoint);
- on:           the endpoint with ArduSub's default streams to a listening socket;
- free build:   as on, but each telemetry message is built once and then re-sent (what building costs);
- free encode:  as on, but each message class is encoded once and the frame re-sent (what packing costs);
- free both:    both, leaving sockets, schedulers and polling.
The pinned variants send stale data: they are measurements of a cost, not a way to run.
Then the cost of one poll by the number of frames it sent (median, in the running loop).

Run: .venv/bin/python bench/endpoint_cost.py [N]
"""
from __future__ import annotations

import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pymavlink import mavutil  # noqa: E402

from autopilot.mavlink import MavlinkEndpoint, framing, messages  # noqa: E402
from sim.sitl import SimulatedVehicle  # noqa: E402

SIM_S = 5.0
_build, _encode = messages.build_values, framing.FrameEncoder.encode_values   # the streams' path


def _pinned_build():
    cache = {}

    def build_values(msg_id, ap, t):
        if msg_id not in cache:
            cache[msg_id] = _build(msg_id, ap, t)
        return cache[msg_id]
    return build_values


def _pinned_encode():
    cache = {}

    def encode_values(self, cls, values, mavlink1=False):
        if (cls, mavlink1) not in cache:
            cache[cls, mavlink1] = _encode(self, cls, values, mavlink1)
        return cache[cls, mavlink1]
    return encode_values


def ms_per_sim_s(config: str, poll_costs=None) -> float:
    messages.build_values = _pinned_build() if config in ("free build", "free both") else _build
    framing.FrameEncoder.encode_values = _pinned_encode() if config in ("free encode", "free both") else _encode
    v = SimulatedVehicle()
    listener = ep = None
    if config != "off":
        listener = mavutil.mavlink_connection("udpin:127.0.0.1:0")
        ep = MavlinkEndpoint(v, [f"udpout:127.0.0.1:{listener.port.getsockname()[1]}"])
        if poll_costs is None:
            v.control_hooks.append(lambda vv: ep.poll(vv.time_s))
        else:
            link = ep.links[0]

            def timed(vv):
                sent, t0 = link.stats.sent, time.perf_counter()
                ep.poll(vv.time_s)
                poll_costs[link.stats.sent - sent].append(time.perf_counter() - t0)
            v.control_hooks.append(timed)
    try:
        v.run(1.0)
        if poll_costs is not None:
            poll_costs.clear()
        t0 = time.perf_counter()
        v.run(SIM_S)
        return (time.perf_counter() - t0) / SIM_S * 1e3
    finally:
        messages.build_values, framing.FrameEncoder.encode_values = _build, _encode
        if ep is not None:
            ep.close()
            listener.close()


def main() -> int:
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 12
    configs = ("off", "on", "free build", "free encode", "free both")
    for config in configs:                       # warm-up: numba's cache, first imports
        ms_per_sim_s(config)
    runs = {c: [] for c in configs}
    for _ in range(n):
        for config in configs:
            runs[config].append(ms_per_sim_s(config))
    print(f"CPU per simulated second, minimum (median) of {n} interleaved {SIM_S:g} s runs:")
    for config in configs:
        best = min(runs[config])
        print(f"  {config:12s} {best:5.2f} ms ({statistics.median(runs[config]):5.2f})  = {1e3 / best:5.0f}x real time")
    print(f"  endpoint cost: {min(runs['on']) - min(runs['off']):.2f} ms per simulated second")
    costs: dict[int, list[float]] = defaultdict(list)
    ms_per_sim_s("on", costs)
    print("one poll in the running loop, by frames sent:")
    for frames in sorted(costs):
        xs = costs[frames]
        print(f"  {frames:3d} frames: {len(xs) / SIM_S:5.1f} polls per simulated second, median "
              f"{statistics.median(xs) * 1e6:6.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
