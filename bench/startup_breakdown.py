"""Where rov-vehicle's start-up CPU goes, warm numba cache: CPU time (time.process_time) of each stage of the
import chain and of the warm-up, in the order rov-vehicle meets them.

    .venv/bin/python bench/startup_breakdown.py

    ROV_KERNELS=jit .venv/bin/python bench/startup_breakdown.py     # numba's JIT instead of compiled._aot

bench/startup.py measures the whole start (launch to the first HEARTBEAT); this splits it. Third-party stages
first (numpy; with the JIT also numba, scipy.linalg, which numba imports for its BLAS whenever scipy is
installed, and numba's registries, built at the first kernel load), then ours. Run it twice: the first run after
an edit fills the caches (.pyc, numba).
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

# bench/ holds zenoh.py and mavlink.py benches: the repository root goes first instead, so the imports below are
# the packages rov-vehicle imports.
sys.path[0] = str(Path(__file__).resolve().parents[1])
_T0 = time.process_time()
_last = _T0
rows: list[tuple[str, float]] = []


def mark(name: str) -> None:
    global _last
    now = time.process_time()
    rows.append((name, now - _last))
    _last = now


import argparse, logging, socket  # noqa: E401,E402,F401 - the stdlib rov-vehicle imports first
mark("stdlib (argparse, logging, socket)")
import numpy  # noqa: E402,F401
mark("numpy")
import compiled  # noqa: E402
kernels = compiled.mode()
mark(f"compiled: {kernels} kernels (manifest checked)")
if kernels == "jit":       # ROV_KERNELS=jit or compiled._aot not built: numba's JIT, as before compiled/
    import numba  # noqa: E402,F401
    mark("numba")
    import scipy.linalg.cython_blas  # noqa: E402,F401
    mark("scipy.linalg (numba.np.arraymath._check_blas)")
    from numba.core.registry import cpu_target  # noqa: E402
    cpu_target.target_context.refresh()
    mark("numba registries (first kernel load)")
import pymavlink.dialects.v20.ardupilotmega  # noqa: E402,F401
mark("pymavlink dialect (ardupilotmega)")
import sim  # noqa: E402,F401
mark("sim (plant)")
import autopilot.autopilot  # noqa: E402,F401
mark("autopilot (kernels: JIT ones with a signature compile or load now)")
import sim.sitl.vehicle  # noqa: E402,F401
mark("sim.sitl.vehicle")
import autopilot.mavlink  # noqa: E402,F401
mark("autopilot.mavlink (endpoint, pymavlink check)")
import sim.sitl.telemetry  # noqa: E402,F401
import zenoh  # noqa: E402,F401
mark("telemetry, zenoh")
from sim.sitl.main import build_parser, warm_up  # noqa: E402
build_parser()
mark("sim.sitl.main, its parser")
warm_up("bluerov2_heavy")
mark("warm_up (loads the lazy kernels, flies 1.2 s)")
warm_up("bluerov2_heavy")
mark("warm_up again (nothing left to load; not in the total)")

for name, dt in rows:
    print(f"{name:50s} {1000 * dt:7.1f} ms")
print(f"{'total after interpreter start':50s} {1000 * sum(dt for _, dt in rows[:-1]):7.1f} ms of CPU")
print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
