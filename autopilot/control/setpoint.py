"""What a mode asks of the six-DOF controller for one tick. nan means "this axis is not controlled".

position_ned (3) [m, NED]: held position; velocity_ned (3) [m/s, NED]: the velocity feed-forward along a held
position, or the velocity target of an axis whose position is nan; accel_ned (3) [m/s^2, NED]: acceleration
feed-forward; attitude (3) [rad]: roll, pitch, yaw (zyx Euler, body FRD to NED); rates (3) [rad/s, body FRD]:
p, q, r targets where the attitude is nan, feed-forward where it is set; manual (6) in [-1, 1]: the pilot's
normalised body wrench [X, Y, Z, K, M, N] for axes that are not held (scaled by the frame's capability).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def _frozen_nan(n: int) -> np.ndarray:
    a = np.full(n, np.nan)
    a.flags.writeable = False
    return a


# Shared read-only defaults: building a Setpoint each tick should not allocate for the axes left free.
_NAN3, _NAN6 = _frozen_nan(3), _frozen_nan(6)
_NDARRAY, _F64, _INF, _NEG_INF = np.ndarray, np.dtype(np.float64), math.inf, -math.inf


def _checked(name: str, value, n: int) -> np.ndarray:
    """value as a float64 array of n numbers, each finite or nan; ValueError otherwise."""
    # The common case (a float64 array) is recognised by identity tests, and the checks work on plain floats
    # (tolist) because numpy's per-call cost dominates for 3 elements.
    if type(value) is not _NDARRAY or value.dtype is not _F64:
        value = np.array(value, dtype=float).reshape(-1)
    if value.shape != (n,):
        raise ValueError(f"Setpoint.{name} needs {n} numbers (nan = not controlled), got {value.size}")
    xs = value.tolist()
    if _INF in xs or _NEG_INF in xs:
        raise ValueError(f"Setpoint.{name} must be finite or nan, got {value}")
    return value


@dataclass(slots=True, init=False)
class Setpoint:
    """Targets for one control tick (see the module docstring for units and frames).

    Arrays given are kept, not copied (the modes hand over fresh ones): do not mutate them afterwards.
    """
    position_ned: np.ndarray
    velocity_ned: np.ndarray
    accel_ned: np.ndarray
    attitude: np.ndarray
    rates: np.ndarray
    manual: np.ndarray

    def __init__(self, position_ned=_NAN3, velocity_ned=_NAN3, accel_ned=_NAN3, attitude=_NAN3, rates=_NAN3,
                 manual=_NAN6) -> None:
        # Runs once per control tick, so written out by hand rather than dataclass __init__ + __post_init__
        # (default factories and a getattr/setattr loop cost ~1 us a tick): the shared all-nan defaults are
        # valid by construction and skipped; fields are checked in declaration order, as before.
        self.position_ned = position_ned if position_ned is _NAN3 else _checked("position_ned", position_ned, 3)
        self.velocity_ned = velocity_ned if velocity_ned is _NAN3 else _checked("velocity_ned", velocity_ned, 3)
        self.accel_ned = accel_ned if accel_ned is _NAN3 else _checked("accel_ned", accel_ned, 3)
        self.attitude = attitude if attitude is _NAN3 else _checked("attitude", attitude, 3)
        self.rates = rates if rates is _NAN3 else _checked("rates", rates, 3)
        if manual is not _NAN6:
            manual = _checked("manual", manual, 6)
            if any(abs(x) > 1.0 for x in manual.tolist()):   # nan passes: a free axis
                raise ValueError(f"Setpoint.manual must lie in [-1, 1], got {manual}")
        self.manual = manual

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
