"""The depth sensor (Bar30, MS5837-30BA): absolute pressure from depth, noise, quantisation, range.

P = P_atm + rho g max(z, 0) + n, then rounded to the resolution and clipped to the sensor's range
(0 .. 30 bar); above the surface (z < 0) it reads the atmosphere. Depth z is the NED down position.
Temperature: the configured water temperature with noise, rounded to 0.01 degC.
"""
from __future__ import annotations

import numpy as np

from ..truth import T, Z
from .config import PressureConfig
from .noise import NormalBlock, Sensor
from .samples import PressureSample


def _quantise(x: float, step: float) -> float:
    return round(x / step) * step if step > 0.0 else x


class PressureSensor(Sensor):
    """Bar30 at rate_hz (default 20 Hz). depth_from_pressure is the exact inverse without noise."""
    name = "pressure"
    BIAS_FIELDS = {"pressure_pa": 1, "temperature_c": 1}

    def __init__(self, config: PressureConfig, g: float, rng: np.random.Generator):
        super().__init__(config.rate_hz)
        self.config, self.g = config, float(g)
        self._rho_g = config.rho * self.g
        self._n = NormalBlock(rng, 2)

    def depth_from_pressure(self, pressure_pa: float) -> float:
        """z = (P - P_atm) / (rho g) [m], the hydrostatic law this sensor was built from."""
        return (pressure_pa - self.config.p_atm_pa) / self._rho_g

    def _measure(self, tv, battery, leaking) -> PressureSample:
        c, n = self.config, self._n.next()
        z = tv[Z]
        p = c.p_atm_pa + self._rho_g * (z if z > 0.0 else 0.0) + c.noise_std_pa * n[0]
        p = min(max(_quantise(p, c.resolution_pa), 0.0), c.max_pa)
        temp = _quantise(c.temperature_c + c.temperature_noise_std_c * n[1], c.temperature_resolution_c)
        return PressureSample(tv[T], p, temp)
