"""Crossover and phase margin of the lab's loops: the 400-point grid of gcs_tools/lab/tune.py margins() against
python-control's stability_margins (exact crossings from polynomial roots), both against a reference found by
root-bracketing |L(jw)| = 1 on a 20 000-point grid. The loops are the ones the tuner's Nelder-Mead visits:
each DOF group's default gains and 100 random log-normal perturbations of them (sigma 0.5).

    .venv/bin/python bench/lab_margins.py            # accuracy and cost per call
    .venv/bin/python bench/lab_margins.py --tune     # plus `rov-lab tune`'s gains and time with each (~2 min)
"""
from __future__ import annotations

import importlib.metadata
import math
import sys
import time
from pathlib import Path

import numpy as np
import scipy.optimize
import scipy.signal

from gcs_tools.lab import linearize as lz
from gcs_tools.lab.paper import DOFS
from gcs_tools.lab.tune import CASCADE_NAMES, GROUPS, SINGLE_NAMES, loop, margins
from sim.sitl.lab import controller_nominal

# bench/control.py would shadow python-control's `control` package: look it up without this directory.
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
try:
    import control
except ImportError:            # python-control is not a dependency: `pip install control` to compare
    control = None


def reference(L) -> tuple[float, float]:
    """The last gain crossover and its phase margin, bracketed on a fine grid and refined by brentq."""
    w = np.logspace(-2, 2.5, 20_000)
    _, h = scipy.signal.freqs(L[0], L[1], worN=w)
    above = np.flatnonzero(np.abs(h) >= 1.0)
    if len(above) == 0 or above[-1] == len(w) - 1:
        return math.nan, -180.0
    k = above[-1]
    f = lambda x: abs(np.polyval(L[0], 1j * x) / np.polyval(L[1], 1j * x)) - 1.0
    wc = scipy.optimize.brentq(f, w[k], w[k + 1], xtol=1e-12)
    phase = math.degrees(np.angle(np.polyval(L[0], 1j * wc) / np.polyval(L[1], 1j * wc)))
    return wc, 180.0 + phase if phase <= 0 else phase - 180.0


def loops(samples: int = 100, seed: int = 0):
    rng = np.random.default_rng(seed)
    lin = lz.linearize("bluerov2_heavy")
    models = lz.dof_models(lin)
    nominal = controller_nominal("bluerov2_heavy", None)
    names = CASCADE_NAMES if nominal["structure"] == 1 else SINGLE_NAMES
    out = []
    for group, dofs in GROUPS.items():
        if any(d in nominal["uncontrollable"] for d in dofs):
            continue
        base = np.array([nominal["params"][n] for n in names[group]])
        for d in dofs:
            k = DOFS.index(d)
            model = dict(models[d], lag=lin["thruster_lag_s"])
            for j in range(samples + 1):
                gains = base if j == 0 else base * np.exp(rng.normal(0.0, 0.5, 3))
                _, L = loop(model, gains, nominal["structure"], float(nominal["M_diag"][k]), nominal["restore"],
                            nominal["loop_hz"])
                out.append((d, L))
    return out


def best_us(fn, items, repeat: int = 3) -> float:
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        for it in items:
            fn(it)
        best = min(best, (time.perf_counter() - t0) / len(items))
    return best * 1e6


def with_control(L):
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(control.tf(L[0], L[1]))
    return wgc, pm


def main() -> None:
    items = loops()
    ref = [reference(L) for _, L in items]
    ok = [i for i, r in enumerate(ref) if math.isfinite(r[0])]
    print(f"{len(items)} loops ({len(ok)} with a gain crossover in 0.01..316 rad/s)")
    rows = [("grid (tune.margins, 400 points)", margins)]
    if control is not None:
        rows.append((f"python-control {importlib.metadata.version('control')} stability_margins", with_control))
    for label, fn in rows:
        got = [fn(items[i][1]) for i in ok]
        dw = [abs(g[0] / ref[i][0] - 1.0) * 100.0 for g, i in zip(got, ok)]
        dpm = [abs(g[1] - ref[i][1]) for g, i in zip(got, ok)]
        us = best_us(fn, [items[i][1] for i in ok])
        print(f"{label:<44s} crossover error max {max(dw):6.2f} % (median {np.median(dw):5.2f} %), "
              f"phase margin error max {max(dpm):7.3f} deg (median {np.median(dpm):6.3f}), {us:7.1f} us a call")
    if control is None:
        print("python-control not installed: pip install control to compare")
    elif "--tune" in sys.argv:
        from gcs_tools.lab import tune as tuner
        for label, fn in rows:
            tuner.margins = fn
            t0 = time.perf_counter()
            result = tuner.tune("bluerov2_heavy")
            took = time.perf_counter() - t0
            gains = {n: v for g in result["groups"].values() for n, v in g["gains"].items()}
            print(f"tune with {label}: {took:5.1f} s; {gains}")


if __name__ == "__main__":
    main()
