"""The six-DOF control law of controller.py as one numba kernel: estimate + set-point arrays -> tau (6).

controller.py explains the law (errors rotated into body axes, the two structures, feed-forward, restoring
compensation, manual axes, anti-windup); this file is its only implementation: there is no second,
plain-Python copy to compare it with. Its reference is the closed forms the tests check it against,
tests/test_controller.py: body-axis errors (test_position_error_is_formed_in_ned_and_rotated_into_the_body),
the short-way yaw wrap, restoring compensation against Fossen eq. 4.6, feed-forward against M a + D_lin v +
D_quad v|v|, manual axes against the frame's capability, anti-windup, bumpless transfer, refusal of bad input,
and test_the_controllers_loops_are_the_pid_class (each loop is M_kk times a lone pid.PID, to 1e-12); the
closed-loop steps there check the whole law on the plant. The PID loops are pid.py's kernels on rows of the
controller's arrays.
It runs once per control tick (50 Hz) and is compiled once (explicit signature, cache=True); its arguments
are the controller's cached configuration `cfg` (CFG_* indices), the frame rows `frame6` (F_* rows), the
selected structure's PID gains and states (6 x N_GAINS, 6 x N_STATE) and the per-DOF bookkeeping arrays.
Units: SI, radians; frames NED and body FRD.
"""
from __future__ import annotations

import math

from compiled import njit

from autopilot.control.pid import pid_reset, pid_saturated, pid_step, pid_step_from
from autopilot.rotations import wrap_pi_fast

# cfg: structure and switches, nominal W - B, BG and W, speed limits, outer-loop gains and rate limits.
(CFG_CASCADE, CFG_RESTORE, CFG_FF_DAMP, CFG_NET_WEIGHT, CFG_BG, CFG_W, CFG_VXY_MAX, CFG_VZ_MAX,
 CFG_KP_POS, _, _, CFG_KP_ANG, _, _, CFG_RATE_MAX, _, _) = range(17)
N_CFG = 17
# frame6 rows: nominal inertia M_kk incl. added mass, linear and quadratic damping, the allocator's capability
# along each DOF, and 1 where the frame cannot actuate the DOF.
F_M, F_D_LIN, F_D_QUAD, F_LIMITS, F_FREE = range(5)
# What control_law() reports besides tau.
OK, BAD_SHAPE, NOT_FINITE = 0, 1, 2

# The signature in numba.types' names, as a string: importing this module does not import numba (compiled/).
_IN = "Array(float64, 1, 'A', readonly=True)"     # read-only views and frozen defaults are accepted
_VEC = "Array(float64, 1, 'C')"
_MAT = "Array(float64, 2, 'C')"
_MAT_IN = "Array(float64, 2, 'C', readonly=True)"
_BOOLS = "Array(boolean, 1, 'C')"
_SIGNATURE = "Tuple((UniTuple(float64, 6), int64))(" + ", ".join((
    "float64",                                      # dt
    _IN, _IN, _IN, _IN, _IN,                        # quaternion, euler, position_ned, velocity_ned, omega_body
    _IN, _IN, _IN, _IN, _IN, _IN, "boolean",        # set-point: position, velocity, accel, attitude, rates,
                                                    # manual, and whether manual holds any axis
    _IN, _MAT_IN, _MAT_IN, _MAT,                    # cfg, frame6, PID gains, PID states
    _BOOLS, _VEC, _VEC, _VEC,                       # active, target, error, ff (written)
    _IN, _IN, "boolean")) + ")"                     # last tau, allocator's delivered wrench, learn from it


_wrap_pi = wrap_pi_fast     # the autopilot's one angle wrap (autopilot/rotations.py), compiled


@njit(cache=True)
def _limit(v, lim):
    # max(-lim, min(lim, v)) with Python's semantics.
    v = v if v < lim else lim
    return v if v > -lim else -lim


@njit(cache=True)
def _to_body(r, a, b, c):
    """R^T v for R = r (row-major 9-tuple, body -> NED)."""
    return (r[0] * a + r[3] * b + r[6] * c, r[1] * a + r[4] * b + r[7] * c, r[2] * a + r[5] * b + r[8] * c)


@njit(_SIGNATURE, cache=True)
def control_law(dt, q, eul, p_ned, v_ned, omega, pos, vel, acc, att, rates, manual, has_manual,
                cfg, frame6, G, S, active, target, error, ffs, last_tau, delivered, learn):
    """One tick; returns (tau as a 6-tuple [N, N m], status). See the module docstring.

    status: OK, BAD_SHAPE (an input array has the wrong length; nothing was changed) or NOT_FINITE.
    """
    # Numba does not bounds-check: refuse wrong lengths before any state is touched.
    if (q.shape[0] != 4 or eul.shape[0] != 3 or p_ned.shape[0] != 3 or v_ned.shape[0] != 3
            or omega.shape[0] != 3 or pos.shape[0] != 3 or vel.shape[0] != 3 or acc.shape[0] != 3
            or att.shape[0] != 3 or rates.shape[0] != 3 or manual.shape[0] != 6):
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0), BAD_SHAPE
    M, D_lin, D_quad, limits, free = frame6[F_M], frame6[F_D_LIN], frame6[F_D_QUAD], frame6[F_LIMITS], frame6[F_FREE]
    cascade, ff_damp = cfg[CFG_CASCADE] != 0.0, cfg[CFG_FF_DAMP] != 0.0
    # Back-calculation: the fraction of each DOF's last tau that the allocator delivered (pid.py).
    if learn:
        for k in range(6):
            t = last_tau[k]
            if active[k] and abs(t) > 1e-9:
                fraction = delivered[k] / t
                if fraction < 1.0 - 1e-9:
                    pid_saturated(G[k], S[k], fraction)
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    # R(q) body -> NED, Fossen 2021 eq. 2.72.
    r = (1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy),
         2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx),
         2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy))
    phi, theta = eul[0], eul[1]
    tau = [0.0] * 6

    # --- translation: NED errors rotated into the body frame, body-frame loops ---
    e_n, v_ref, a_ref, v_meas, v_cmd = [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3
    held_any = False
    for j in range(3):
        if pos[j] == pos[j]:
            e_n[j] = pos[j] - p_ned[j]
            target[j] = pos[j]
        elif vel[j] == vel[j]:
            target[j] = vel[j]
        else:
            target[j] = math.nan
            continue
        held_any = True
        v_ref[j] = vel[j] if vel[j] == vel[j] else 0.0
        a_ref[j] = acc[j] if acc[j] == acc[j] else 0.0
        v_meas[j] = v_ned[j]
        v_cmd[j] = cfg[CFG_KP_POS + j] * e_n[j] + v_ref[j]
    zero = (0.0, 0.0, 0.0)
    e_b = a_b = v_ref_b = v_cmd_b = v_meas_b = rate_b = g_b = zero
    if held_any:
        e_b = _to_body(r, e_n[0], e_n[1], e_n[2])
        # A plain hold has no feed-forward: zero vectors need no rotating (the common case).
        if a_ref[0] != 0.0 or a_ref[1] != 0.0 or a_ref[2] != 0.0:
            a_b = _to_body(r, a_ref[0], a_ref[1], a_ref[2])
        if v_ref[0] != 0.0 or v_ref[1] != 0.0 or v_ref[2] != 0.0:
            v_ref_b = _to_body(r, v_ref[0], v_ref[1], v_ref[2])
        if cascade:
            vxy_max = cfg[CFG_VXY_MAX]
            h = math.hypot(v_cmd[0], v_cmd[1])
            if h > vxy_max:
                v_cmd[0] *= vxy_max / h
                v_cmd[1] *= vxy_max / h
            v_cmd[2] = _limit(v_cmd[2], cfg[CFG_VZ_MAX])
            v_cmd_b = _to_body(r, v_cmd[0], v_cmd[1], v_cmd[2])
            v_meas_b = _to_body(r, v_meas[0], v_meas[1], v_meas[2])
        else:
            rate_b = _to_body(r, v_meas[0] - v_ref[0], v_meas[1] - v_ref[1], v_meas[2] - v_ref[2])
        if cfg[CFG_RESTORE] != 0.0:
            # First three rows of g(eta) with the nominal W - B (Fossen 2021 eq. 4.6) [N].
            wb = cfg[CFG_NET_WEIGHT]
            g_b = (wb * math.sin(theta), -wb * math.cos(theta) * math.sin(phi),
                   -wb * math.cos(theta) * math.cos(phi))
    for k in range(3):
        if not held_any or free[k] != 0.0:
            active[k] = False
            error[k] = 0.0
            continue
        if not active[k]:          # a DOF becomes held: its PID starts from rest, D filter primed
            pid_reset(G[k], S[k], 0.0, 0.0, 0.0, 0.0, 0.0, False)
            active[k] = True
        error[k] = e_b[k]
        if cascade:
            a = pid_step_from(G[k], S[k], v_cmd_b[k], v_meas_b[k], dt, a_b[k])
        else:
            a = pid_step(G[k], S[k], e_b[k], rate_b[k], dt, a_b[k])
        ff = g_b[k]
        if ff_damp:
            vr = v_ref_b[k]
            ff += D_lin[k] * vr + D_quad[k] * abs(vr) * vr
        ffs[k] = ff + M[k] * a_b[k]
        tau[k] = M[k] * a + ff

    # --- rotation: Euler errors mapped to body axes, body-rate loops ---
    e_eu, w_ref, held = [0.0] * 3, [0.0] * 3, [False] * 3
    for j in range(3):
        if att[j] == att[j]:
            e_eu[j] = _wrap_pi(att[j] - eul[j])
            target[3 + j] = att[j]
        elif rates[j] == rates[j]:
            target[3 + j] = rates[j]
        else:
            target[3 + j] = math.nan
            continue
        held[j] = True
        w_ref[j] = rates[j] if rates[j] == rates[j] else 0.0
    sphi, cphi, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
    # T(phi, theta)^-1, Fossen 2021 eq. 2.41: Euler-rate-like errors -> body axes.
    e_rot = (e_eu[0] - sth * e_eu[2], cphi * e_eu[1] + cth * sphi * e_eu[2],
             -sphi * e_eu[1] + cth * cphi * e_eu[2])
    g_rot = zero
    if cfg[CFG_RESTORE] != 0.0:
        # Last three rows of g(eta) for r_G = 0, r_B = (0, 0, -BG): BG B (c th s phi, s th, 0) [N m].
        bgb = cfg[CFG_BG] * (cfg[CFG_W] - cfg[CFG_NET_WEIGHT])
        g_rot = (bgb * cth * sphi, bgb * sth, 0.0)
    for j in range(3):
        k = 3 + j
        if not held[j] or free[k] != 0.0:
            active[k] = False
            error[k] = 0.0
            continue
        if not active[k]:
            pid_reset(G[k], S[k], 0.0, 0.0, omega[j], 0.0, 0.0, False)
            active[k] = True
        error[k] = e_rot[j]
        if cascade:
            w_cmd = _limit(cfg[CFG_KP_ANG + j] * e_rot[j] + w_ref[j], cfg[CFG_RATE_MAX + j])
            a = pid_step_from(G[k], S[k], w_cmd, omega[j], dt, 0.0)
        else:
            a = pid_step(G[k], S[k], e_rot[j], omega[j] - w_ref[j], dt, 0.0)
        ff = g_rot[j]
        if ff_damp:
            wr = w_ref[j]
            ff += D_lin[k] * wr + D_quad[k] * abs(wr) * wr
        ffs[k] = ff
        tau[k] = M[k] * a + ff

    # --- manual axes: the pilot's share of the frame's capability ---
    if has_manual:
        for k in range(6):
            m = manual[k]
            if m == m:
                tau[k] += m * limits[k]
    total = 0.0
    for k in range(6):
        total += tau[k]
    return (tau[0], tau[1], tau[2], tau[3], tau[4], tau[5]), (OK if math.isfinite(total) else NOT_FINITE)
