"""Plant speed: us per RK4 step (one Heavy), real-time factor with sensors, batch vehicle-steps/s.

Also where a step with sensors goes: the truth snapshot, the sensor suite, and a 1 ms step (sensors
due on few steps: the IMU integrates inside the compiled step and delivers at 50 Hz, so the snapshot
is skipped on the others).

Run: .venv/bin/python bench/plant.py   (figures vary with machine load; best of several repeats shown)
Goals (issue 2): <= 10 us per RK4 step, >= 1e6 vehicle-steps/s for a batch of 1000 on one core.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from sim import DEFAULT_DT, BatchPlant, Plant, load_vehicle
from sim import _rk4
from sim.kinetics import state_derivative


def best_of(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def first_compile_seconds() -> float:
    """Import + first step under numba's JIT with an empty cache (what `make install` pays once, building
    compiled._aot, and a process that uses a kernel compiled._aot does not hold)."""
    code = ("import time; t0 = time.perf_counter(); import numpy as np; from sim import Plant; "
            "p = Plant('bluerov2_heavy', sensors=False); p.step(0.005, np.zeros(8)); "
            "print(time.perf_counter() - t0)")
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, ROV_KERNELS="jit")
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return float(out.stdout.strip())


def main() -> None:
    vehicle = load_vehicle("bluerov2_heavy")
    u = np.full(8, 0.3)
    steps = 20000

    plant = Plant(vehicle, current=(0.3, 0.0, 0.0), sensors=False)
    plant.reset(eta=[0, 0, 10, 0.1, 0, 0])
    plant.step(DEFAULT_DT, u)

    def single():
        for _ in range(steps):
            plant.step(DEFAULT_DT, u)
    us_step = best_of(single) / steps * 1e6

    x, p, work, vc = plant.state_vector, plant._p, np.zeros(_rk4.work_size(8)), np.array([0.3, 0, 0])

    def kernel():
        for _ in range(steps):
            _rk4.rk4_step(x, u, vc, p, DEFAULT_DT, work)
    us_kernel = best_of(kernel) / steps * 1e6

    xr = plant.state_vector

    def reference():              # the readable numpy model, RK4 by hand: what numba saves
        nonlocal xr
        for _ in range(200):
            k1 = state_derivative(vehicle, xr, u, vc)
            k2 = state_derivative(vehicle, xr + 0.5 * DEFAULT_DT * k1, u, vc)
            k3 = state_derivative(vehicle, xr + 0.5 * DEFAULT_DT * k2, u, vc)
            k4 = state_derivative(vehicle, xr + DEFAULT_DT * k3, u, vc)
            xr = xr + DEFAULT_DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    us_reference = best_of(reference, 2) / 200 * 1e6

    full = Plant(vehicle, current=(0.3, 0.0, 0.0), seafloor_depth=50.0)
    full.reset(eta=[0, 0, 10, 0, 0, 0])
    full_steps = 4000

    def with_sensors():
        for _ in range(full_steps):
            full.step(DEFAULT_DT, u)
            full.sensor_samples()
    s_full = best_of(with_sensors, 3)
    rtf = full_steps * DEFAULT_DT / s_full

    def snapshots():
        for _ in range(full_steps):
            full.truth()
    us_truth = best_of(snapshots, 5) / full_steps * 1e6

    suite, tv, battery = full.sensors, full._fill_truth().tolist(), full.battery

    def suite_only():             # the sensors alone on the same (frozen) truth, clock advancing
        for _ in range(full_steps):
            tv[0] += DEFAULT_DT
            suite.update_vector(tv, battery, False)
    us_suite = best_of(suite_only, 5) / full_steps * 1e6
    full.reset(eta=[0, 0, 10, 0, 0, 0])

    def fine_steps():
        for _ in range(full_steps):
            full.step(0.001, u)
            full.sensor_samples()
    us_fine = best_of(fine_steps, 3) / full_steps * 1e6

    n = 1000
    batch = BatchPlant(vehicle, n, current=(0.3, 0.0, 0.0))
    batch.reset(eta=[0, 0, 10, 0, 0, 0])
    U = np.random.default_rng(0).uniform(-0.5, 0.5, (n, 8))
    batch.step(DEFAULT_DT, U)
    batch_steps = 100

    def batched():
        for _ in range(batch_steps):
            batch.step(DEFAULT_DT, U)
    vps = n * batch_steps / best_of(batched, 3)

    print(f"first compile (numba JIT, empty cache), import + first step: {first_compile_seconds():.1f} s")
    print(f"RK4 step, one Heavy, Plant.step (sensors=False):   {us_step:6.2f} us   (goal <= 10 us)")
    print(f"RK4 step, numba kernel call alone:                 {us_kernel:6.2f} us")
    print(f"RK4 step, numpy reference model (sim/kinetics.py): {us_reference:6.0f} us")
    print(f"plant + sensors + battery at dt = {DEFAULT_DT} s:       {s_full / full_steps * 1e6:6.1f} us/step, "
          f"real-time factor {rtf:.0f}x")
    print(f"  the sensor suite alone, called every step:    {us_suite:6.1f} us/step")
    print(f"truth() snapshot (public TrueState):               {us_truth:6.2f} us")
    print(f"plant + sensors + battery at dt = 0.001 s:         {us_fine:6.1f} us/step (sensors due on few steps)")
    print(f"batch of {n}: {vps:.3g} vehicle-steps/s (goal >= 1e6)")


if __name__ == "__main__":
    main()
