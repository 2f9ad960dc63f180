"""Thruster model: command u in [-1, 1] -> steady thrust -> first-order lag -> current draw.

Command: ArduSub's PWM maps as u = (PWM - 1500 us) / 400 us, so 1100..1900 us is -1..1 (saturated there).
Steady thrust f(u) (T200, Blue Robotics performance data at 16 V):
    0                                             for |u| <= d  (dead band 1472..1528 us: d = 28/400)
    F_fwd (u^2 - d^2) / (1 - d^2)                 for u > d     (51.4 N at u = 1)
   -F_rev (u^2 - d^2) / (1 - d^2)                 for u < -d    (39.9 N at u = -1)
This is continuous at the dead-band edge, exact at full command and within a few newtons of the
published quadratic fit (58.0 u^2 / 45.4 u^2 N) in between.
Lag: f_dot = (f(u) - f) / T_f (von Benzon 2022: 63 % of a step in 20 ms, so T_f = 0.02 s).
Current: I = I_max (|f| / F_dir)^1.5. Why 1.5: momentum theory gives ideal shaft power
P = |T|^1.5 / sqrt(2 rho A) (Fossen 2021 ch. 6, propeller thrust; actuator-disc theory), and at a fixed
supply voltage the current is proportional to the power; scaled to the T200's 24.3 A at full thrust.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ThrusterArrays:
    """The n thrusters of a vehicle as flat arrays (N, N, fraction, s, A), for vectorised use."""
    max_forward_n: np.ndarray
    max_reverse_n: np.ndarray
    deadband: np.ndarray
    time_constant_s: np.ndarray
    max_current_a: np.ndarray

    @classmethod
    def of(cls, thrusters) -> "ThrusterArrays":
        def col(attr):
            return np.array([getattr(t, attr) for t in thrusters], dtype=float)
        return cls(col("max_forward_n"), col("max_reverse_n"), col("deadband"),
                   col("time_constant_s"), col("max_current_a"))


def steady_thrust(arrays: ThrusterArrays, u) -> np.ndarray:
    """Steady thrust [N] for commands u (saturated to [-1, 1]); positive along each thruster's direction."""
    u = np.clip(np.asarray(u, dtype=float), -1.0, 1.0)
    d = arrays.deadband
    shape = np.where(np.abs(u) > d, (u * u - d * d) / (1.0 - d * d), 0.0)
    return np.where(u >= 0.0, arrays.max_forward_n, -arrays.max_reverse_n) * shape


def command_for_thrust(arrays: ThrusterArrays, thrust_n) -> np.ndarray:
    """Inverse of steady_thrust: the command giving thrust_n [N]; refuses thrust beyond the limits."""
    f = np.asarray(thrust_n, dtype=float)
    limit = np.where(f >= 0.0, arrays.max_forward_n, arrays.max_reverse_n)
    if np.any(np.abs(f) > limit * (1.0 + 1e-12)) or not np.all(np.isfinite(f)):
        raise ValueError(f"thrust {f} outside the thrusters' limits (+{arrays.max_forward_n}, -{arrays.max_reverse_n}) N")
    d = arrays.deadband
    mag = np.sqrt(d * d + np.abs(f) / limit * (1.0 - d * d))
    return np.where(f == 0.0, 0.0, np.sign(f) * mag)


def lag_derivative(arrays: ThrusterArrays, thrust_n, target_n) -> np.ndarray:
    """First-order thruster lag: d/dt thrust = (target - thrust) / T_f  [N/s]."""
    return (np.asarray(target_n, dtype=float) - thrust_n) / arrays.time_constant_s


def current_draw(arrays: ThrusterArrays, thrust_n) -> np.ndarray:
    """Each thruster's current [A] at thrust_n [N]: I_max (|f| / F_dir)^1.5 (see module docstring)."""
    f = np.asarray(thrust_n, dtype=float)
    limit = np.where(f >= 0.0, arrays.max_forward_n, arrays.max_reverse_n)
    return arrays.max_current_a * np.minimum(np.abs(f) / limit, 1.0) ** 1.5
