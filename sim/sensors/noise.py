"""What every simulated sensor shares: seeded white noise, bias, its own schedule, and faults.

Noise convention (the one PX4 SITL, rotors_simulator and Kalibr use): a white-noise density N
[unit/sqrt(Hz)] sampled at rate f gives a discrete standard deviation per sample
    sigma_d = N * sqrt(f)                      (discrete_std)
and a bias random-walk density B [unit/s/sqrt(Hz)] gives, per sample interval dt = 1/f,
    b_k+1 = b_k + B * sqrt(dt) * n_k,  n_k ~ N(0, 1)   (random_walk_step_std)
so after T seconds the bias has spread to std B * sqrt(T).

Schedule: a sensor remembers the time it next falls due and advances it by its period, so a rate
that is not a multiple of the plant step still averages right (26 Hz on a 5 ms step gives 26 samples
per second). It samples at most once per call; a rate above the step rate is capped at the step rate.
`due` is the earliest time the sensor has anything to do (a sample, or a delayed delivery), so the
suite calls it only then: one float comparison per sensor and step.

Sensors read the truth vector (sim/truth.py layout) as a list of Python floats: scalar maths on a
list is cheaper than numpy on 3-vectors, and it is built once per step for all sensors.

Faults (injectable at run time, cleared by clear_fault()):
    "stop"                no more samples;
    "freeze"              the last sample's values repeated with new timestamps;
    ("bias", value)       value added to the sensor's main field (scalar, or one value per axis);
    ("bias", value, name) the same on another field the sensor lists in BIAS_FIELDS.
The noise streams advance whatever the fault, so clearing a fault resumes the very stream the
sensor would have produced without it. Bad fault requests raise ValueError and change nothing.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..truth import T

EPS_T = 1e-9  # s: tolerance on "falls due", far below any step, far above float round-off


def discrete_std(density: float, rate_hz: float) -> float:
    """Per-sample std of white noise with one-sided density [unit/sqrt(Hz)] sampled at rate_hz."""
    return density * math.sqrt(rate_hz)


def random_walk_step_std(density: float, rate_hz: float) -> float:
    """Per-sample std of the increment of a random walk with density [unit/s/sqrt(Hz)] at rate_hz."""
    return density / math.sqrt(rate_hz)


class NormalBlock:
    """Standard normal draws from one Generator, `width` per sample, drawn `rows` samples at a time.

    One numpy call per block instead of one per sample keeps a sample's cost to microseconds; the
    values come back as a Python list for cheap scalar maths. numpy fills the block in order, so the
    stream is the same whatever `rows` is.
    """
    __slots__ = ("_rng", "_width", "_rows", "_block", "_i")

    def __init__(self, rng: np.random.Generator, width: int, rows: int = 256):
        self._rng, self._width, self._rows = rng, width, rows
        self._block: list[list[float]] = []
        self._i = rows

    def next(self) -> list[float]:
        i = self._i
        if i >= self._rows:
            self._block = self._rng.standard_normal((self._rows, self._width)).tolist()
            i = 0
        self._i = i + 1
        return self._block[i]


class Sensor:
    """Base of every sensor: schedule and faults. A subclass sets `name`, `BIAS_FIELDS` (field name to
    size, 1 for a scalar; the first is the default bias target) and implements `_measure`.
    `tv` below is the truth vector (a list of floats, layout in sim/truth.py)."""
    name = "sensor"
    BIAS_FIELDS: dict[str, int] = {}

    def __init__(self, rate_hz: float):
        self.rate_hz = float(rate_hz)
        self._next_sample = -math.inf     # -inf: at the first update
        self.due = -math.inf              # earliest time [s] update has anything to do
        self._mode: str | None = None
        self._bias: tuple[str, float | np.ndarray] | None = None
        self._last = None

    # --- what a subclass provides -------------------------------------------------------------
    def _measure(self, tv, battery, leaking):
        """One noisy sample from the truth vector tv (or None when there is nothing to measure)."""
        raise NotImplementedError

    def _period(self, tv) -> float:
        """Time to the next sample [s]; the DVL's depends on its altitude."""
        return 1.0 / self.rate_hz

    def _extra_due(self, tv, battery, leaking) -> bool:
        """True to sample now although the schedule says not yet (the leak detector on a change)."""
        return False

    def _emit(self, sample, out: list) -> None:
        out.append(sample)

    # --- the schedule ------------------------------------------------------------------------
    def update(self, tv, out: list, battery=None, leaking: bool = False) -> None:
        """Append to out the sample that fell due at time tv[T], if any (the suite calls this when due)."""
        t = tv[T]
        te = t + EPS_T
        if te >= self._next_sample:
            period = self._period(tv)
            due = (self._next_sample if self._next_sample > -math.inf else t) + period
            self._next_sample = self.due = due if due > te else t + period
        elif not self._extra_due(tv, battery, leaking):
            return
        sample = self._measure(tv, battery, leaking)
        if sample is None or self._mode == "stop":
            return
        if self._mode == "freeze" and self._last is not None:
            sample = replace(self._last, t=sample.t)
        elif self._bias is not None:
            name, value = self._bias
            sample = replace(sample, **{name: getattr(sample, name) + value})
        self._last = sample
        self._emit(sample, out)

    def reset(self) -> None:
        """Forget the schedule and the last sample (after the plant's clock is reset); faults and the
        hardware's turn-on biases stay."""
        self._next_sample = self.due = -math.inf
        self._last = None

    # --- faults ------------------------------------------------------------------------------
    def inject(self, fault) -> None:
        """Inject "stop", "freeze", ("bias", value) or ("bias", value, field); see the module doc."""
        if isinstance(fault, str):
            if fault not in ("stop", "freeze"):
                raise ValueError(f"{self.name}: unknown fault {fault!r}; expected 'stop', 'freeze' or ('bias', value)")
            self._mode = fault
            return
        if not (isinstance(fault, tuple) and len(fault) in (2, 3) and fault[0] == "bias"):
            raise ValueError(f"{self.name}: unknown fault {fault!r}; expected 'stop', 'freeze' or ('bias', value)")
        if not self.BIAS_FIELDS:
            raise ValueError(f"{self.name}: a bias fault has no meaning for this sensor")
        name = fault[2] if len(fault) == 3 else next(iter(self.BIAS_FIELDS))
        if name not in self.BIAS_FIELDS:
            raise ValueError(f"{self.name}: cannot bias {name!r}; biasable fields: {', '.join(self.BIAS_FIELDS)}")
        size = self.BIAS_FIELDS[name]
        try:
            value = np.array(fault[1], dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{self.name}: bias value {fault[1]!r} is not a number or vector") from None
        if not np.all(np.isfinite(value)) or value.shape not in ((), (size,)):
            raise ValueError(f"{self.name}: bias on {name} must be a finite scalar"
                             f"{f' or {size}-vector' if size > 1 else ''}, got {fault[1]!r}")
        if size == 1:
            value = float(value)
        else:
            value = np.broadcast_to(value, (size,)).copy()
            value.setflags(write=False)
        self._bias = (name, value)

    def clear_fault(self) -> None:
        """Back to healthy: no stop, no freeze, no injected bias."""
        self._mode = None
        self._bias = None

    @property
    def fault(self) -> str | None:
        """"stop", "freeze" or None (see `bias` for an injected bias)."""
        return self._mode

    @property
    def bias(self) -> tuple[str, float | np.ndarray] | None:
        """The injected bias as (field, value), or None."""
        return self._bias

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.name!r} {self.rate_hz:g} Hz fault={self._mode} bias={self._bias}>"
