"""Numeric kernels of the EKF (numba, cache=True): the nominal state's strapdown step, the error state's
transition F and noise Q, the gated measurement update with the injection of its error, and the conditioning
of P. ekf.py computes P's prediction (F P F^T + Q, filterpy's predict) between them. The update is filterpy's
ExtendedKalmanFilter.update (Joseph form) compiled, held equal to it by tests/test_ekf.py: as a dozen numpy
calls and scipy's inverse it cost ~35 us a fusion, 25 fusions a simulated second; compiled, ~5 us.

Frames and layout as in ekf.py: nominal nom = [p (NED, m), v (NED, m/s), unused (3), b_g (rad/s), b_a (m/s^2)],
quaternion [w, x, y, z] body FRD -> NED, R = R(q). The first call compiles (or loads the on-disk cache).
"""
from __future__ import annotations

import math

from compiled import njit
import numpy as np

from autopilot.rotations import quat_from_rotvec_fast, quat_multiply_fast, quat_normalize_fast, rotation_into_fast

GRAVITY = 9.80665   # [m/s^2], ArduPilot GRAVITY_MSS (as ekf.py)


@njit(cache=True)
def predict_nominal(nom, R, disp, F, Q, q_rate, qw, qx, qy, qz, dax, day, daz, dvx, dvy, dvz, dt):
    """One strapdown step over dt [s] from the accumulated body delta angle da [rad] and delta velocity
    dv [m/s] (coning/sculling corrected, in the body frame at the interval's start), in place:
    nom's p and v, the displacement disp integrated by predictions, F and Q's diagonal for this step, and
    R rotated to the new attitude. Returns the new unit quaternion (w >= 0).

    R on entry is the attitude at the start of the interval, which both the delta velocity and F use.
    """
    bgx, bgy, bgz, bax, bay, baz = nom[9], nom[10], nom[11], nom[12], nom[13], nom[14]
    dvx -= bax * dt
    dvy -= bay * dt
    dvz -= baz * dt
    # Delta velocity in NED (R at the start of the interval), gravity added: v' = v + R dv + g dt.
    fx = R[0, 0] * dvx + R[0, 1] * dvy + R[0, 2] * dvz
    fy = R[1, 0] * dvx + R[1, 1] * dvy + R[1, 2] * dvz
    fz = R[2, 0] * dvx + R[2, 1] * dvy + R[2, 2] * dvz
    vx, vy, vz = nom[3], nom[4], nom[5]
    nvx, nvy, nvz = vx + fx, vy + fy, vz + fz + GRAVITY * dt
    h = 0.5 * dt                       # trapezoidal position
    ddx, ddy, ddz = h * (vx + nvx), h * (vy + nvy), h * (vz + nvz)
    nom[0] += ddx
    nom[1] += ddy
    nom[2] += ddz
    nom[3], nom[4], nom[5] = nvx, nvy, nvz
    disp[0] += ddx
    disp[1] += ddy
    disp[2] += ddz

    # Error-state transition, first order (Sola (2017) eq. 269 with global angular error):
    # dp' = dv, dv' = -S(R f) dtheta - R db_a, dtheta' = -R db_g.
    F[0, 3] = F[1, 4] = F[2, 5] = dt
    F[3, 7], F[3, 8], F[4, 6], F[4, 8], F[5, 6], F[5, 7] = fz, -fy, -fz, fx, fy, -fx   # -S(R f dt)
    for i in range(3):
        for j in range(3):
            F[3 + i, 12 + j] = -dt * R[i, j]
            F[6 + i, 9 + j] = -dt * R[i, j]
    for i in range(15):
        Q[i, i] = q_rate[i] * dt

    # q <- q (x) Exp(da - b_g dt): the increment is a body-frame rotation (Sola (2017) eq. 101).
    ew, ex, ey, ez = quat_from_rotvec_fast(dax - bgx * dt, day - bgy * dt, daz - bgz * dt)
    return _normalise_into(quat_multiply_fast((qw, qx, qy, qz), (ew, ex, ey, ez)), R)


@njit(cache=True)
def inject_error(nom, x, R, P, var_min, var_max, qw, qx, qy, qz):
    """Fold an update's error state x into the nominal state and reset x to zero, in place: p, v and the
    biases add; the attitude error dtheta (NED axes) rotates q <- Exp(dtheta) (x) q (Sola (2017) sec. 7,
    global angular error) and R follows. The variances are then bounded (the Joseph update keeps P
    symmetric). Returns the new unit quaternion (w >= 0)."""
    for i in range(nom.shape[0]):
        nom[i] += x[i]
        x[i] = 0.0
    ex, ey, ez = nom[6], nom[7], nom[8]
    nom[6] = nom[7] = nom[8] = 0.0
    ew, ex, ey, ez = quat_from_rotvec_fast(ex, ey, ez)
    q = _normalise_into(quat_multiply_fast((ew, ex, ey, ez), (qw, qx, qy, qz)), R)
    condition_P(P, var_min, var_max, False)
    return q


@njit(cache=True)
def gated_update(nom, P, R_nb, H, R, y, gate2, var_min, var_max, qw, qx, qy, qz):
    """Gate one measurement and, if it passes, apply the EKF update and inject its error, in place.

    H (m x 15) and R (m x m) are the measurement Jacobian and noise, y the innovation z - h(x) (m), gate2 the
    gate in sigmas squared. EKF3's test ratio on the summed innovation variances,
        ratio = y.y / (gate2 * trace(S)),  S = H P H^T + R,
    refuses the reading when above 1 or nan (nothing changes). Otherwise, as filterpy's ExtendedKalmanFilter.update
    (the test suite holds the two equal): K = P H^T S^-1, dx = K y and the Joseph form
        P <- (I - K H) P (I - K H)^T + K R K^T
    (Bar-Shalom et al. (2001) eq. 5.2.3-18; symmetric and positive for any gain), then dx is injected as
    inject_error does. Returns (ratio, qw, qx, qy, qz): the quaternion after the update, or the one given when
    refused.
    """
    n, m = P.shape[0], H.shape[0]
    PHt = np.zeros((n, m))
    for i in range(n):
        for k in range(m):
            s = 0.0
            for j in range(n):
                s += P[i, j] * H[k, j]
            PHt[i, k] = s
    S = np.zeros((m, m))
    trace = 0.0
    for a in range(m):
        for b in range(m):
            s = R[a, b]
            for j in range(n):
                s += H[a, j] * PHt[j, b]
            S[a, b] = s
        trace += S[a, a]
    yy = 0.0
    for a in range(m):
        yy += y[a] * y[a]
    ratio = yy / (gate2 * trace)
    if not ratio <= 1.0:        # nan (a corrupted P) is refused too
        return ratio, qw, qx, qy, qz
    # The products in loops, not numba's `@`: that calls BLAS through scipy.linalg.cython_blas, whose import was
    # 0.16 s of rov-vehicle's start (bench/startup_breakdown.py); at n = 15 the loops cost about the same.
    K = _matmul(PHt, _inverse(S), False)
    dx = np.zeros(n)
    for i in range(n):
        for a in range(m):
            dx[i] += K[i, a] * y[a]
    IKH = np.eye(n) - _matmul(K, H, False)
    P[:, :] = _matmul(_matmul(IKH, P, False), IKH, True) + _matmul(_matmul(K, R, False), K, True)
    qw, qx, qy, qz = inject_error(nom, dx, R_nb, P, var_min, var_max, qw, qx, qy, qz)
    return ratio, qw, qx, qy, qz


@njit(cache=True)
def _matmul(A, B, transpose_b):
    """A B, or A B^T when transpose_b (small dense matrices)."""
    n, k = A.shape
    m = B.shape[0] if transpose_b else B.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for r in range(k):
                s += A[i, r] * (B[j, r] if transpose_b else B[r, j])
            out[i, j] = s
    return out


@njit(cache=True)
def _inverse(S):
    """S^-1 of a small positive-definite S (an innovation covariance, m <= 3) by Gauss-Jordan elimination with
    partial pivoting."""
    m = S.shape[0]
    A = S.copy()
    inv = np.eye(m)
    for c in range(m):
        p = c
        for r in range(c + 1, m):
            if abs(A[r, c]) > abs(A[p, c]):
                p = r
        if p != c:
            for j in range(m):
                A[c, j], A[p, j] = A[p, j], A[c, j]
                inv[c, j], inv[p, j] = inv[p, j], inv[c, j]
        d = 1.0 / A[c, c]
        for j in range(m):
            A[c, j] *= d
            inv[c, j] *= d
        for r in range(m):
            if r != c:
                f = A[r, c]
                for j in range(m):
                    A[r, j] -= f * A[c, j]
                    inv[r, j] -= f * inv[c, j]
    return inv


@njit(cache=True)
def _normalise_into(q, R):
    """q / |q| with w >= 0, and R(q) written into R: rotations.quat_normalize then rotations.rotation_into."""
    w, x, y, z = quat_normalize_fast(q)
    rotation_into_fast(w, x, y, z, R)
    return w, x, y, z


@njit(cache=True)
def condition_P(P, var_min, var_max, symmetrise):
    """Keep P symmetric (the mean of P and P^T; the prediction's F P F^T drifts) and its variances inside
    [var_min, var_max[i]] (EKF3's ForceSymmetry and ConstrainVariances), in place."""
    n = P.shape[0]
    if symmetrise:
        for i in range(n):
            for j in range(i + 1, n):
                m = 0.5 * (P[i, j] + P[j, i])
                P[i, j] = m
                P[j, i] = m
    for i in range(n):
        d = P[i, i]
        if d < var_min:
            P[i, i] = var_min
        elif d > var_max[i]:
            P[i, i] = var_max[i]
