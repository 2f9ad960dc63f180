"""Shared set-ups for the closed-loop tests: an aligned vehicle, and recording on every control tick."""
from __future__ import annotations

import math

import numpy as np

from sim.sitl import SimulatedVehicle


def aligned_vehicle(depth: float = 5.0, current=(0.0, 0.0, 0.0), seed: int = 1, align_s: float = 5.0,
                    **kwargs) -> SimulatedVehicle:
    """A Heavy at `depth`, its EKF given `align_s` seconds to settle, disarmed, in MANUAL."""
    v = SimulatedVehicle(seed=seed, current=current, eta=[0.0, 0.0, depth, 0.0, 0.0, 0.0], **kwargs)
    v.run(align_s)
    return v


def arm_in(v: SimulatedVehicle, mode: str) -> None:
    r = v.set_mode(mode)
    assert r.ok, r.reason
    r = v.arm()
    assert r.ok, r.reason


def record(v: SimulatedVehicle, seconds: float, every_tick=None) -> dict[str, np.ndarray]:
    """Run `seconds`, sampling truth and estimate at each control tick; every_tick(v) runs first if given."""
    rows_t, rows_eta, rows_est = [], [], []

    def hook(vehicle):
        if every_tick is not None:
            every_tick(vehicle)
        rows_t.append(vehicle.time_s)
        rows_eta.append(vehicle.truth.eta.copy())
        rows_est.append(vehicle.estimate.eta.copy())
    v.tick_hooks.append(hook)
    try:
        v.run(seconds)
    finally:
        v.tick_hooks.remove(hook)
    return {"t": np.array(rows_t), "eta": np.array(rows_eta), "est": np.array(rows_est)}


def wrap(a):
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi
