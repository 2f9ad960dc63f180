"""The one definition of every figure the lab, `rov-gcs plot` and the examples report (docs/lab.md, "Metrics").

Step responses, a step from `initial` to `target` sampled as (t [s] from the step, y), every figure in
percent of the step size |target - initial| (the normalised response s = (y - initial) / (target - initial)):
  rise time        from s = 0.1 to s = 0.9 (MATLAB stepinfo's default RiseTimeLimits [0.1 0.9]); inf if never.
  settling time    the time after which |s - 1| stays within SETTLE_PCT % (5 %); inf if the record ends outside
                   the band ("not settled"). This is MATLAB's stepinfo(y, t, target, initial,
                   'SettlingTimeThreshold', 0.05): stepinfo's default threshold is 2 %, we use 5 % because the
                   EKF's horizontal position wanders 2-4 cm on the 0.3 m acoustic fixes, the whole 2 % band
                   of a 1 m step, so a 2 % settling time would time the wander, not the loop; 5 % is the
                   textbook's other criterion (Ogata, Modern Control Engineering, sec. 5-3). Commands that
                   use another band (the sweep's --band) say so beside the figure.
  overshoot        max(0, max s - 1) x 100: how far the response passes the target; 0 if it never does.
  peak, peak time  max s and its time, only when the response passes the target and turns back inside the
                   record; otherwise peak time is None ("no overshoot", or "still rising" at the record's
                   end), never the end of the record.
  steady error     |mean of s over the last TAIL_S (2 s) - 1| x 100.
Tracking (the helix, `rov-gcs plot`): error e = actual - reference [m, NED] per axis (positive: the vehicle
is north / east / below the reference); RMS, standard deviation, mean and max |e| over the samples.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

SETTLE_PCT = 5.0
TAIL_S = 2.0
ERROR_SIGN = "actual - reference"
DEFINITIONS = (f"Metrics (gcs_tools/lab/metrics.py): rise 10-90 % of the step; settling time = when the response "
               f"stays within +-{SETTLE_PCT:g} % of the step around the target (MATLAB stepinfo with "
               f"SettlingTimeThreshold {SETTLE_PCT / 100:g}; inf = not settled); overshoot = peak beyond the "
               f"target in % of the step; peak time only when the response passes the target and turns back "
               f"(else N/A); steady error = |mean of the last {TAIL_S:g} s - target| in % of the step; tracking "
               f"error = {ERROR_SIGN} [m, NED]; angle errors the short way round (179 vs -179 deg: 2 deg), "
               f"yaw unwrapped from its start.")


@dataclass(frozen=True)
class StepInfo:
    rise_time_s: float
    settling_time_s: float
    overshoot_pct: float
    peak: float
    peak_time_s: float | None
    steady_error_pct: float
    settle_pct: float = SETTLE_PCT

    @property
    def settled(self) -> bool:
        return math.isfinite(self.settling_time_s)

    def as_dict(self) -> dict:
        return dict(asdict(self), settled=self.settled)

    def meets(self, rise_s=2.0, settle_s=5.0, steady_pct=5.0, overshoot_pct=30.0) -> bool:
        """the paper's targets (section 2.3): rise 2 s, settling 5 s, steady error 5 %, overshoot 30 %."""
        return (self.rise_time_s <= rise_s and self.settling_time_s <= settle_s
                and self.steady_error_pct <= steady_pct and self.overshoot_pct <= overshoot_pct)


def step_info(t, y, initial: float, target: float, settle_pct: float = SETTLE_PCT,
              tail_s: float = TAIL_S) -> StepInfo:
    """Figures of a step from `initial` to `target` sampled as (t [s] from the step, y) (module docstring).

    peak is normalised to the step (1.0 = exactly the target), as the paper's "peak amplitude"."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    step = target - initial
    if step == 0 or len(t) < 3:
        raise ValueError("a step needs a non-zero size and at least three samples")
    s = (y - initial) / step                      # normalised response: 0 -> 1
    above10 = np.nonzero(s >= 0.1)[0]
    above90 = np.nonzero(s >= 0.9)[0]
    rise = float(t[above90[0]] - t[above10[0]]) if len(above90) and len(above10) else math.inf
    i_peak = int(np.argmax(s))
    overshoot = max(0.0, float(s[i_peak] - 1.0) * 100.0)
    peak_time = float(t[i_peak]) if overshoot > 0.0 and i_peak < len(s) - 1 else None
    outside = np.nonzero(np.abs(s - 1.0) > settle_pct / 100.0)[0]
    if len(outside) == 0:
        settling = 0.0
    elif outside[-1] == len(s) - 1:
        settling = math.inf
    else:
        settling = float(t[outside[-1] + 1])
    tail = s[t >= t[-1] - tail_s]
    steady = abs(float(np.mean(tail)) - 1.0) * 100.0
    return StepInfo(rise_time_s=rise, settling_time_s=settling, overshoot_pct=overshoot, peak=float(s[i_peak]),
                    peak_time_s=peak_time, steady_error_pct=steady, settle_pct=settle_pct)


def tracking_error(actual, reference) -> np.ndarray:
    """e = actual - reference, element-wise (the one sign: positive when the vehicle is beyond the reference
    along the axis: north, east, down of it)."""
    return np.asarray(actual, dtype=float) - np.asarray(reference, dtype=float)


def tracking_stats(error, axes=("x", "y", "z")) -> dict:
    """Per axis of e (n, len(axes)) [m]: {'rms_m', 'std_m', 'mean_m', 'max_abs_m'} each {axis: value},
    and the 3-D RMS 'rms_3d_m'."""
    e = np.asarray(error, dtype=float)
    if e.ndim != 2 or len(e) == 0:
        raise ValueError("no tracking samples")
    return {"rms_m": dict(zip(axes, np.sqrt(np.mean(e ** 2, axis=0)).tolist())),
            "std_m": dict(zip(axes, np.std(e, axis=0).tolist())),
            "mean_m": dict(zip(axes, np.mean(e, axis=0).tolist())),
            "max_abs_m": dict(zip(axes, np.max(np.abs(e), axis=0).tolist())),
            "rms_3d_m": float(np.sqrt(np.mean(np.sum(e ** 2, axis=1))))}
