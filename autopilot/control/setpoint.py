"""What a mode asks of the six-DOF controller for one tick. nan means "this axis is not controlled".

position_ned (3) [m, NED]: held position; velocity_ned (3) [m/s, NED]: the velocity feed-forward along a held
position, or the velocity target of an axis whose position is nan; accel_ned (3) [m/s^2, NED]: acceleration
feed-forward; attitude (3) [rad]: roll, pitch, yaw (zyx Euler, body FRD to NED); rates (3) [rad/s, body FRD]:
p, q, r targets where the attitude is nan, feed-forward where it is set; manual (6) in [-1, 1]: the pilot's
normalised body wrench [X, Y, Z, K, M, N] for axes that are not held (scaled by the frame's capability).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def _frozen_nan(n: int) -> np.ndarray:
    a = np.full(n, np.nan)
    a.flags.writeable = False
    return a


# Shared read-only defaults: building a Setpoint each tick should not allocate for the axes left free.
_NAN3, _NAN6 = _frozen_nan(3), _frozen_nan(6)
_FIELDS = (("position_ned", 3), ("velocity_ned", 3), ("accel_ned", 3), ("attitude", 3), ("rates", 3),
           ("manual", 6))
_NDARRAY, _F64, _SHAPES = np.ndarray, np.dtype(np.float64), {3: (3,), 6: (6,)}
_INF, _NEG_INF = math.inf, -math.inf


@dataclass(slots=True)
class Setpoint:
    """Targets for one control tick (see the module docstring for units and frames).

    Arrays given are kept, not copied (the modes hand over fresh ones): do not mutate them afterwards.
    """
    position_ned: np.ndarray = field(default_factory=lambda: _NAN3)
    velocity_ned: np.ndarray = field(default_factory=lambda: _NAN3)
    accel_ned: np.ndarray = field(default_factory=lambda: _NAN3)
    attitude: np.ndarray = field(default_factory=lambda: _NAN3)
    rates: np.ndarray = field(default_factory=lambda: _NAN3)
    manual: np.ndarray = field(default_factory=lambda: _NAN6)

    def __post_init__(self) -> None:
        # Runs once per control tick: the shared all-nan defaults are valid by construction and skipped, the
        # common case (a float64 array) is recognised by identity tests, and the checks work on plain floats
        # (tolist) because numpy's per-call cost dominates for 3 elements.
        for name, n in _FIELDS:
            value = getattr(self, name)
            if value is _NAN3 or value is _NAN6:
                continue
            if type(value) is not _NDARRAY or value.dtype is not _F64:
                value = np.array(value, dtype=float).reshape(-1)
                setattr(self, name, value)
            if value.shape != _SHAPES[n]:
                raise ValueError(f"Setpoint.{name} needs {n} numbers (nan = not controlled), got {value.size}")
            xs = value.tolist()
            if _INF in xs or _NEG_INF in xs:
                raise ValueError(f"Setpoint.{name} must be finite or nan, got {value}")
        if self.manual is not _NAN6 and any(abs(x) > 1.0 for x in self.manual.tolist()):   # nan passes: free axis
            raise ValueError(f"Setpoint.manual must lie in [-1, 1], got {self.manual}")

    @classmethod
    def hold_all(cls, position_ned, attitude, velocity_ned=None, accel_ned=None, rates=None) -> "Setpoint":
        """Hold a position [m, NED] and an attitude [roll, pitch, yaw rad], with optional feed-forward."""
        nan3 = (math.nan,) * 3
        return cls(position_ned=position_ned, attitude=attitude,
                   velocity_ned=nan3 if velocity_ned is None else velocity_ned,
                   accel_ned=nan3 if accel_ned is None else accel_ned,
                   rates=nan3 if rates is None else rates)

    @classmethod
    def manual_only(cls, manual) -> "Setpoint":
        """No axis held: the pilot's normalised wrench [X, Y, Z, K, M, N] in [-1, 1] goes straight out."""
        return cls(manual=manual)
