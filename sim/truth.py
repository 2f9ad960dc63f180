"""The plant's true state, as one immutable snapshot: what sensors sample and tests compare against.

Frames: earth NED, body FRD. SI units, radians. The autopilot never sees this (only `sim/sitl.py`
passes sensor samples across); tests and the Zenoh truth topic do.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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
