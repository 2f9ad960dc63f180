"""Control benchmark: microseconds per controller update and per allocation (budget: <= 40 us together),
and with --steps the closed-loop step figures of both structures on the nonlinear plant (the measurement
behind the CTL_STRUCTURE / CTL_RESTORE defaults).

    .venv/bin/python bench/control.py            # timing only
    .venv/bin/python bench/control.py --steps    # plus the step table (about 30 s)
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from test_controller import DOF, STEPS, estimate_at, make, step_response  # noqa: E402  (shared helper)


def time_per_call(fn, n: int) -> float:
    """Best of five runs of n calls, microseconds per call."""
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def timing(n: int) -> None:
    from autopilot.control import Setpoint
    rng = np.random.default_rng(0)
    est = estimate_at([0.3, -0.2, 5.1, 0.05, -0.03, 0.4], rng.normal(0, 0.1, 6))
    sp = Setpoint.hold_all([1.0, 0.0, 5.0], [0.0, 0.0, 0.5], velocity_ned=[0.2, 0, 0], accel_ned=[0, 0, 0])
    for structure in (0, 1):
        _, alloc, ctl = make(structure)
        tau = ctl.update(0.02, est, sp)
        us_ctl = time_per_call(lambda: ctl.update(0.02, est, sp), n)
        us_alloc = time_per_call(lambda: alloc.allocate(tau), n)
        print(f"CTL_STRUCTURE {structure}: controller update {us_ctl:6.1f} us, allocation {us_alloc:6.1f} us, "
              f"together {us_ctl + us_alloc:6.1f} us (budget 40 us)")


def steps() -> None:
    from gcs_tools.lab.metrics import step_info
    print("closed-loop steps, BlueROV2 Heavy, truth feedback, 50 Hz loop (rise 10-90 %, settling 5 % band)")
    print(f"{'structure':>9} {'restore':>7} {'dof':>5} {'rise s':>7} {'settle s':>8} {'over %':>7} {'error %':>7}")
    for structure in (0, 1):
        for restore in (1, 0):
            for dof, size in STEPS:
                t, y, y0, target, _, _ = step_response(dof, size, structure, CTL_RESTORE=restore)
                i = step_info(t, y, y0, target)
                print(f"{structure:>9} {('off', 'on')[restore]:>7} {DOF[dof]:>5} {i.rise_time_s:7.2f} "
                      f"{i.settling_time_s:8.2f} {i.overshoot_pct:7.1f} {i.steady_error_pct:7.2f}"
                      + ("" if i.meets() else "  misses"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", action="store_true", help="also print the closed-loop step table")
    parser.add_argument("-n", type=int, default=5000, help="calls per timing run")
    args = parser.parse_args()
    timing(args.n)
    if args.steps:
        steps()


if __name__ == "__main__":
    main()
