"""Kinematics: skew matrix, zyx Euler transforms (paper eq. 12-13) and unit quaternions.

Quaternions are [w, x, y, z] and rotate body FRD vectors into NED: v_ned = R(q) v_body.
Angles in radians. These are the readable reference functions; the plant's fast kernel
(sim/_rk4.py) repeats the same formulas in scalar form and the tests compare the two.
"""
from __future__ import annotations

import math

import numpy as np


def S(a) -> np.ndarray:
    """Skew-symmetric matrix with S(a) b = a x b and S(a) = -S(a)^T (paper eq. 7 text)."""
    a0, a1, a2 = np.asarray(a, dtype=float)
    return np.array([[0.0, -a2, a1], [a2, 0.0, -a0], [-a1, a0, 0.0]])


def Rzyx(phi: float, theta: float, psi: float) -> np.ndarray:
    """J1(eta2): body-to-NED rotation for zyx Euler angles (paper eq. 13; Fossen 2021 eq. 2.18)."""
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    return np.array([
        [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
        [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
        [-sth, cth * sphi, cth * cphi],
    ])


def Tzyx(phi: float, theta: float) -> np.ndarray:
    """J2(eta2): body rates [p, q, r] to Euler-angle rates. Singular at theta = +-90 deg (paper eq. 13 text)."""
    cth = np.cos(theta)
    if abs(cth) < 1e-12:
        raise ValueError("Tzyx is singular at theta = +-90 deg; integrate a quaternion instead")
    cphi, sphi, sth = np.cos(phi), np.sin(phi), np.sin(theta)
    return np.array([
        [1.0, sphi * sth / cth, cphi * sth / cth],
        [0.0, cphi, -sphi],
        [0.0, sphi / cth, cphi / cth],
    ])


def J(eta) -> np.ndarray:
    """J(eta) = blockdiag(J1, J2), so eta_dot = J(eta) nu (paper eq. 12-13)."""
    eta = np.asarray(eta, dtype=float)
    out = np.zeros((6, 6))
    out[:3, :3] = Rzyx(eta[3], eta[4], eta[5])
    out[3:, 3:] = Tzyx(eta[3], eta[4])
    return out


def quat_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of zyx Euler angles (Fossen 2021 ch. 2, Euler angles to quaternion)."""
    cr, sr = np.cos(0.5 * phi), np.sin(0.5 * phi)
    cp, sp = np.cos(0.5 * theta), np.sin(0.5 * theta)
    cy, sy = np.cos(0.5 * psi), np.sin(0.5 * psi)
    return np.array([
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ])


def euler_from_quat(q) -> np.ndarray:
    """zyx Euler angles [phi, theta, psi] of a unit quaternion; theta in [-pi/2, pi/2].

    Read off R(q) (Fossen 2021 eq. 2.72): theta = atan2(-R20, sqrt(R00^2 + R10^2)) keeps full precision
    near +-90 deg. At the singularity itself (cos theta < 1e-7) only phi -+ psi is defined: phi = 0 and
    psi = atan2(-R01, R11) is returned, which reproduces R for both signs of theta.
    """
    w, x, y, z = (float(c) for c in q)       # scalar maths: called for every truth snapshot
    r00, r10, r20 = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)
    r21, r22 = 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)
    c_theta = math.hypot(r00, r10)
    theta = math.atan2(-r20, c_theta)
    if c_theta < 1e-7:
        return np.array([0.0, theta, math.atan2(-2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z))])
    return np.array([math.atan2(r21, r22), theta, math.atan2(r10, r00)])


def rotation_from_quat(q) -> np.ndarray:
    """R(q): body-to-NED rotation matrix of a unit quaternion [w, x, y, z] (Fossen 2021 eq. 2.72)."""
    w, x, y, z = np.asarray(q, dtype=float)
    return np.array([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
        [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
        [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
    ])


def quat_multiply(a, b) -> np.ndarray:
    """Hamilton product a (x) b of quaternions [w, x, y, z]."""
    aw, ax, ay, az = np.asarray(a, dtype=float)
    bw, bx, by, bz = np.asarray(b, dtype=float)
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def quat_derivative(q, omega) -> np.ndarray:
    """q_dot = 1/2 q (x) [0, omega] for body rates omega [rad/s] (Fossen 2021 ch. 2, unit quaternions)."""
    return 0.5 * quat_multiply(q, np.concatenate([[0.0], np.asarray(omega, dtype=float)]))
