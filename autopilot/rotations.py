"""The autopilot's rotation maths, one definition of each (ArduPilot's AP_Math is the model).

The autopilot may not import sim/kinematics.py, which keeps the plant's own copy. Each function here is the
readable reference; the compiled kernels (estimator/kernels.py, control/control_law.py) compile these same
definitions with numba instead of keeping hand copies, and tests/test_rotations.py holds every compiled twin
equal to its reference.

Convention everywhere: unit quaternion q = [w, x, y, z] (Hamilton, scalar first) rotating body FRD
vectors into NED, v_ned = R(q) v_body; Euler angles zyx (roll phi, pitch theta, yaw psi) [rad]
as Fossen (2021) eq. 2.18 (R = Rz(psi) Ry(theta) Rx(phi)). Scalar maths on Python floats:
for 3- and 4-vectors it is several times faster than numpy calls, and these sit on the EKF hot path.
"""
from __future__ import annotations

import math

import numpy as np

from compiled import njit


def skew(a, out: np.ndarray | None = None) -> np.ndarray:
    """S(a): the 3x3 matrix with S(a) b = a x b (Fossen (2021) eq. 2.10)."""
    s = np.zeros((3, 3)) if out is None else out
    ax, ay, az = float(a[0]), float(a[1]), float(a[2])
    s[0, 1] = -az
    s[0, 2] = ay
    s[1, 0] = az
    s[1, 2] = -ax
    s[2, 0] = -ay
    s[2, 1] = ax
    return s


def quat_multiply(p, q) -> tuple[float, float, float, float]:
    """Hamilton product p (x) q, as a tuple (w, x, y, z)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw)


def quat_from_rotvec(rx: float, ry: float, rz: float) -> tuple[float, float, float, float]:
    """Exp map: the unit quaternion of a rotation by |r| [rad] about r/|r| (Sola (2017) eq. 101)."""
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-9:
        # Second-order Taylor form keeps it exact to machine precision near zero.
        return (1.0 - angle * angle / 8.0, 0.5 * rx, 0.5 * ry, 0.5 * rz)
    s = math.sin(0.5 * angle) / angle
    return (math.cos(0.5 * angle), rx * s, ry * s, rz * s)


def quat_normalize(q) -> tuple[float, float, float, float]:
    """q / |q|, with the sign chosen so that w >= 0 (the same rotation, a unique representative)."""
    w, x, y, z = q
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0.0:
        raise ValueError("cannot normalise a zero or non-finite quaternion")
    if w < 0.0:
        n = -n
    return (w / n, x / n, y / n, z / n)


def rotation_into(w: float, x: float, y: float, z: float, R: np.ndarray) -> None:
    """R(q), body -> NED, Fossen (2021) eq. 2.72, written into the 3x3 array R."""
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


def rotation_from_quat(q, out: np.ndarray | None = None) -> np.ndarray:
    """R(q), body -> NED, Fossen (2021) eq. 2.72 (written into `out` when given)."""
    w, x, y, z = q
    r = np.empty((3, 3)) if out is None else out
    # The compiled twin: nine numpy item writes from Python cost ~3x one numba call.
    rotation_into_fast(float(w), float(x), float(y), float(z), r)
    return r


def euler_from_quat(q) -> tuple[float, float, float]:
    """(roll, pitch, yaw) [rad] of q, zyx convention (Fossen (2021) eq. 2.83); pitch clipped at +-pi/2."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - x * z))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_from_euler(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """The quaternion of zyx Euler angles [rad] (Fossen (2021) eq. 2.85 inverse)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def wrap_pi(angle: float) -> float:
    """angle wrapped to [-pi, pi) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


# ----- compiled twins (numba, cache=True): the definitions above, for the kernels and the hot paths -----------
quat_multiply_fast = njit(cache=True)(quat_multiply)
quat_from_rotvec_fast = njit(cache=True)(quat_from_rotvec)
quat_normalize_fast = njit(cache=True)(quat_normalize)
rotation_into_fast = njit(cache=True)(rotation_into)
wrap_pi_fast = njit(cache=True)(wrap_pi)
