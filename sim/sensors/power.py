"""The power monitor (pack voltage, current, charge used) and the leak detector.

The power monitor samples the battery it is given (anything with voltage_v, current_a and
consumed_ah, normally sim.battery.Battery) with noise on voltage and current; the charge used is
the monitor's own integral in a real vehicle, here the battery's exact figure. With no battery it
reports nothing. The leak detector reports the enclosure's state at its rate and at once on a change.
"""
from __future__ import annotations

import numpy as np

from ..truth import T
from .config import PowerConfig
from .noise import NormalBlock, Sensor
from .samples import BatterySample, LeakSample


class PowerMonitor(Sensor):
    """Power sense module at rate_hz (default 10 Hz)."""
    name = "power"
    BIAS_FIELDS = {"voltage_v": 1, "current_a": 1}

    def __init__(self, config: PowerConfig, rng: np.random.Generator):
        super().__init__(config.rate_hz)
        self.config = config
        self._n = NormalBlock(rng, 2)

    def _measure(self, tv, battery, leaking) -> BatterySample | None:
        n = self._n.next()  # drawn even without a battery, so the stream does not depend on it
        if battery is None:
            return None
        c = self.config
        return BatterySample(tv[T], battery.voltage_v + c.voltage_noise_std_v * n[0],
                             battery.current_a + c.current_noise_std_a * n[1], battery.consumed_ah)


class LeakDetector(Sensor):
    """Leak probes: a LeakSample at leak_rate_hz (default 1 Hz) and whenever the state changes.
    A bias fault has no meaning for a boolean; "stop" and "freeze" work as everywhere."""
    name = "leak"
    BIAS_FIELDS: dict[str, int] = {}

    def __init__(self, config: PowerConfig):
        super().__init__(config.leak_rate_hz)
        self.seen: bool | None = None       # the state last reported (None: nothing yet)

    def _extra_due(self, tv, battery, leaking) -> bool:
        return bool(leaking) != self.seen

    def _measure(self, tv, battery, leaking) -> LeakSample:
        self.seen = bool(leaking)
        return LeakSample(tv[T], self.seen)

    def reset(self) -> None:
        super().reset()
        self.seen = None
