"""The magnetometer: Earth's field (NED, from MagConfig) rotated into body FRD, plus white noise.

field_body = R^T m_ned + n, R the body-to-NED rotation of the truth quaternion [gauss].
No hard- or soft-iron distortion is modelled; inject ("bias", value) for a hard-iron offset.
"""
from __future__ import annotations

import numpy as np

from ..truth import QUAT, T
from .config import MagConfig
from .imu import ned_to_body
from .noise import NormalBlock, Sensor
from .samples import MagSample


class Magnetometer(Sensor):
    """Magnetometer at rate_hz (default 50 Hz)."""
    name = "mag"
    BIAS_FIELDS = {"field": 3}

    def __init__(self, config: MagConfig, rng: np.random.Generator):
        super().__init__(config.rate_hz)
        self.config = config
        self._m_ned = config.field_ned
        self._sigma = config.noise_std_gauss
        self._n = NormalBlock(rng, 3)

    def _measure(self, tv, battery, leaking) -> MagSample:
        bx, by, bz = ned_to_body(*tv[QUAT:QUAT + 4], *self._m_ned)
        n, s = self._n.next(), self._sigma
        return MagSample(tv[T], np.array((bx + s * n[0], by + s * n[1], bz + s * n[2])))
