"""Kinetics (paper eq. 4-11; Fossen 2021 ch. 3-10) as plain, readable numpy functions.

This is the reference model: the fast kernel in sim/_rk4.py repeats it in scalar form and the tests
compare the two. Body FRD, origin CO, NED earth frame, SI units, radians.

Equation of motion with an irrotational current constant in NED (Fossen 2021 ch. 10, Property 10.1):
    M_RB nu_dot + C_RB(nu) nu + M_A nu_r_dot + C_A(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau
with nu_r = nu - nu_c, nu_c = [R^T v_c; 0], and, since v_c is constant in NED, nu_c_dot = [-omega x nu_c1; 0].
C_RB uses the linear-velocity-independent form, for which M_RB nu_dot + C_RB(nu) nu equals the same
expression in nu_r (Property 10.1); so the model is equally the paper's eq. 5 written in nu_r.

Full state x = [p_ned (3), q (4, [w, x, y, z] body to NED), nu (6), thrust (n, N)].
"""
from __future__ import annotations

import numpy as np

from sim.environment import submerged_fraction
from sim.kinematics import S, quat_derivative, rotation_from_quat
from sim.thrusters import ThrusterArrays, lag_derivative, steady_thrust


def M_RB(mass: float, r_G, I_b) -> np.ndarray:
    """Rigid-body mass matrix about CO (paper eq. 7): [[m I3, -m S(r_G)], [m S(r_G), I_b]]."""
    s = S(r_G)
    return np.block([[mass * np.eye(3), -mass * s], [mass * s, np.asarray(I_b, dtype=float)]])


def C_RB(mass: float, r_G, I_b, nu) -> np.ndarray:
    """Rigid-body Coriolis-centripetal matrix, linear-velocity-independent form (Fossen 2021 ch. 3):
    [[m S(nu2), -m S(nu2) S(r_G)], [m S(r_G) S(nu2), -S(I_b nu2)]]; skew-symmetric. Paper eq. 8 is this form."""
    w = np.asarray(nu, dtype=float)[3:]
    sw, sg = S(w), S(r_G)
    return np.block([[mass * sw, -mass * sw @ sg], [mass * sg @ sw, -S(np.asarray(I_b) @ w)]])


def C_A(M_A, nu_r) -> np.ndarray:
    """Added-mass Coriolis-centripetal matrix (Fossen 2021 ch. 6, Theorem 3.2 applied to M_A):
    [[0, -S(A11 nu1 + A12 nu2)], [-S(A11 nu1 + A12 nu2), -S(A21 nu1 + A22 nu2)]]; skew-symmetric."""
    M_A = np.asarray(M_A, dtype=float)
    h = M_A @ np.asarray(nu_r, dtype=float)
    sa, sb = S(h[:3]), S(h[3:])
    return np.block([[np.zeros((3, 3)), -sa], [-sa, -sb]])


def D(D_lin, D_quad, nu_r) -> np.ndarray:
    """Damping matrix D(nu_r) = D_lin + diag(D_quad |nu_r|) (paper eq. 9 plus quadratic drag, Fossen 2021 ch. 6)."""
    return np.asarray(D_lin, dtype=float) + np.diag(np.asarray(D_quad) * np.abs(nu_r))


def g_restoring(W: float, B: float, r_G, r_B, R) -> np.ndarray:
    """Restoring forces g(eta) (paper eq. 10 with Fossen's sign, so it sits on the left of eq. 5):
    g = -[f_G + f_B; r_G x f_G + r_B x f_B], f_G = R^T [0, 0, W], f_B = -R^T [0, 0, B]; R = J1(eta2)."""
    k = np.asarray(R, dtype=float)[2, :]          # R^T e_z: NED down expressed in body axes
    f_G, f_B = W * k, -B * k
    return -np.concatenate([f_G + f_B, np.cross(r_G, f_G) + np.cross(r_B, f_B)])


def g_special(W: float, z_G: float, z_B: float, phi: float, theta: float) -> np.ndarray:
    """Paper eq. 11: g for W = B and x_G = x_B = y_G = y_B = 0."""
    return np.array([0.0, 0.0, 0.0, (z_G - z_B) * W * np.cos(theta) * np.sin(phi),
                     (z_G - z_B) * W * np.sin(theta), 0.0])


def nu_dot(vehicle, R, nu, current_ned, tau, buoyancy: float | None = None) -> np.ndarray:
    """Body acceleration [m/s^2, rad/s^2] from the equation of motion in the module docstring.

    R: body-to-NED rotation; nu: body velocity; current_ned: water velocity [m/s, NED]; tau: wrench [N, N m];
    buoyancy [N]: the (surface-reduced) buoyancy, vehicle.B when None.
    """
    nu = np.asarray(nu, dtype=float)
    B = vehicle.B if buoyancy is None else buoyancy
    nu_c1 = R.T @ np.asarray(current_ned, dtype=float)
    nu_r = nu - np.concatenate([nu_c1, np.zeros(3)])
    nu_c_dot = np.concatenate([-np.cross(nu[3:], nu_c1), np.zeros(3)])
    I_b = vehicle.inertia_CO
    rhs = (np.asarray(tau, dtype=float)
           - C_RB(vehicle.mass, vehicle.r_G, I_b, nu) @ nu
           - C_A(vehicle.M_A, nu_r) @ nu_r
           - D(vehicle.D_lin, vehicle.D_quad, nu_r) @ nu_r
           - g_restoring(vehicle.W, B, vehicle.r_G, vehicle.r_B, R)
           + vehicle.M_A @ nu_c_dot)
    return np.linalg.solve(vehicle.M, rhs)


def state_derivative(vehicle, x, u, current_ned) -> np.ndarray:
    """x_dot for the full state x = [p, q, nu, thrust] with commands u held constant (reference model)."""
    x = np.asarray(x, dtype=float)
    n = len(vehicle.thrusters)
    q, nu, thrust = x[3:7], x[7:13], x[13:13 + n]
    R = rotation_from_quat(q)
    arrays = ThrusterArrays.of(vehicle.thrusters)
    tau = vehicle.configuration_matrix() @ thrust               # tau = T f (paper eq. 15 generalised)
    B = vehicle.B * submerged_fraction(x[2], vehicle.hull_height)
    return np.concatenate([
        R @ nu[:3],                                              # p_dot = J1 nu1 (paper eq. 12)
        quat_derivative(q, nu[3:]),                              # q_dot = 1/2 q (x) [0, omega]
        nu_dot(vehicle, R, nu, current_ned, tau, B),
        lag_derivative(arrays, thrust, steady_thrust(arrays, u)),
    ])


# ----- the sea floor: an inelastic contact (sim/_rk4.rk4_step and sim/_snapshot.body_accel compile these) -----
def floor_velocity(R, nu) -> np.ndarray:
    """nu after touching the floor: the body velocity's component into it removed (an inelastic contact).

    R: body-to-NED rotation; k = R^T e_z, the NED down axis in body axes (the third row of R, Fossen (2021)
    eq. 2.72); only motion down (nu_1 . k > 0) is removed, so the vehicle can always lift off.
    """
    nu = np.array(nu, dtype=float)
    k = np.asarray(R, dtype=float)[2]
    down = k @ nu[:3]
    if down > 0.0:
        nu[:3] -= down * k
    return nu


def floor_reaction(R, nu, nu_dot_free) -> np.ndarray:
    """nu_dot as the vehicle feels it resting on the floor: the floor's reaction removes the acceleration into it.

    The body-frame acceleration of the CO is nu_dot_1 + omega x nu_1; its component along k = R^T e_z (down),
    when positive, is what the floor pushes back, so a resting vehicle reads no acceleration.
    """
    nu, out = np.asarray(nu, dtype=float), np.array(nu_dot_free, dtype=float)
    k = np.asarray(R, dtype=float)[2]
    a_down = k @ (out[:3] + np.cross(nu[3:], nu[:3]))
    if a_down > 0.0:
        out[:3] -= a_down * k
    return out
