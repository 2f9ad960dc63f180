"""The batched fast path (sim/sitl/batch_lab.py) against n scalar LabVehicles on true-state feedback:
vehicle-seconds of flight per wall second, holding a pose under n different currents.

    .venv/bin/python bench/batch_lab.py [--seconds 5] [--repeats 3]

Minimum wall time of the repeats (the machine is shared); numba kernels warmed first.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from sim.sitl.batch_lab import BatchLabVehicle
from sim.sitl.lab import DOFS, LabVehicle

HOLD = [0.0, 0.0, 5.0, 0.0, 0.0, 0.0]


def batch_rate(n: int, seconds: float, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        b = BatchLabVehicle(n=n, current=np.random.default_rng(0).uniform(-0.2, 0.2, (n, 3)))
        b.hold(HOLD)
        b.run(0.1)
        t = time.perf_counter()
        b.run(seconds)
        best = min(best, time.perf_counter() - t)
    return n * seconds / best


def scalar_rate(seconds: float, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        v = LabVehicle(feedback="truth", align_s=0.0, current=(0.1, 0.0, 0.0))
        v.hold(HOLD, DOFS)
        v.run(0.1)
        t = time.perf_counter()
        v.run(seconds)
        best = min(best, time.perf_counter() - t)
    return seconds / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    scalar = scalar_rate(a.seconds, a.repeats)
    print(f"scalar LabVehicle (truth): {scalar:.0f} vehicle-s/s (one core; machine shared, minimum of {a.repeats})")
    print("| vehicles | vehicle-s/s | vehicle-steps/s (5 ms) | x scalar |")
    print("|---|---|---|---|")
    for n in (1, 10, 100, 400):
        r = batch_rate(n, a.seconds, a.repeats)
        print(f"| {n} | {r:.0f} | {r / 0.005:,.0f} | {r / scalar:.1f} |")


if __name__ == "__main__":
    main()
