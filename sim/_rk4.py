"""Fast plant kernel: the model of sim/kinetics.py in scalar numba code on flat float64 arrays.

Same equations, same state layout x = [p_ned (3), q (4), nu (6), thrust (n)]; tests compare this
kernel against the readable reference. No allocation inside a step: the caller passes a work
array (see work_size). One kernel serves one Plant and the BatchPlant (a loop over vehicles).
cache=True keeps the compiled code on disk, so only the first run pays the compile.
"""
from __future__ import annotations

import math

import numpy as np
from compiled import njit

# Parameter vector layout (pack_params writes it).
P_MINV, P_MA, P_DLIN, P_DQ, P_IB = 0, 36, 72, 108, 114
P_MASS, P_W, P_B, P_RG, P_RB, P_H, P_ZMAX, P_N, P_TH = 123, 124, 125, 126, 129, 132, 133, 134, 135
TH_STRIDE = 11      # per thruster: T column (6), F_fwd, F_rev, dead band, time constant, I_max
NX_BASE = 13        # p (3) + q (4) + nu (6)


def pack_params(vehicle, z_max: float) -> np.ndarray:
    """Flat parameter vector of a VehicleModel; z_max: deepest allowed CO depth [m] (inf: no floor)."""
    n = len(vehicle.thrusters)
    p = np.zeros(P_TH + TH_STRIDE * n)
    p[P_MINV:P_MINV + 36] = np.linalg.inv(vehicle.M).ravel()
    p[P_MA:P_MA + 36] = np.asarray(vehicle.M_A).ravel()
    p[P_DLIN:P_DLIN + 36] = np.asarray(vehicle.D_lin).ravel()
    p[P_DQ:P_DQ + 6] = vehicle.D_quad
    p[P_IB:P_IB + 9] = vehicle.inertia_CO.ravel()
    p[P_MASS], p[P_W], p[P_B] = vehicle.mass, vehicle.W, vehicle.B
    p[P_RG:P_RG + 3], p[P_RB:P_RB + 3] = vehicle.r_G, vehicle.r_B
    p[P_H], p[P_ZMAX], p[P_N] = vehicle.hull_height, z_max, n
    T = vehicle.configuration_matrix()
    for i, t in enumerate(vehicle.thrusters):
        o = P_TH + TH_STRIDE * i
        p[o:o + 6] = T[:, i]
        p[o + 6:o + 11] = t.max_forward_n, t.max_reverse_n, t.deadband, t.time_constant_s, t.max_current_a
    return p


def work_size(n: int) -> int:
    """Length of the scratch array rk4_step needs for n thrusters."""
    return n + 5 * (NX_BASE + n) + 18


@njit(cache=True)
def _target_thrust(u, p, fc) -> bool:
    """Steady thrust per thruster for commands u (sim/thrusters.py: saturation, dead band, curve)."""
    n = int(p[P_N])
    for i in range(n):
        ui = u[i]
        if not math.isfinite(ui):
            return False
        ui = min(1.0, max(-1.0, ui))
        o = P_TH + TH_STRIDE * i
        db = p[o + 8]
        a = abs(ui)
        if a <= db:
            fc[i] = 0.0
        elif ui > 0.0:
            fc[i] = p[o + 6] * (a * a - db * db) / (1.0 - db * db)
        else:
            fc[i] = -p[o + 7] * (a * a - db * db) / (1.0 - db * db)
    return True


@njit(cache=True)
def _deriv(x, p, fc, vcx, vcy, vcz, out, s):
    """out = x_dot (sim/kinetics.py state_derivative); s: 18 floats of scratch."""
    n = int(p[P_N])
    qw, qx, qy, qz = x[3], x[4], x[5], x[6]
    # R(q), body to NED (Fossen 2021 eq. 2.72)
    R00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    R01 = 2.0 * (qx * qy - qz * qw)
    R02 = 2.0 * (qx * qz + qy * qw)
    R10 = 2.0 * (qx * qy + qz * qw)
    R11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    R12 = 2.0 * (qy * qz - qx * qw)
    R20 = 2.0 * (qx * qz - qy * qw)
    R21 = 2.0 * (qy * qz + qx * qw)
    R22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    u, v, w, pr, qr, rr = x[7], x[8], x[9], x[10], x[11], x[12]
    # p_dot = R nu1 (paper eq. 12); q_dot = 1/2 q (x) [0, omega]
    out[0] = R00 * u + R01 * v + R02 * w
    out[1] = R10 * u + R11 * v + R12 * w
    out[2] = R20 * u + R21 * v + R22 * w
    out[3] = 0.5 * (-qx * pr - qy * qr - qz * rr)
    out[4] = 0.5 * (qw * pr + qy * rr - qz * qr)
    out[5] = 0.5 * (qw * qr - qx * rr + qz * pr)
    out[6] = 0.5 * (qw * rr + qx * qr - qy * pr)
    # current in body axes nu_c1 = R^T v_c, and its body derivative -omega x nu_c1 (Fossen 2021 ch. 10)
    c0 = R00 * vcx + R10 * vcy + R20 * vcz
    c1 = R01 * vcx + R11 * vcy + R21 * vcz
    c2 = R02 * vcx + R12 * vcy + R22 * vcz
    dc0 = -(qr * c2 - rr * c1)
    dc1 = -(rr * c0 - pr * c2)
    dc2 = -(pr * c1 - qr * c0)
    nr = s[0:6]
    nr[0], nr[1], nr[2], nr[3], nr[4], nr[5] = u - c0, v - c1, w - c2, pr, qr, rr
    h = s[6:12]
    rhs = s[12:18]
    ma = p[P_MA:P_MA + 36]
    dl = p[P_DLIN:P_DLIN + 36]
    dq = p[P_DQ:P_DQ + 6]
    for i in range(6):
        hi = 0.0
        di = 0.0
        for j in range(6):
            hi += ma[6 * i + j] * nr[j]
            di += dl[6 * i + j] * nr[j]
        h[i] = hi
        # tau - D(nu_r) nu_r + M_A nu_c_dot (first three columns only: the current is irrotational)
        rhs[i] = -di - dq[i] * abs(nr[i]) * nr[i] + ma[6 * i] * dc0 + ma[6 * i + 1] * dc1 + ma[6 * i + 2] * dc2
    for k in range(n):
        o = P_TH + TH_STRIDE * k
        f = x[13 + k]
        for i in range(6):
            rhs[i] += p[o + i] * f
    # - C_A(nu_r) nu_r = [a x omega; a x nu_r1 + b x omega], a = h[0:3], b = h[3:6]
    a0, a1, a2, b0, b1, b2 = h[0], h[1], h[2], h[3], h[4], h[5]
    rhs[0] += a1 * rr - a2 * qr
    rhs[1] += a2 * pr - a0 * rr
    rhs[2] += a0 * qr - a1 * pr
    rhs[3] += a1 * nr[2] - a2 * nr[1] + b1 * rr - b2 * qr
    rhs[4] += a2 * nr[0] - a0 * nr[2] + b2 * pr - b0 * rr
    rhs[5] += a0 * nr[1] - a1 * nr[0] + b0 * qr - b1 * pr
    # - C_RB(nu) nu = -[m (omega x nu1 + omega x (omega x r_G)); m r_G x (omega x nu1) - (I_b omega) x omega]
    m = p[P_MASS]
    gx, gy, gz = p[P_RG], p[P_RG + 1], p[P_RG + 2]
    wv0 = qr * w - rr * v
    wv1 = rr * u - pr * w
    wv2 = pr * v - qr * u
    wg0 = qr * gz - rr * gy
    wg1 = rr * gx - pr * gz
    wg2 = pr * gy - qr * gx
    rhs[0] -= m * (wv0 + qr * wg2 - rr * wg1)
    rhs[1] -= m * (wv1 + rr * wg0 - pr * wg2)
    rhs[2] -= m * (wv2 + pr * wg1 - qr * wg0)
    ib = p[P_IB:P_IB + 9]
    l0 = ib[0] * pr + ib[1] * qr + ib[2] * rr
    l1 = ib[3] * pr + ib[4] * qr + ib[5] * rr
    l2 = ib[6] * pr + ib[7] * qr + ib[8] * rr
    rhs[3] -= m * (gy * wv2 - gz * wv1) - (l1 * rr - l2 * qr)
    rhs[4] -= m * (gz * wv0 - gx * wv2) - (l2 * pr - l0 * rr)
    rhs[5] -= m * (gx * wv1 - gy * wv0) - (l0 * qr - l1 * pr)
    # - g(eta): g = -[(W - B) k; r_G x W k - r_B x B k], k = R^T e_z (paper eq. 10, Fossen's sign)
    frac = min(1.0, max(0.0, x[2] / p[P_H] + 0.5))      # buoyancy fades out above the surface
    W = p[P_W]
    B = p[P_B] * frac
    bx, by, bz = p[P_RB], p[P_RB + 1], p[P_RB + 2]
    rhs[0] += (W - B) * R20
    rhs[1] += (W - B) * R21
    rhs[2] += (W - B) * R22
    rhs[3] += W * (gy * R22 - gz * R21) - B * (by * R22 - bz * R21)
    rhs[4] += W * (gz * R20 - gx * R22) - B * (bz * R20 - bx * R22)
    rhs[5] += W * (gx * R21 - gy * R20) - B * (bx * R21 - by * R20)
    # nu_dot = M^-1 rhs
    mi = p[P_MINV:P_MINV + 36]
    for i in range(6):
        acc = 0.0
        for j in range(6):
            acc += mi[6 * i + j] * rhs[j]
        out[7 + i] = acc
    # thruster lag f_dot = (f(u) - f) / T_f
    for k in range(n):
        out[13 + k] = (fc[k] - x[13 + k]) / p[P_TH + TH_STRIDE * k + 9]


@njit(cache=True)
def derivative(x, u, vc, p, out, work) -> bool:
    """out = x_dot at x for commands u and NED current vc; False (out untouched) for non-finite u."""
    n = int(p[P_N])
    fc = work[0:n]
    if not _target_thrust(u, p, fc):
        return False
    _deriv(x, p, fc, vc[0], vc[1], vc[2], out, work[work.shape[0] - 18:])
    return True


@njit(cache=True)
def thruster_currents(x, p, out) -> float:
    """Each thruster's current draw [A] into out, and their sum (sim/thrusters.py current_draw)."""
    n = int(p[P_N])
    total = 0.0
    for k in range(n):
        o = P_TH + TH_STRIDE * k
        f = x[13 + k]
        limit = p[o + 6] if f >= 0.0 else p[o + 7]
        out[k] = p[o + 10] * min(abs(f) / limit, 1.0) ** 1.5
        total += out[k]
    return total


@njit(cache=True)
def rk4_step(x, u, vc, p, dt, work) -> float:
    """Advance x in place by one classic RK4 step of dt [s] with u held; returns the total current [A].

    Returns -1.0 and leaves x unchanged when dt or u is not finite (or dt <= 0).
    After the step: q renormalised; the sea floor (CO depth <= p[P_ZMAX]) is enforced by
    projection, removing the velocity into the floor (an inelastic contact: sim/kinetics.py floor_velocity).
    """
    n = int(p[P_N])
    nx = NX_BASE + n
    if not (math.isfinite(dt) and dt > 0.0):
        return -1.0
    fc = work[0:n]
    if not _target_thrust(u, p, fc):
        return -1.0
    k1 = work[n:n + nx]
    k2 = work[n + nx:n + 2 * nx]
    k3 = work[n + 2 * nx:n + 3 * nx]
    k4 = work[n + 3 * nx:n + 4 * nx]
    xt = work[n + 4 * nx:n + 5 * nx]
    s = work[n + 5 * nx:n + 5 * nx + 18]
    vcx, vcy, vcz = vc[0], vc[1], vc[2]
    _deriv(x, p, fc, vcx, vcy, vcz, k1, s)
    for i in range(nx):
        xt[i] = x[i] + 0.5 * dt * k1[i]
    _deriv(xt, p, fc, vcx, vcy, vcz, k2, s)
    for i in range(nx):
        xt[i] = x[i] + 0.5 * dt * k2[i]
    _deriv(xt, p, fc, vcx, vcy, vcz, k3, s)
    for i in range(nx):
        xt[i] = x[i] + dt * k3[i]
    _deriv(xt, p, fc, vcx, vcy, vcz, k4, s)
    h6 = dt / 6.0
    for i in range(nx):
        x[i] += h6 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    qn = math.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    for i in range(3, 7):
        x[i] /= qn
    if x[2] > p[P_ZMAX]:
        x[2] = p[P_ZMAX]
        qw, qx, qy, qz = x[3], x[4], x[5], x[6]
        k0 = 2.0 * (qx * qz - qy * qw)          # k = R^T e_z, the NED down axis in body axes
        k1_ = 2.0 * (qy * qz + qx * qw)
        k2_ = 1.0 - 2.0 * (qx * qx + qy * qy)
        down = k0 * x[7] + k1_ * x[8] + k2_ * x[9]
        if down > 0.0:
            x[7] -= down * k0
            x[8] -= down * k1_
            x[9] -= down * k2_
    return thruster_currents(x, p, work[0:n])


@njit(cache=True)
def rk4_batch(X, U, VC, p, dt, work, current_out) -> None:
    """Step every row of X (N, nx) with commands U (N, n) and NED currents VC (N, 3); currents into current_out."""
    for i in range(X.shape[0]):
        current_out[i] = rk4_step(X[i], U[i], VC[i], p, dt, work)
