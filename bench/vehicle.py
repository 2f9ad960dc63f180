"""Whole-vehicle speed: real-time factor of plant + sensors + EKF + control at --speedup max, default rates.

Also the cost of each stage measured inside the running loop (per call, microseconds), so the figures
describe the real workload rather than a synthetic one. Prints one line per figure.
Reference: ArduSub SITL reaches about 85-120x real time on this machine; goal >= 200x on one core.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.sitl import SimulatedVehicle  # noqa: E402


class Timed:
    """Wraps a bound method and accumulates its wall time and call count."""

    def __init__(self, obj, name):
        self.fn, self.calls, self.seconds = getattr(obj, name), 0, 0.0
        setattr(obj, name, self)

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.seconds += time.perf_counter() - t0
            self.calls += 1

    @property
    def us(self) -> float:
        return 1e6 * self.seconds / max(self.calls, 1)


def main(sim_seconds: float = 60.0) -> None:
    v = SimulatedVehicle(seed=0, current=(0.2, 0.0, 0.0), eta=[0, 0, 5, 0, 0, 0])
    v.run(5.0)                                   # warm up: numba compile, EKF alignment
    assert v.set_mode("GUIDED").ok and v.arm().ok
    assert v.set_target(position=(5.0, 2.0, 6.0), yaw=0.5).ok
    v.run(1.0)
    t0 = time.perf_counter()
    v.run(sim_seconds)
    wall = time.perf_counter() - t0
    print(f"vehicle real-time factor (GUIDED, default rates, {sim_seconds:.0f} s): {sim_seconds / wall:8.1f} x")

    ap = v.autopilot
    timers = {"plant advance (to the next tick or sensor)": Timed(v.plant, "advance"),
              "autopilot update (whole tick)": Timed(ap, "update"),
              "EKF predict_to": Timed(ap.estimator, "predict_to"),
              "EKF handle (all samples)": Timed(ap.estimator, "handle"),
              "controller update": Timed(ap.controller, "update"),
              "allocation": Timed(ap.allocator, "allocate")}
    v.run(20.0)
    for name, timer in timers.items():
        print(f"{name:44s} {timer.us:8.1f} us/call  ({timer.calls} calls in 20 s)")


if __name__ == "__main__":
    main()
