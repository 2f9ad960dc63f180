"""One discrete PID controller, shaped like ArduPilot's AC_PID.

    output = clamp(P + I + D + FF, -output_max, +output_max)
    P = kp * e                                 e = target - measurement
    I = integral of ki * e dt, clamped to +-imax, bled off by back-calculation
    D = -kd * LPF(d measurement / dt)          derivative on measurement, so a set-point step
                                               kicks only the P term (Astrom & Hagglund 2006, sec. 3.3)
    FF = the caller's feed-forward (reference rate and acceleration terms)

Units are whatever the caller uses consistently (the controller feeds errors in m or rad and reads
outputs as accelerations in m/s^2 or rad/s^2). dt is in seconds.

Anti-windup has two parts. Clamping: |I| <= imax always. Back-calculation: after the wrench has been
allocated the controller tells the PID which fraction of its output the thrusters really delivered
(`saturated(fraction)`); the integrator is then moved toward the delivered value with the tracking time
t_track, dI = (delivered - output) * dt / t_track (Astrom & Hagglund 2006, eq. 3.11 / Fig. 3.12).
The default tracking time is sqrt(Ti * Td) (Ti = kp/ki, Td = kd/kp), their rule of thumb, bounded below by dt.

One definition, two users: the arithmetic lives in the numba kernels `pid_step`, `pid_step_from`,
`pid_saturated` and `pid_reset`, which work on a gains row `g` (G_* indices) and a state row `s` (S_* indices).
The `PID` class wraps them for a single axis; the controller's kernel (control_law.py) calls the same
functions for its six loops, whose rows live in the controller's arrays (the PIDs it exposes are views on them).
The kernels are the only implementation (no plain-Python twin); their reference is the closed forms that
tests/test_pid.py checks each term against: P + I + FF with I = sum ki e dt, the D low-pass against
1 - (1 - alpha)^k, the IMAX clamp, the back-calculation equilibrium of eq. 3.11, the output limit and the
bumpless reset's output; tests/test_controller.py::test_the_controllers_loops_are_the_pid_class holds the
controller's six loops equal to this class.
"""
from __future__ import annotations

import math

from compiled import njit
import numpy as np

# Gains row: kp, ki, kd, imax, output_max, d_filter_hz, t_track.
G_KP, G_KI, G_KD, G_IMAX, G_OUTMAX, G_FC, G_TTRACK = range(7)
N_GAINS = 7
# State row: integrator (= the I term), filtered rate, last measurement, last dt, the P, D and FF terms of the
# last update, its error and output, and whether update_from() has a measurement to difference (0 / 1).
S_INTEG, S_RATEF, S_LASTM, S_LASTDT, S_P, S_D, S_FF, S_ERROR, S_OUTPUT, S_PRIMED = range(10)
N_STATE = 10


@njit(cache=True)
def _clamp(v, lo, hi):
    # min(hi, max(lo, v)) with Python's semantics: a NaN v gives lo, as min(hi, max(lo, nan)) does.
    v = v if v > lo else lo
    return v if v < hi else hi


@njit(cache=True)
def _back_calculate(g, s, shortfall, dt):
    # Astrom & Hagglund eq. 3.11: dI/dt = ki e + (delivered - demanded) / Tt; the first part is in pid_step().
    # The gain per step is capped at 1 so a tracking time shorter than dt cannot flip the sign.
    if g[G_KI] > 0.0 and g[G_IMAX] > 0.0:
        gain = min(1.0, dt / g[G_TTRACK])
        s[S_INTEG] = _clamp(s[S_INTEG] + gain * shortfall, -g[G_IMAX], g[G_IMAX])


@njit(cache=True)
def pid_step(g, s, error, rate, dt, ff):
    """One update (see PID.update); dt > 0 is the caller's to check. Returns the output."""
    fc = g[G_FC]
    if fc > 0.0:
        # First-order low-pass, AC_PID / LowPassFilter form: alpha = dt / (dt + 1 / (2 pi fc)).
        alpha = dt / (dt + 1.0 / (2.0 * math.pi * fc))
        rate_filtered = s[S_RATEF] + alpha * (rate - s[S_RATEF])
    else:
        rate_filtered = rate
    imax = g[G_IMAX]
    if imax > 0.0 and g[G_KI] > 0.0:
        integrator = _clamp(s[S_INTEG] + g[G_KI] * error * dt, -imax, imax)
    else:
        integrator = 0.0
    p = g[G_KP] * error
    d = -g[G_KD] * rate_filtered
    total = p + integrator + d + ff
    limit = g[G_OUTMAX]
    output = limit if total > limit else (-limit if total < -limit else total)
    s[S_RATEF] = rate_filtered
    s[S_INTEG] = integrator
    s[S_ERROR] = error
    s[S_P] = p
    s[S_D] = d
    s[S_FF] = ff
    s[S_OUTPUT] = output
    s[S_LASTDT] = dt
    if total != output:
        _back_calculate(g, s, output - total, dt)
    return output


@njit(cache=True)
def pid_step_from(g, s, target, measurement, dt, ff):
    """One update from a target and a measurement, differentiating the measurement (see PID.update_from)."""
    rate = (measurement - s[S_LASTM]) / dt if s[S_PRIMED] != 0.0 else 0.0
    s[S_LASTM] = measurement
    s[S_PRIMED] = 1.0
    return pid_step(g, s, target - measurement, rate, dt, ff)


@njit(cache=True)
def pid_saturated(g, s, fraction):
    """Only `fraction` of the last output reached the water: back-calculate (see PID.saturated)."""
    if s[S_LASTDT] <= 0.0 or fraction >= 1.0:
        return
    fraction = max(0.0, fraction)
    _back_calculate(g, s, (fraction - 1.0) * s[S_OUTPUT], s[S_LASTDT])


@njit(cache=True)
def pid_reset(g, s, output, error, rate, ff, measurement, has_measurement):
    """Bumpless transfer (see PID.reset); `measurement` counts only when has_measurement."""
    s[S_RATEF] = rate
    integ = output - g[G_KP] * error + g[G_KD] * rate - ff
    if g[G_IMAX] > 0.0 and g[G_KI] > 0.0:
        s[S_INTEG] = _clamp(integ, -g[G_IMAX], g[G_IMAX])
    else:
        s[S_INTEG] = 0.0
    if has_measurement:
        s[S_LASTM] = measurement
        s[S_PRIMED] = 1.0
    else:
        s[S_PRIMED] = 0.0
    s[S_ERROR] = error
    s[S_P] = g[G_KP] * error
    s[S_D] = -g[G_KD] * rate
    s[S_FF] = ff
    s[S_OUTPUT] = _clamp(s[S_P] + s[S_INTEG] + s[S_D] + ff, -g[G_OUTMAX], g[G_OUTMAX])
    s[S_LASTDT] = 0.0


def _state_property(index: int, doc: str) -> property:
    return property(lambda self: float(self._s[index]), doc=doc)


def _gain_property(index: int, doc: str) -> property:
    return property(lambda self: float(self._g[index]), doc=doc)


class PID:
    """A single-axis PID with derivative on measurement, D low-pass, IMAX, back-calculation and bumpless reset.

    kp, ki, kd: gains (output per unit error, per unit error-second, per unit rate).
    imax: bound on |I| (0 disables the integrator).
    output_max: bound on |output| (inf for none).
    d_filter_hz: cut-off of the first-order low-pass on the measured rate [Hz]; 0 = unfiltered.
    t_track: back-calculation tracking time [s]; None picks sqrt(Ti*Td) (or Ti when kd = 0).
    gains, state: optional rows (N_GAINS, N_STATE float64) to keep the PID in, e.g. views on a controller's
    arrays; by default the PID owns its own.
    """

    __slots__ = ("_g", "_s")

    def __init__(self, kp: float = 0.0, ki: float = 0.0, kd: float = 0.0, imax: float = 0.0,
                 output_max: float = math.inf, d_filter_hz: float = 0.0, t_track: float | None = None,
                 gains: np.ndarray | None = None, state: np.ndarray | None = None):
        self._g = np.zeros(N_GAINS) if gains is None else gains
        self._s = np.zeros(N_STATE) if state is None else state
        if self._g.shape != (N_GAINS,) or self._s.shape != (N_STATE,):
            raise ValueError(f"PID rows must have shapes ({N_GAINS},) and ({N_STATE},)")
        self.set_gains(kp, ki, kd, imax, output_max, d_filter_hz, t_track)
        self._s[:] = 0.0

    kp = _gain_property(G_KP, "proportional gain")
    ki = _gain_property(G_KI, "integral gain")
    kd = _gain_property(G_KD, "derivative gain")
    imax = _gain_property(G_IMAX, "bound on |I|")
    output_max = _gain_property(G_OUTMAX, "bound on |output|")
    d_filter_hz = _gain_property(G_FC, "D low-pass cut-off [Hz]")
    t_track = _gain_property(G_TTRACK, "back-calculation tracking time [s]")
    integrator = _state_property(S_INTEG, "the integrator")
    i = _state_property(S_INTEG, "the I term of the last update (the integrator)")
    p = _state_property(S_P, "the P term of the last update")
    d = _state_property(S_D, "the D term of the last update")
    ff = _state_property(S_FF, "the feed-forward of the last update")
    error = _state_property(S_ERROR, "the error of the last update")
    output = _state_property(S_OUTPUT, "the output of the last update")
    rate_filtered = _state_property(S_RATEF, "the low-passed measured rate")
    last_measurement = _state_property(S_LASTM, "the measurement update_from() last saw")
    last_dt = _state_property(S_LASTDT, "dt of the last update [s] (0 after a reset)")

    def set_gains(self, kp: float, ki: float, kd: float, imax: float = 0.0,
                  output_max: float = math.inf, d_filter_hz: float = 0.0, t_track: float | None = None) -> None:
        """Change gains and limits without touching the state (AC_PID's parameter reload). Bad values raise."""
        values = {"kp": kp, "ki": ki, "kd": kd, "imax": imax, "output_max": output_max,
                  "d_filter_hz": d_filter_hz}
        for name, value in values.items():
            if math.isnan(value) or value < 0.0:
                raise ValueError(f"PID {name} must be >= 0, got {value}")
        for name in ("kp", "ki", "kd", "imax", "d_filter_hz"):
            if math.isinf(values[name]):
                raise ValueError(f"PID {name} must be finite, got {values[name]}")
        if t_track is not None and not (t_track > 0.0 and math.isfinite(t_track)):
            raise ValueError(f"PID t_track must be a positive number of seconds, got {t_track}")
        if t_track is None:
            if ki > 0.0 and kp > 0.0:
                ti = kp / ki
                t_track = math.sqrt(ti * kd / kp) if kd > 0.0 else ti
            elif ki > 0.0:
                t_track = 1.0 / ki
            else:
                t_track = 1.0
        self._g[:] = (kp, ki, kd, imax, output_max, d_filter_hz, t_track)

    def update(self, error: float, rate: float, dt: float, ff: float = 0.0) -> float:
        """One step with the error (target - measurement) and the measurement's rate of change.

        rate is d(measurement)/dt minus any reference rate the caller wants followed (e.g. v - v_ref);
        the D term never sees the set-point itself, so set-point steps do not kick it.
        """
        if not dt > 0.0:
            raise ValueError(f"PID dt must be > 0 s, got {dt}")
        return pid_step(self._g, self._s, float(error), float(rate), float(dt), float(ff))

    def update_from(self, target: float, measurement: float, dt: float, ff: float = 0.0) -> float:
        """One step from a target and a measurement, differentiating the measurement itself."""
        if not dt > 0.0:
            raise ValueError(f"PID dt must be > 0 s, got {dt}")
        return pid_step_from(self._g, self._s, float(target), float(measurement), float(dt), float(ff))

    def saturated(self, fraction: float) -> None:
        """Tell the PID that only `fraction` (0..1) of its last output reached the water (back-calculation)."""
        pid_saturated(self._g, self._s, float(fraction))

    def reset(self, output: float = 0.0, error: float = 0.0, rate: float = 0.0, ff: float = 0.0,
              measurement: float | None = None) -> None:
        """Bumpless transfer: set the state so that the next update with (error, rate, ff) yields `output`.

        The integrator takes whatever the P, D and FF terms do not supply (within +-imax); the D filter
        starts at `rate`; `measurement` seeds update_from()'s differencing.
        """
        for name, value in (("output", output), ("error", error), ("rate", rate), ("ff", ff)):
            if not math.isfinite(value):
                raise ValueError(f"PID reset {name} must be finite, got {value}")
        has = measurement is not None
        pid_reset(self._g, self._s, float(output), float(error), float(rate), float(ff),
                  float(measurement) if has else 0.0, has)
