"""The water around the vehicle: current (constant + seeded Gauss-Markov), the surface, the sea floor.

NED frame, SI units. The current is irrotational and uniform, so it enters the dynamics only through
nu_r = nu - nu_c (Fossen 2021 ch. 10). Its variation is held constant over one integration step
(updated between steps), so within a step it is constant in NED, as Fossen's Property 10.1 assumes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CurrentVariation:
    """First-order Gauss-Markov variation of each NED current component.

    std_ms: stationary standard deviation [m/s]; time_constant_s: correlation time [s].
    v_dot = -(v - v_mean) / T + w (Fossen 2021 ch. 10, eq. for slowly varying current).
    """
    std_ms: float
    time_constant_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.std_ms) and self.std_ms >= 0.0):
            raise ValueError(f"CurrentVariation.std_ms must be finite and >= 0, got {self.std_ms!r}")
        if not (math.isfinite(self.time_constant_s) and self.time_constant_s > 0.0):
            raise ValueError(f"CurrentVariation.time_constant_s must be finite and > 0, got {self.time_constant_s!r}")


def _ned_vectors(value, n: int | None, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    shape = (3,) if n is None else (n, 3)
    if arr.shape == (3,) and n is not None:
        arr = np.broadcast_to(arr, shape)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise ValueError(f"{what}: expected finite NED vector(s) of shape {shape}, got {np.asarray(value).shape}")
    return np.array(arr, dtype=float)


class WaterCurrent:
    """NED water current [m/s] at the vehicle(s): mean plus optional seeded Gauss-Markov variation.

    `velocity_ned` is an array of shape (3,) (or (n, 3) for n vehicles) updated in place by step(dt),
    so a kernel may hold a reference to it.
    """

    def __init__(self, mean_ned=(0.0, 0.0, 0.0), variation: CurrentVariation | None = None,
                 rng: np.random.Generator | None = None, n: int | None = None):
        if variation is not None and not isinstance(variation, CurrentVariation):
            raise ValueError(f"current_variation must be a CurrentVariation or None, got {variation!r}")
        if variation is not None and rng is None:
            raise ValueError("a varying current needs a seeded numpy Generator")
        self.mean_ned = _ned_vectors(mean_ned, n, "current")
        self.variation = variation
        self._rng = rng
        self.velocity_ned = self.mean_ned.copy()

    def reset(self) -> None:
        """Back to the mean current (the generator keeps its stream)."""
        self.velocity_ned[...] = self.mean_ned

    def step(self, dt: float) -> None:
        """Advance the Gauss-Markov variation by dt [s] with its exact discretisation (Euler-free, any dt)."""
        var = self.variation
        if var is None or var.std_ms == 0.0:
            return
        a = math.exp(-dt / var.time_constant_s)
        noise = self._rng.standard_normal(self.velocity_ned.shape)
        dev = self.velocity_ned - self.mean_ned
        self.velocity_ned[...] = self.mean_ned + a * dev + var.std_ms * math.sqrt(1.0 - a * a) * noise


def submerged_fraction(z: float, hull_height: float) -> float:
    """Fraction of the hull below the surface for CO depth z [m, NED down]: buoyancy B * fraction.

    The hull is taken as a prism of height hull_height centred on CO: fully wet for z >= h/2, dry for
    z <= -h/2, linear in between, so a positively buoyant vehicle floats where fraction = W / B.
    """
    return min(1.0, max(0.0, z / hull_height + 0.5))


def seafloor_limit(seafloor_depth: float | None, hull_height: float) -> float:
    """Deepest CO depth [m] the vehicle may reach: the floor minus half the hull (inf with no floor)."""
    if seafloor_depth is None:
        return math.inf
    if not (math.isfinite(seafloor_depth) and seafloor_depth > 0.0):
        raise ValueError(f"seafloor_depth must be a finite depth > 0 m or None, got {seafloor_depth!r}")
    return float(seafloor_depth) - 0.5 * hull_height
