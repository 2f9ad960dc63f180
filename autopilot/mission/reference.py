"""The Reference: what a mission (or any trajectory generator) asks the position controller to follow."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


def _vec3(name: str, value) -> np.ndarray:
    v = np.array(value, dtype=float).reshape(-1)
    # The sum of three floats is finite only if each is (and none is absurdly large): cheaper than np.all.
    if v.shape != (3,) or not math.isfinite(v[0] + v[1] + v[2]):
        raise ValueError(f"Reference.{name} must be 3 finite numbers, got {value!r}")
    v.flags.writeable = False
    return v


@dataclass(frozen=True, slots=True)
class Reference:
    """A trajectory point in earth NED.

    position_ned [m], velocity_ned [m/s], accel_ned [m/s^2]: the point and its feed-forward
      derivatives (velocity and acceleration of the reference itself, not corrections).
    yaw [rad, NED heading, 0 north, clockwise positive]: nan means keep the current heading.
    yaw_rate [rad/s]: yaw feed-forward.
    surface: True asks for the surface (NAV_LAND): the controller may climb flat out and hold there.
    Arrays are copied and read-only; NaN or infinity in them is refused (ValueError).
    """
    position_ned: np.ndarray
    velocity_ned: np.ndarray = field(default_factory=lambda: _ZERO3)
    accel_ned: np.ndarray = field(default_factory=lambda: _ZERO3)
    yaw: float = math.nan
    yaw_rate: float = 0.0
    surface: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_ned", _vec3("position_ned", self.position_ned))
        object.__setattr__(self, "velocity_ned", _vec3("velocity_ned", self.velocity_ned))
        object.__setattr__(self, "accel_ned", _vec3("accel_ned", self.accel_ned))
        if math.isinf(self.yaw):
            raise ValueError("Reference.yaw must be finite or nan (keep heading)")
        if not math.isfinite(self.yaw_rate):
            raise ValueError("Reference.yaw_rate must be finite")

    @classmethod
    def trusted(cls, position_ned: np.ndarray, velocity_ned: np.ndarray, accel_ned: np.ndarray,
                yaw: float, yaw_rate: float, surface: bool) -> Reference:
        """Build without checks or copies, for generators whose arrays are finite float64 (3,) by
        construction and never mutated afterwards (the mission runner's per-tick path). The arrays
        are made read-only, so a consumer cannot change the generator's state through them."""
        position_ned.flags.writeable = velocity_ned.flags.writeable = accel_ned.flags.writeable = False
        ref = object.__new__(cls)
        for name, value in (("position_ned", position_ned), ("velocity_ned", velocity_ned),
                            ("accel_ned", accel_ned), ("yaw", yaw), ("yaw_rate", yaw_rate), ("surface", surface)):
            object.__setattr__(ref, name, value)
        return ref

    @classmethod
    def hold(cls, position_ned, yaw: float = math.nan, surface: bool = False) -> Reference:
        """Stay at position_ned at rest."""
        return cls(position_ned, yaw=yaw, surface=surface)
