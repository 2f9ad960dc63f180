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
"""
from __future__ import annotations

import math


class PID:
    """A single-axis PID with derivative on measurement, D low-pass, IMAX, back-calculation and bumpless reset.

    kp, ki, kd: gains (output per unit error, per unit error-second, per unit rate).
    imax: bound on |I| (0 disables the integrator).
    output_max: bound on |output| (inf for none).
    d_filter_hz: cut-off of the first-order low-pass on the measured rate [Hz]; 0 = unfiltered.
    t_track: back-calculation tracking time [s]; None picks sqrt(Ti*Td) (or Ti when kd = 0).
    """

    __slots__ = ("kp", "ki", "kd", "imax", "output_max", "d_filter_hz", "t_track",
                 "integrator", "rate_filtered", "last_measurement", "last_dt",
                 "p", "i", "d", "ff", "error", "output", "_primed")

    def __init__(self, kp: float = 0.0, ki: float = 0.0, kd: float = 0.0, imax: float = 0.0,
                 output_max: float = math.inf, d_filter_hz: float = 0.0, t_track: float | None = None):
        self.set_gains(kp, ki, kd, imax, output_max, d_filter_hz, t_track)
        self.integrator = 0.0
        self.rate_filtered = 0.0
        self.last_measurement = 0.0
        self.last_dt = 0.0
        self._primed = False
        self.p = self.i = self.d = self.ff = self.error = self.output = 0.0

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
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self.imax, self.output_max, self.d_filter_hz = float(imax), float(output_max), float(d_filter_hz)
        if t_track is None:
            if ki > 0.0 and kp > 0.0:
                ti = kp / ki
                t_track = math.sqrt(ti * kd / kp) if kd > 0.0 else ti
            elif ki > 0.0:
                t_track = 1.0 / ki
            else:
                t_track = 1.0
        self.t_track = float(t_track)

    def update(self, error: float, rate: float, dt: float, ff: float = 0.0) -> float:
        """One step with the error (target - measurement) and the measurement's rate of change.

        rate is d(measurement)/dt minus any reference rate the caller wants followed (e.g. v - v_ref);
        the D term never sees the set-point itself, so set-point steps do not kick it.
        """
        if not dt > 0.0:
            raise ValueError(f"PID dt must be > 0 s, got {dt}")
        # Locals rather than repeated attribute reads and writes: this runs six times per control tick.
        fc = self.d_filter_hz
        if fc > 0.0:
            # First-order low-pass, AC_PID / LowPassFilter form: alpha = dt / (dt + 1 / (2 pi fc)).
            alpha = dt / (dt + 1.0 / (2.0 * math.pi * fc))
            rate_filtered = self.rate_filtered + alpha * (rate - self.rate_filtered)
        else:
            rate_filtered = rate
        imax, ki = self.imax, self.ki
        if imax > 0.0 and ki > 0.0:
            integrator = min(imax, max(-imax, self.integrator + ki * error * dt))
        else:
            integrator = 0.0
        p = self.kp * error
        d = -self.kd * rate_filtered
        total = p + integrator + d + ff
        limit = self.output_max
        output = limit if total > limit else (-limit if total < -limit else total)
        self.rate_filtered = rate_filtered
        self.integrator = self.i = integrator
        self.error, self.p, self.d, self.ff = error, p, d, ff
        self.output = output
        self.last_dt = dt
        if total != output:
            self._back_calculate(output - total, dt)
        return output

    def update_from(self, target: float, measurement: float, dt: float, ff: float = 0.0) -> float:
        """One step from a target and a measurement, differentiating the measurement itself."""
        if not dt > 0.0:
            raise ValueError(f"PID dt must be > 0 s, got {dt}")
        rate = (measurement - self.last_measurement) / dt if self._primed else 0.0
        self.last_measurement = measurement
        self._primed = True
        return self.update(target - measurement, rate, dt, ff)

    def saturated(self, fraction: float) -> None:
        """Tell the PID that only `fraction` (0..1) of its last output reached the water (back-calculation)."""
        if self.last_dt <= 0.0 or fraction >= 1.0:
            return
        fraction = max(0.0, fraction)
        self._back_calculate((fraction - 1.0) * self.output, self.last_dt)

    def _back_calculate(self, shortfall: float, dt: float) -> None:
        # Astrom & Hagglund eq. 3.11: dI/dt = ki e + (delivered - demanded) / Tt; the first part is in update().
        # The gain per step is capped at 1 so a tracking time shorter than dt cannot flip the sign.
        if self.ki > 0.0 and self.imax > 0.0:
            gain = min(1.0, dt / self.t_track)
            integ = self.integrator + gain * shortfall
            self.integrator = min(self.imax, max(-self.imax, integ))
            self.i = self.integrator

    def reset(self, output: float = 0.0, error: float = 0.0, rate: float = 0.0, ff: float = 0.0,
              measurement: float | None = None) -> None:
        """Bumpless transfer: set the state so that the next update with (error, rate, ff) yields `output`.

        The integrator takes whatever the P, D and FF terms do not supply (within +-imax); the D filter
        starts at `rate`; `measurement` seeds update_from()'s differencing.
        """
        for name, value in (("output", output), ("error", error), ("rate", rate), ("ff", ff)):
            if not math.isfinite(value):
                raise ValueError(f"PID reset {name} must be finite, got {value}")
        self.rate_filtered = rate
        integ = output - self.kp * error + self.kd * rate - ff
        if self.imax > 0.0 and self.ki > 0.0:
            self.integrator = min(self.imax, max(-self.imax, integ))
        else:
            self.integrator = 0.0
        if measurement is not None:
            self.last_measurement = float(measurement)
            self._primed = True
        else:
            self._primed = False
        self.error, self.p, self.i = error, self.kp * error, self.integrator
        self.d, self.ff = -self.kd * rate, ff
        self.output = min(self.output_max, max(-self.output_max, self.p + self.i + self.d + ff))
        self.last_dt = 0.0
