"""bench/startup.py labels the kernels the vehicle process ran, from its own console, not from the bench's process:
the bench strips ROV_KERNELS from the vehicle's environment unless --jit, so `ROV_KERNELS=jit bench/startup.py`
times compiled._aot and must say so."""
from __future__ import annotations

import importlib.util

import pytest

import compiled

spec = importlib.util.spec_from_file_location("bench_startup", compiled.ROOT / "bench" / "startup.py")
startup = importlib.util.module_from_spec(spec)
spec.loader.exec_module(startup)


@pytest.mark.slow
@pytest.mark.skipif(not compiled.MANIFEST.exists(), reason="compiled._aot is not built: make kernels")
def test_the_label_is_the_vehicles_kernels_whatever_rov_kernels_the_bench_has(monkeypatch):
    monkeypatch.setenv(compiled.MODE_ENV, "jit")
    *_, kernels = startup.one_run(None, True, jit=False)
    assert kernels == "compiled ahead of time"
    *_, kernels = startup.one_run(None, True, jit=True)
    assert kernels == "numba's JIT, not the ones compiled ahead of time: ROV_KERNELS=jit"


def test_a_switch_in_flight_is_named():
    console = ("2026-12-17 05:40:00,000 rov-vehicle INFO vehicle bluerov2\n"
               "2026-12-17 05:40:01,000 compiled WARNING numba JIT from here on: sim.x.y is not compiled ahead of time"
               " (mid-flight: make kernels rebuilds the extension with it)\n")
    assert startup.kernels_of(console) == ("compiled ahead of time; then numba's JIT in flight: sim.x.y is not "
                                           "compiled ahead of time (mid-flight: make kernels rebuilds the extension "
                                           "with it)")
