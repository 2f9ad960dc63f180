"""Step-response figures as MATLAB's stepinfo computes them (the paper's Table 3 uses these).

rise time: 10 % to 90 % of the step; overshoot: peak beyond the final value, percent of the step;
settling time: last time the response is outside a band of +-settle_pct % of the step around the
target; steady error: |final - target| in percent of the step, the final value being the mean of the
last `tail_s` seconds.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class StepInfo:
    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float
    peak: float
    peak_time_s: float
    steady_error_pct: float

    def as_dict(self) -> dict:
        return asdict(self)

    def meets(self, rise_s=2.0, settle_s=5.0, steady_pct=5.0, overshoot_pct=30.0) -> bool:
        """the paper's targets (section 2.3): rise 2 s, settling 5 s, steady error 5 %, overshoot 30 %."""
        return (self.rise_time_s <= rise_s and self.settling_time_s <= settle_s
                and self.steady_error_pct <= steady_pct and self.overshoot_pct <= overshoot_pct)


def step_info(t, y, initial: float, target: float, settle_pct: float = 5.0, tail_s: float = 2.0) -> StepInfo:
    """Figures of a step from `initial` to `target` sampled as (t [s] from the step, y).

    peak is normalised to the step (1.0 = exactly the target), as the paper's "peak amplitude".
    Values that never happen are inf (rise never reached) or 0 (no overshoot).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    step = target - initial
    if step == 0 or len(t) < 3:
        raise ValueError("a step needs a non-zero size and at least three samples")
    s = (y - initial) / step                      # normalised response: 0 -> 1
    above10 = np.nonzero(s >= 0.1)[0]
    above90 = np.nonzero(s >= 0.9)[0]
    rise = float(t[above90[0]] - t[above10[0]]) if len(above90) and len(above10) else np.inf
    i_peak = int(np.argmax(s))
    overshoot = max(0.0, float(s[i_peak] - 1.0) * 100.0)
    band = settle_pct / 100.0
    outside = np.nonzero(np.abs(s - 1.0) > band)[0]
    if len(outside) == 0:
        settling = 0.0
    elif outside[-1] == len(s) - 1:
        settling = np.inf
    else:
        settling = float(t[outside[-1] + 1])
    tail = s[t >= t[-1] - tail_s]
    steady = abs(float(np.mean(tail)) - 1.0) * 100.0
    return StepInfo(rise_time_s=rise, settling_time_s=settling, overshoot_pct=overshoot,
                    peak=float(s[i_peak]), peak_time_s=float(t[i_peak]), steady_error_pct=steady)
