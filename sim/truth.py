"""The plant's true state, as one immutable snapshot: what sensors sample and tests compare against.

Frames: earth NED, body FRD. SI units, radians. The autopilot never sees this (only `sim/sitl/vehicle.py`
passes sensor samples across); tests and the Zenoh truth topic do.

The same state also exists as one flat "truth vector" (layout below): the plant fills it with one
compiled call per step and the sensors read it as a list of Python floats, which is far cheaper on
the hot path than building a TrueState of nine arrays when only a few scalars are wanted.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Truth-vector layout: [t, eta (6), q (4), nu (6), nu_dot (6), current_ned (3), seafloor_depth,
#                       thrust_n (n), current_a (n)]
T, ETA, QUAT, NU, NU_DOT, CURRENT, SEAFLOOR, THRUST = 0, 1, 7, 11, 17, 23, 26, 27
Z = ETA + 2             # the depth, NED down [m]


def vector_size(n: int) -> int:
    """Length of the truth vector of a vehicle with n thrusters."""
    return THRUST + 2 * n


@dataclass(frozen=True, slots=True)
class TrueState:
    """t [s]; eta = [x, y, z, phi, theta, psi] (NED m, zyx Euler rad); nu = [u, v, w, p, q, r] (body FRD).

    quaternion: unit quaternion [w, x, y, z] rotating body FRD vectors into NED.
    nu_dot: time derivative of nu (body frame, as integrated) [m/s^2, rad/s^2].
    current_ned: water current velocity at the vehicle, NED [m/s].
    seafloor_depth: depth of the sea floor below the surface [m] (nan when there is none).
    thrust_n: each thruster's actual thrust after its lag [N]; current_a: each thruster's current draw [A].
    """
    t: float
    eta: np.ndarray
    nu: np.ndarray
    quaternion: np.ndarray
    nu_dot: np.ndarray
    current_ned: np.ndarray
    seafloor_depth: float
    thrust_n: np.ndarray
    current_a: np.ndarray

    @classmethod
    def from_vector(cls, v: np.ndarray) -> "TrueState":
        """The snapshot of a truth vector (layout above). The arrays are views of v: pass a fresh one."""
        n = (v.shape[0] - THRUST) // 2
        if v.shape != (vector_size(n),):
            raise ValueError(f"TrueState.from_vector: a truth vector has {THRUST} + 2 n entries, got shape {v.shape}")
        return cls(float(v[T]), v[ETA:QUAT], v[NU:NU_DOT], v[QUAT:NU], v[NU_DOT:CURRENT], v[CURRENT:SEAFLOOR],
                   float(v[SEAFLOOR]), v[THRUST:THRUST + n], v[THRUST + n:])

    def vector(self) -> list[float]:
        """The truth vector (layout above) as a list of floats: what the sensors read.
        Raises ValueError when a field has the wrong size (the sensors would misread it)."""
        parts = [np.asarray(getattr(self, name), dtype=float).ravel() for name, _ in _SIZES]
        for (name, size), a in zip(_SIZES, parts):
            if size is not None and a.size != size:
                raise ValueError(f"TrueState.{name}: expected {size} values, got {a.size}")
        if parts[-1].size != parts[-2].size:
            raise ValueError(f"TrueState: thrust_n has {parts[-2].size} values but current_a {parts[-1].size}")
        return np.concatenate(parts).tolist()


# The fields in truth-vector order with their sizes (None: one per thruster).
_SIZES = (("t", 1), ("eta", 6), ("quaternion", 4), ("nu", 6), ("nu_dot", 6), ("current_ned", 3),
          ("seafloor_depth", 1), ("thrust_n", None), ("current_a", None))
