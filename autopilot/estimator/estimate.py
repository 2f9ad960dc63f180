"""The estimator's output: one immutable snapshot of the navigation state and its health.

Frames: earth NED, body FRD; SI units, radians. Arrays are owned by the snapshot (non-overlapping
slices of buffers made for it, never views of the filter's state) and must not be mutated by readers.

The filter builds one snapshot per control tick, so it holds as fields only what a tick reads (pose,
velocity, rates, flags, test ratios) and derives the rest (body velocity, biases, sigmas, rejection counts)
from its buffers when asked: those are read by telemetry a few times a second, not 50 times.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from autopilot.rotations import rotation_from_quat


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
    quaternion: np.ndarray
    euler: np.ndarray
    omega_body: np.ndarray
    attitude_ok: bool
    velocity_ok: bool
    depth_ok: bool
    horiz_pos_ok: bool
    velocity_test_ratio: float
    position_test_ratio: float
    height_test_ratio: float
    mag_test_ratio: float
    biases: np.ndarray          # (6): gyro bias [rad/s] then accelerometer bias [m/s^2], body FRD
    std: np.ndarray             # (15): one sigma of the error state (position, velocity, attitude, biases)
    rejected_counts: tuple      # (4): readings refused by the gates: dvl, position, depth, mag

    @property
    def velocity_body(self) -> np.ndarray:
        """Velocity in body FRD [m/s]: R(q)^T v_ned (R is the same matrix the filter holds for q)."""
        return rotation_from_quat(self.quaternion).T @ self.velocity_ned

    @property
    def gyro_bias(self) -> np.ndarray:
        return self.biases[0:3]

    @property
    def accel_bias(self) -> np.ndarray:
        return self.biases[3:6]

    @property
    def position_std(self) -> np.ndarray:
        return self.std[0:3]

    @property
    def velocity_std(self) -> np.ndarray:
        return self.std[3:6]

    @property
    def attitude_std(self) -> np.ndarray:
        return self.std[6:9]

    @property
    def rejected(self) -> dict[str, int]:
        return dict(zip(("dvl", "position", "depth", "mag"), self.rejected_counts))

    @property
    def eta(self) -> np.ndarray:
        """Fossen's eta = [x, y, z, phi, theta, psi]: NED position [m] and zyx Euler angles [rad]."""
        return np.concatenate((self.position_ned, self.euler))

    @property
    def nu(self) -> np.ndarray:
        """Fossen's nu = [u, v, w, p, q, r]: body FRD velocity [m/s] and angular rate [rad/s]."""
        return np.concatenate((self.velocity_body, self.omega_body))
