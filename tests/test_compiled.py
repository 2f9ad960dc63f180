"""compiled/: the kernels compiled ahead of time (compiled._aot, built by sim/sitl/aot.py) are numba's JIT kernels,
bit for bit, on the arguments a flight passes them; and rov-vehicle's warm-up runs on them without importing numba
or scipy. The readable twins' tests (test_rotations, test_ekf, test_plant_physics, test_allocation, ...) hold the
compiled kernels equal to the readable code."""
from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import compiled

ROOT = compiled.ROOT


def test_the_extension_is_built_from_the_sources_as_they_are():
    assert compiled.MANIFEST.exists(), "compiled._aot is not built: make kernels"
    manifest = json.loads(compiled.MANIFEST.read_text())
    changed = [rel for rel, digest in manifest["sources"].items() if compiled.file_digest(ROOT / rel) != digest]
    assert not changed, f"changed since compiled._aot was built (make kernels): {changed}"
    assert "sim/_snapshot.py" in manifest["sources"] and "autopilot/estimator/kernels.py" in manifest["sources"]


def fresh_process(code: str, mode: str | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """`code` run by a Python process of its own, in the default kernel mode (AOT when built) or ROV_KERNELS=mode."""
    env = {k: v for k, v in os.environ.items() if k != compiled.MODE_ENV}
    if mode is not None:
        env[compiled.MODE_ENV] = mode
    return subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=timeout)


def printed_in_a_fresh_process(code: str) -> list[str]:
    """The words `code` prints in a fresh_process, which must succeed."""
    out = fresh_process(code)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


@pytest.mark.slow
def test_the_vehicle_warm_up_runs_on_the_extension_without_numba_or_scipy():
    code = ("import sys, compiled\n"
            "from sim.sitl.main import warm_up\n"
            "warm_up('bluerov2_heavy')\n"
            "print(compiled.mode(), repr(compiled.reason), 'numba' in sys.modules, 'scipy' in sys.modules)\n")
    assert printed_in_a_fresh_process(code) == ["aot", "''", "False", "False"]


@pytest.mark.slow
def test_a_flight_after_the_warm_up_stays_on_the_extension():
    """Every path a flight takes is in the extension: a kernel missing from it switches the process to numba's
    JIT mid-flight (a compile, or a cache load, while the vehicle should keep real time; +120 MB of RSS). The
    24 h soak found Plant.step's kernel missing: the vehicle took that path a few hours in."""
    code = ("import sys, compiled\n"
            "from sim.sitl import SimulatedVehicle\n"
            "from sim.sitl.main import warm_up\n"
            "warm_up('bluerov2_heavy')\n"
            "v = SimulatedVehicle(vehicle='bluerov2_heavy', store=None, eta=[0, 0, 5.0, 0, 0, 0],\n"
            "                     current=[0.2, 0.1, 0.0], current_variation=(0.05, 30.0))\n"
            "v.run(1.0)\n"
            "for _ in range(50):\n"
            "    v.step()\n"
            "v.arm(force=True)\n"
            "v.set_mode('GUIDED')\n"
            "v.set_target(position=[2.0, 1.0, 6.0], yaw=0.5)\n"
            "v.run(5.0)\n"
            "print(compiled.mode(), repr(compiled.reason), 'numba' in sys.modules)\n")
    assert printed_in_a_fresh_process(code) == ["aot", "''", "False"]


@pytest.mark.slow
def test_a_switch_to_the_jit_after_the_vehicles_start_is_a_warning():
    code = ("import logging, compiled\n"
            "logging.basicConfig(level=logging.INFO, format='%(levelname)s:%(message)s')\n"
            "import autopilot.estimator.kernels\n"
            "print(compiled.mode())\n"
            "compiled.warn_on_switch()\n"
            "compiled.jit_everywhere('a kernel missing')\n"
            "print(compiled.mode(), repr(compiled.reason))\n")
    out = fresh_process(code)
    assert out.stdout.split() == ["aot", "jit", "'a", "kernel", "missing'"], out.stderr
    assert "WARNING:numba JIT from here on: a kernel missing (mid-flight" in out.stderr


@pytest.mark.slow
def test_rov_kernels_jit_makes_numbas_dispatchers():
    code = "import sys, compiled, autopilot.estimator.kernels as k\nprint(compiled.mode(), type(k.gated_update).__name__)"
    out = fresh_process(code, mode="jit")
    assert out.stdout.split() == ["jit", "CPUDispatcher"], out.stderr


def _copy(value):
    return value.copy() if isinstance(value, np.ndarray) else value


def _same(a, b) -> bool:
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
    return a == b or (a != a and b != b)


@pytest.mark.slow
def test_every_export_is_numbas_jit_bit_for_bit_on_a_flights_arguments():
    """Each function of the extension and numba's JIT dispatcher of the same kernel, called on the arguments
    Python passed it during warm-ups of two frames (copies, the first 40 calls and every 50th): the same return
    value and the same arrays written, bit for bit.

    In a process of its own: every kernel must be decorated in AOT mode, and a test run before it in the same
    process (test_plant_physics, test_ekf: a kernel the extension does not hold) may have switched the process
    to the JIT first (then the estimator's kernels were never Kernels and the export list came out short)."""
    code = "from tests.test_compiled import bit_for_bit_in_this_process as t; t(); print('bit for bit')"
    out = fresh_process(code, timeout=600)
    assert out.returncode == 0 and out.stdout.split()[-3:] == ["bit", "for", "bit"], out.stderr[-3000:]


def bit_for_bit_in_this_process():
    """The comparison, in a process whose first kernel decided AOT mode (no kernel called before)."""
    from sim.sitl.main import warm_up

    assert compiled.mode() == "aot", f"not in AOT mode: {compiled.reason}"
    extension = importlib.import_module("compiled._aot")
    warm_up("bluerov2_heavy")                       # everything compiled or loaded before the recorders go in
    compiled.jit_everywhere("test_compiled")
    kernels = [k for k in compiled.exports() if k.aot is not None]
    exported = json.loads(compiled.MANIFEST.read_text())["exports"]
    assert sorted(compiled.export_name(k.py_func) for k in kernels) == exported
    for k in kernels:
        assert getattr(extension, compiled.export_name(k.py_func)) is k.aot

    calls: dict[str, list[tuple]] = {compiled.export_name(k.py_func): [] for k in kernels}

    def recorder(k):
        seen = calls[compiled.export_name(k.py_func)]
        count = [0]

        def record(*args):
            count[0] += 1
            if count[0] <= 40 or count[0] % 50 == 0:
                seen.append(tuple(_copy(a) for a in args))
            return k.dispatcher(*args)
        return record

    targets = {}
    for k in kernels:
        rec = recorder(k)
        targets[id(k.aot)] = (k.aot, rec)
        targets[id(k.dispatcher)] = (k.dispatcher, rec)
    swapped = []
    for module in list(sys.modules.values()):
        names = getattr(module, "__dict__", None)
        if isinstance(names, dict) and str(getattr(module, "__name__", "")).split(".")[0] in ("sim", "autopilot"):
            for name, value in list(names.items()):
                if id(value) in targets and targets[id(value)][0] is value:
                    swapped.append((names, name, value))
                    names[name] = targets[id(value)][1]
    try:
        warm_up("bluerov2_heavy")
        warm_up("paper_5thruster")
    finally:
        for names, name, value in swapped:
            names[name] = value

    for k in kernels:
        name = compiled.export_name(k.py_func)
        assert calls[name], f"{name} was not called in the warm-up"
        for args in calls[name]:
            a_args, j_args = [_copy(a) for a in args], [_copy(a) for a in args]
            a_out, j_out = k.aot(*a_args), k.dispatcher(*j_args)
            assert _same(a_out, j_out), name
            assert all(_same(x, y) for x, y in zip(a_args, j_args)), name
