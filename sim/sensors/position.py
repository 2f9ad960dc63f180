"""The acoustic position fix (Water Linked UGPS G2 / USBL): NED position with noise, late.

std = max(floor, fraction * |p - p_topside|) (one sigma, each NED axis); position = p + std n.
The fix's t is its time of validity (when the vehicle was there); it is delivered latency_s later,
as a real locator's answer arrives after the acoustic round trip and the topside's processing.
Faults act when the fix is taken; "stop" also drops the fixes still in flight.
"""
from __future__ import annotations

import math
from collections import deque

import numpy as np

from ..truth import ETA, T
from .config import PositionConfig
from .noise import EPS_T, NormalBlock, Sensor
from .samples import PositionFix


class PositionSensor(Sensor):
    """Acoustic positioning at rate_hz (default 1 Hz) with latency (default 0.5 s)."""
    name = "position"
    BIAS_FIELDS = {"position_ned": 3}

    def __init__(self, config: PositionConfig, rng: np.random.Generator):
        super().__init__(config.rate_hz)
        self.config = config
        self._n = NormalBlock(rng, 3)
        self._pending: deque[PositionFix] = deque()

    def update(self, tv, out: list, battery=None, leaking: bool = False) -> None:
        """Take a fix when one falls due (queued), then deliver every fix whose latency has passed;
        `due` is then the earlier of the next fix and the next delivery."""
        super().update(tv, out, battery, leaking)
        pending = self._pending
        if self._mode == "stop":
            pending.clear()
        ready = tv[T] + EPS_T - self.config.latency_s
        while pending and pending[0].t <= ready:
            out.append(pending.popleft())
        self.due = self._next_sample
        if pending and pending[0].t + self.config.latency_s < self.due:
            self.due = pending[0].t + self.config.latency_s

    def _emit(self, sample: PositionFix, out: list) -> None:
        self._pending.append(sample)

    def reset(self) -> None:
        super().reset()
        self._pending.clear()

    def _measure(self, tv, battery, leaking) -> PositionFix:
        c, n = self.config, self._n.next()
        x, y, z = tv[ETA:ETA + 3]
        tx, ty, tz = c.topside_ned
        std = max(c.std_floor_m, c.std_fraction_of_range * math.sqrt((x - tx) ** 2 + (y - ty) ** 2 + (z - tz) ** 2))
        return PositionFix(tv[T], np.array((x + std * n[0], y + std * n[1], z + std * n[2])), std)
