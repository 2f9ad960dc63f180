"""The estimator's output: one immutable snapshot of the navigation state and its health.

Frames: earth NED, body FRD; SI units, radians. Arrays are owned by the snapshot (non-overlapping
slices of buffers made for it, never views of the filter's state) and must not be mutated by readers.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Estimate:
    """What the EKF believes at time t [s].

    position_ned [m], velocity_ned [m/s], velocity_body [m/s] (body FRD);
    quaternion [w, x, y, z] body -> NED; euler (roll, pitch, yaw) [rad], zyx;
    omega_body: bias-corrected gyro, body FRD [rad/s];
    gyro_bias [rad/s], accel_bias [m/s^2], body FRD;
    position_std, velocity_std [NED, m and m/s], attitude_std (about N, E, D) [rad]: one sigma;
    flags: attitude_ok (aligned, tilt and heading known), velocity_ok (recent DVL/fix aiding),
      depth_ok (recent depth fusion), horiz_pos_ok (horizontal std below EK_POS_STD_MAX with recent aiding);
    test ratios (EKF_STATUS_REPORT: innovation^2 / (gate^2 * variance), > 1 means rejected) of the
      latest velocity, position, height and mag (heading) innovations;
    rejected: counts of readings refused by the gates, per sensor ("dvl", "position", "depth", "mag").
    """

    t: float
    position_ned: np.ndarray
    velocity_ned: np.ndarray
    velocity_body: np.ndarray
    quaternion: np.ndarray
    euler: np.ndarray
    omega_body: np.ndarray
    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    position_std: np.ndarray
    velocity_std: np.ndarray
    attitude_std: np.ndarray
    attitude_ok: bool
    velocity_ok: bool
    depth_ok: bool
    horiz_pos_ok: bool
    velocity_test_ratio: float
    position_test_ratio: float
    height_test_ratio: float
    mag_test_ratio: float
    rejected: dict[str, int]

    @property
    def eta(self) -> np.ndarray:
        """Fossen's eta = [x, y, z, phi, theta, psi]: NED position [m] and zyx Euler angles [rad]."""
        return np.concatenate((self.position_ned, self.euler))

    @property
    def nu(self) -> np.ndarray:
        """Fossen's nu = [u, v, w, p, q, r]: body FRD velocity [m/s] and angular rate [rad/s]."""
        return np.concatenate((self.velocity_body, self.omega_body))
