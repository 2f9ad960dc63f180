"""The DVL (Water Linked A50): velocity over the sea floor in body FRD, and altitude, with bottom lock.

velocity = nu[0:3] + n, nu the body velocity relative to the ground (not the water);
altitude = seafloor_depth - z (along the vertical: the beams' tilt is ignored) + n.
The bottom is seen when the altitude is within [min, max]; the velocity is valid (bottom lock) when
the bottom is seen and the speed |nu[0:3]| is at most max_speed. An invalid sample carries nan for
the velocity (and for the altitude when the bottom is not seen), so nobody uses it by mistake.
Ping period: 1/max_rate at min altitude growing linearly to 1/min_rate at max altitude (and
1/min_rate while searching for the bottom): the ping must reach the floor and come back.
"""
from __future__ import annotations

import math

import numpy as np

from ..truth import NU, SEAFLOOR, T, Z
from .config import DvlConfig
from .noise import NormalBlock, Sensor
from .samples import DvlSample

_NAN3 = (math.nan, math.nan, math.nan)


class Dvl(Sensor):
    """DVL whose rate follows its altitude (4-26 Hz by default)."""
    name = "dvl"
    BIAS_FIELDS = {"velocity": 3, "altitude_m": 1}

    def __init__(self, config: DvlConfig, rng: np.random.Generator):
        super().__init__(config.max_rate_hz)
        self.config = config
        self._n = NormalBlock(rng, 4)

    def _altitude(self, tv) -> float:
        """True altitude if the bottom is within range, else nan."""
        alt = tv[SEAFLOOR] - tv[Z]
        c = self.config
        return alt if c.min_altitude_m <= alt <= c.max_altitude_m else math.nan  # nan compares False

    def _period(self, tv) -> float:
        c = self.config
        alt = self._altitude(tv)
        if math.isnan(alt):
            return 1.0 / c.min_rate_hz
        frac = (alt - c.min_altitude_m) / (c.max_altitude_m - c.min_altitude_m)
        return 1.0 / c.max_rate_hz + frac * (1.0 / c.min_rate_hz - 1.0 / c.max_rate_hz)

    def _measure(self, tv, battery, leaking) -> DvlSample:
        c, n = self.config, self._n.next()
        alt = self._altitude(tv)
        u, v, w = tv[NU:NU + 3]
        speed = math.sqrt(u * u + v * v + w * w)
        valid = not math.isnan(alt) and speed <= c.max_speed_m_s
        if valid:
            s = math.hypot(c.velocity_noise_floor_m_s, c.velocity_noise_fraction * speed)
            vel = (u + s * n[0], v + s * n[1], w + s * n[2])
        else:
            vel = _NAN3
        return DvlSample(tv[T], np.array(vel), alt + c.altitude_noise_std_m * n[3], valid)
