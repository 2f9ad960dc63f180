"""The sensor suite: every simulated sensor of the vehicle, each at its own rate with its own noise.

The plant asks `is_due(t, leaking)` after every step (one comparison against the earliest due time)
and, only when something falls due, calls `update_vector(tv, battery, leaking)` with the truth
vector (sim/truth.py); `update(truth, ...)` does the same from a TrueState. Both return the samples
that fell due at that instant (a position fix whose latency has passed carries its earlier time of
validity). Each sensor draws from its own numpy Generator spawned from the suite's seed
(SeedSequence), so one sensor's rate or faults never change another's noise, and the same seed
gives the same streams.
"""
from __future__ import annotations

import math

import numpy as np

from ..truth import T, TrueState
from .config import SensorConfig
from .dvl import Dvl
from .imu import Imu
from .magnetometer import Magnetometer
from .noise import EPS_T, Sensor
from .position import PositionSensor
from .power import LeakDetector, PowerMonitor
from .pressure import PressureSensor

# The order in which generators are spawned: append new sensors at the end so old streams stay.
SENSOR_NAMES = ("imu", "mag", "pressure", "dvl", "position", "power", "leak")


class SensorSuite:
    """All sensors. suite["dvl"].inject("stop") etc.; suite.sensors lists them in SENSOR_NAMES order."""

    def __init__(self, config: SensorConfig | None = None, seed: int = 0):
        config = SensorConfig() if config is None else config
        if not isinstance(config, SensorConfig):
            raise TypeError(f"SensorSuite: config must be a SensorConfig, got {type(config).__name__}")
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"SensorSuite: seed must be a non-negative integer, got {seed!r}")
        self.config, self.seed = config, int(seed)
        rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(self.seed).spawn(len(SENSOR_NAMES))]
        built = (Imu(config.imu, config.g, rngs[0]), Magnetometer(config.mag, rngs[1]),
                 PressureSensor(config.pressure, config.g, rngs[2]), Dvl(config.dvl, rngs[3]),
                 PositionSensor(config.position, rngs[4]), PowerMonitor(config.power, rngs[5]),
                 LeakDetector(config.power))
        self._by_name: dict[str, Sensor] = {s.name: s for s in built}
        assert tuple(self._by_name) == SENSOR_NAMES
        self.sensors: tuple[Sensor, ...] = built
        self._timed = built[:-1]          # all but the leak detector, which also reports on a change
        self._leak = built[-1]
        self._t_last = -math.inf
        self._due = -math.inf             # the earliest of the sensors' due times

    def __getitem__(self, name: str) -> Sensor:
        try:
            return self._by_name[name]
        except KeyError:
            raise KeyError(f"no sensor {name!r}; sensors: {', '.join(SENSOR_NAMES)}") from None

    def is_due(self, t: float, leaking: bool = False) -> bool:
        """True when an update at time t [s] has something to do: a sensor falls due or the leak
        state changed. Cheap (one comparison), so the plant builds the truth vector only then."""
        return t + EPS_T >= self._due or bool(leaking) != self._leak.seen

    def update(self, truth: TrueState, battery=None, leaking: bool = False) -> list:
        """Samples that fell due at truth.t, in SENSOR_NAMES order. battery: what the power monitor
        reads (None: no power samples); leaking: the enclosure's true leak state."""
        if not isinstance(truth, TrueState):
            raise TypeError(f"SensorSuite.update: truth must be a TrueState, got {type(truth).__name__}")
        return self.update_vector(truth.vector(), battery, leaking)

    def update_vector(self, tv: list, battery=None, leaking: bool = False) -> list:
        """As update, from the truth vector tv (a list of floats, layout in sim/truth.py)."""
        t = tv[T]
        if not (math.isfinite(t) and t >= self._t_last):
            raise ValueError(f"SensorSuite.update: time {t!r} is not finite or goes back from {self._t_last!r}; "
                             "call reset() after resetting the plant's clock")
        self._t_last = t
        te = t + EPS_T
        out: list = []
        due = math.inf
        for sensor in self._timed:
            if te >= sensor.due:
                sensor.update(tv, out, battery, leaking)
            if sensor.due < due:
                due = sensor.due
        leak = self._leak
        if te >= leak.due or bool(leaking) != leak.seen:
            leak.update(tv, out, battery, leaking)
        self._due = min(due, leak.due)
        return out

    def reset(self) -> None:
        """Restart every schedule (the plant's clock was reset); faults and turn-on biases stay."""
        self._t_last = self._due = -math.inf
        for sensor in self.sensors:
            sensor.reset()

    def clear_faults(self) -> None:
        for sensor in self.sensors:
            sensor.clear_fault()
