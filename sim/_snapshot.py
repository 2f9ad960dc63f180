"""Compiled truth snapshot: the plant state of sim/_rk4.py written out as the truth vector of sim/truth.py.

One call fills [t, eta, q, nu, nu_dot, current, seafloor, thrust, current_a] (layout in sim/truth.py)
without allocating, so the plant can afford a snapshot at every step the sensors fall due; on every
step it also integrates the IMU's true angular rate and specific force (the IMU delivers their mean
at its own, lower rate), so on steps where no sensor falls due only the battery and the schedule
check run in Python (Plant.advance).
The maths is the one of sim/kinematics.py (euler_from_quat) and sim/kinetics.py (floor_reaction), written
out in scalars; tests/test_plant_physics.py holds the two equal (test_truth_snapshot_equals_the_readable_model,
test_compiled_floor_contact_equals_the_readable_one).
"""
from __future__ import annotations

import math

from compiled import njit

from sim import _rk4
from sim.truth import CURRENT, ETA, NU, NU_DOT, QUAT, SEAFLOOR, THRUST, T


@njit(cache=True)
def body_accel(x, u, vc, p, work, xdot) -> None:
    """xdot = the derivative of plant state x (sim/_rk4.derivative), with nu_dot (xdot[7:13]) as the
    vehicle feels it: on the sea floor its reaction removes the push into it, so a vehicle resting
    there reads no acceleration."""
    _rk4.derivative(x, u, vc, p, xdot, work)
    if x[2] >= p[_rk4.P_ZMAX]:
        # k = R^T e_z, the NED down axis in body axes: the third row of R(q) (Fossen (2021) eq. 2.72)
        qw, qx, qy, qz = x[3], x[4], x[5], x[6]
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        u_, v_, w_, pr, qr, rr = x[7], x[8], x[9], x[10], x[11], x[12]
        a0 = xdot[7] + (qr * w_ - rr * v_)      # body acceleration nu_dot_1 + omega x nu_1
        a1 = xdot[8] + (rr * u_ - pr * w_)
        a2 = xdot[9] + (pr * v_ - qr * u_)
        a_down = r20 * a0 + r21 * a1 + r22 * a2
        if a_down > 0.0:
            xdot[7] -= a_down * r20
            xdot[8] -= a_down * r21
            xdot[9] -= a_down * r22


@njit(cache=True)
def fill(x, u, vc, p, t, seafloor, work, xdot, out) -> None:
    """out = truth vector of plant state x with held commands u and NED current vc at time t [s].

    work: the plant's rk4 scratch (sim/_rk4.work_size); xdot: scratch of len(x).
    u must be finite (the plant only holds commands that rk4_step accepted).
    """
    n = int(p[_rk4.P_N])
    out[T] = t
    for i in range(3):
        out[ETA + i] = x[i]
        out[CURRENT + i] = vc[i]
    qw, qx, qy, qz = x[3], x[4], x[5], x[6]
    for i in range(4):
        out[QUAT + i] = x[3 + i]
    # zyx Euler angles read off R(q), Fossen (2021) eq. 2.72; exact through theta = +-90 deg
    # (sim/kinematics.py euler_from_quat: there only phi -+ psi is defined, phi = 0 is returned)
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    r10 = 2.0 * (qx * qy + qw * qz)
    r20 = 2.0 * (qx * qz - qw * qy)
    r21 = 2.0 * (qy * qz + qw * qx)
    r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    c_theta = math.hypot(r00, r10)
    out[ETA + 4] = math.atan2(-r20, c_theta)
    if c_theta < 1e-7:
        out[ETA + 3] = 0.0
        out[ETA + 5] = math.atan2(-2.0 * (qx * qy - qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz))
    else:
        out[ETA + 3] = math.atan2(r21, r22)
        out[ETA + 5] = math.atan2(r10, r00)
    # nu and nu_dot = M^-1 (...) from the kernel's own derivative, the floor's reaction removed
    body_accel(x, u, vc, p, work, xdot)
    for i in range(6):
        out[NU + i] = x[7 + i]
        out[NU_DOT + i] = xdot[7 + i]
    out[SEAFLOOR] = seafloor
    for k in range(n):
        out[THRUST + k] = x[13 + k]
    _rk4.thruster_currents(x, p, out[THRUST + n:THRUST + 2 * n])


@njit(cache=True)
def integrate_imu(x, xdot, g, dt, sums) -> None:
    """sums += [omega dt (3), f dt (3), dt]: the IMU's delta-angle and delta-velocity over one step,
    sampled at the step's end (rectangle rule, as a MEMS IMU sampling at the plant rate whose driver
    accumulates, ArduPilot AP_InertialSensor). xdot: body_accel's output at state x; g [m/s^2].
    Specific force f = v_dot + omega x v - R^T [0, 0, g] in body FRD (sim/sensors/imu.py)."""
    qw, qx, qy, qz = x[3], x[4], x[5], x[6]
    u_, v_, w_, pr, qr, rr = x[7], x[8], x[9], x[10], x[11], x[12]
    # R^T [0, 0, g] = g times the third row of R(q), Fossen (2021) eq. 2.72
    gx, gy, gz = 2.0 * g * (qx * qz - qw * qy), 2.0 * g * (qy * qz + qw * qx), g * (1.0 - 2.0 * (qx * qx + qy * qy))
    sums[0] += pr * dt
    sums[1] += qr * dt
    sums[2] += rr * dt
    sums[3] += (xdot[7] + qr * w_ - rr * v_ - gx) * dt
    sums[4] += (xdot[8] + rr * u_ - pr * w_ - gy) * dt
    sums[5] += (xdot[9] + pr * v_ - qr * u_ - gz) * dt
    sums[6] += dt


@njit(cache=True)
def step_sense(x, u, vc, p, dt, work, xdot, u_held, g, imu_sums, snapshot, t_next, seafloor, out) -> float:
    """One plant step with sensors, in one compiled call: rk4_step (sim/_rk4.py), the IMU's
    integration over the step (integrate_imu into imu_sums, g [m/s^2]) and, when snapshot is true,
    the truth vector at t_next into out (fill; only valid when the water current does not change
    between steps, so the snapshot sees the current the step used). u_held receives u.
    Returns the thrusters' total current [A], or -1.0 (x untouched) on bad dt or u."""
    total = _rk4.rk4_step(x, u, vc, p, dt, work)
    if total < 0.0:
        return total
    for i in range(u.shape[0]):
        u_held[i] = u[i]
    if snapshot:
        fill(x, u, vc, p, t_next, seafloor, work, xdot, out)     # leaves body_accel's xdot
    else:
        body_accel(x, u, vc, p, work, xdot)
    integrate_imu(x, xdot, g, dt, imu_sums)
    return total



@njit(cache=True)
def step_sense_many(x, u, vc, p, dt, n_steps, t0, work, xdot, u_held, g, imu_sums, snap_all, snap_last, seafloor,
                    tvs, totals) -> float:
    """n_steps plant steps of dt [s] from time t0 [s] with u held, in one compiled call: step_sense
    n_steps times. Step i (time t0 + (i+1) dt, added up step by step as the plant's clock does) leaves
    its thruster current [A] in totals[i] and, when snap_all (or snap_last and it is the last step),
    its truth vector in tvs[i]. Only for a steady water current (step_sense). The IMU's sums run over
    all the steps: the caller ends the call where the IMU falls due.
    Returns the first step's current, or -1.0 (x untouched) on bad dt or u: they are the same for
    every step, so the first step catches a bad one."""
    first = -1.0
    t = t0
    for i in range(n_steps):
        t = t + dt
        snap = snap_all or (snap_last and i == n_steps - 1)
        total = step_sense(x, u, vc, p, dt, work, xdot, u_held, g, imu_sums, snap, t, seafloor, tvs[i])
        if total < 0.0:
            return total
        if i == 0:
            first = total
        totals[i] = total
    return first


@njit(cache=True)
def step_felt(x, u, vc, p, dt, work, xdot, u_held, g, seafloor, out) -> float:
    """One plant step (rk4_step) and what an external autopilot's own sensor models read at its end
    (ArduPilot's JSON SITL interface, sim/ardupilot_json.py), into out (17 values):
    gyro [rad/s, body FRD] (3), specific force [m/s^2, body FRD] (3, integrate_imu's formula), position
    [m, NED] (3), velocity [m/s, NED] (3, R(q) times the body velocity), quaternion [w, x, y, z] body to NED
    (4) and the range to the sea floor along the body's down axis [m] (nan without a floor or when the
    vehicle is tilted past 60 deg). u_held receives u.
    Returns the thrusters' total current [A]; -1.0 (x untouched) on bad dt or u; -2.0 when a value of
    out is not finite (the state blew up)."""
    total = _rk4.rk4_step(x, u, vc, p, dt, work)
    if total < 0.0:
        return total
    for i in range(u.shape[0]):
        u_held[i] = u[i]
    body_accel(x, u, vc, p, work, xdot)
    qw, qx, qy, qz = x[3], x[4], x[5], x[6]
    u_, v_, w_, pr, qr, rr = x[7], x[8], x[9], x[10], x[11], x[12]
    # R(q), Fossen (2021) eq. 2.72
    r00, r01, r02 = 1.0 - 2.0 * (qy * qy + qz * qz), 2.0 * (qx * qy - qw * qz), 2.0 * (qx * qz + qw * qy)
    r10, r11, r12 = 2.0 * (qx * qy + qw * qz), 1.0 - 2.0 * (qx * qx + qz * qz), 2.0 * (qy * qz - qw * qx)
    r20, r21, r22 = 2.0 * (qx * qz - qw * qy), 2.0 * (qy * qz + qw * qx), 1.0 - 2.0 * (qx * qx + qy * qy)
    out[0], out[1], out[2] = pr, qr, rr
    out[3] = xdot[7] + qr * w_ - rr * v_ - g * r20
    out[4] = xdot[8] + rr * u_ - pr * w_ - g * r21
    out[5] = xdot[9] + pr * v_ - qr * u_ - g * r22
    out[6], out[7], out[8] = x[0], x[1], x[2]
    out[9] = r00 * u_ + r01 * v_ + r02 * w_
    out[10] = r10 * u_ + r11 * v_ + r12 * w_
    out[11] = r20 * u_ + r21 * v_ + r22 * w_
    out[12], out[13], out[14], out[15] = qw, qx, qy, qz
    # the body z axis is (r02, r12, r22) in NED: the range along it to a level floor
    out[16] = (seafloor - x[2]) / r22 if r22 > 0.5 else math.nan
    for i in range(16):
        if not math.isfinite(out[i]):
            return -2.0
    return total
