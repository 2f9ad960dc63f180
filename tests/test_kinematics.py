"""Kinematics and restoring forces: S, J1, J2, quaternions, paper eq. 10-11."""
import numpy as np
import pytest

from sim import load_vehicle
from sim.kinematics import (J, Rzyx, S, Tzyx, euler_from_quat, quat_derivative, quat_from_euler,
                            quat_multiply, rotation_from_quat)
from sim.kinetics import C_A, C_RB, g_restoring, g_special

RNG = np.random.default_rng(20240601)


def test_S_is_the_cross_product_and_skew():
    for _ in range(50):
        a, b = RNG.normal(size=3), RNG.normal(size=3)
        np.testing.assert_allclose(S(a) @ b, np.cross(a, b), atol=1e-14)
        np.testing.assert_array_equal(S(a), -S(a).T)


def test_J1_is_a_rotation():
    for phi, theta, psi in RNG.uniform(-np.pi, np.pi, size=(50, 3)):
        R = Rzyx(phi, theta, psi)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)


def test_J1_composes_the_three_elementary_rotations():
    phi, theta, psi = 0.3, -0.4, 2.0
    Rx = np.array([[1, 0, 0], [0, np.cos(phi), -np.sin(phi)], [0, np.sin(phi), np.cos(phi)]])
    Ry = np.array([[np.cos(theta), 0, np.sin(theta)], [0, 1, 0], [-np.sin(theta), 0, np.cos(theta)]])
    Rz = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    np.testing.assert_allclose(Rzyx(phi, theta, psi), Rz @ Ry @ Rx, atol=1e-14)


def test_J2_maps_body_rates_to_euler_rates():
    # the Euler rates J2 gives must reproduce R_dot = R S(omega) (finite difference of J1)
    eta2, omega, h = np.array([0.2, 0.5, -1.0]), np.array([0.3, -0.2, 0.4]), 1e-6
    eta2_dot = Tzyx(*eta2[:2]) @ omega
    R_dot = (Rzyx(*(eta2 + h * eta2_dot)) - Rzyx(*(eta2 - h * eta2_dot))) / (2 * h)
    np.testing.assert_allclose(R_dot, Rzyx(*eta2) @ S(omega), atol=1e-8)
    np.testing.assert_allclose(J(np.r_[0, 0, 0, eta2])[3:, 3:], Tzyx(*eta2[:2]))
    with pytest.raises(ValueError, match="singular"):
        Tzyx(0.1, np.pi / 2)


def test_quaternion_round_trip_and_rotation():
    for phi, psi in RNG.uniform(-np.pi, np.pi, size=(30, 2)):
        theta = RNG.uniform(-1.5, 1.5)
        q = quat_from_euler(phi, theta, psi)
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-14)
        np.testing.assert_allclose(rotation_from_quat(q), Rzyx(phi, theta, psi), atol=1e-14)
        np.testing.assert_allclose(euler_from_quat(q), [phi, theta, psi], atol=1e-10)


def test_quaternion_product_composes_rotations_and_derivative_matches():
    a = quat_from_euler(0.1, 0.2, 0.3)
    b = quat_from_euler(-0.5, 0.4, 1.2)
    np.testing.assert_allclose(rotation_from_quat(quat_multiply(a, b)),
                               rotation_from_quat(a) @ rotation_from_quat(b), atol=1e-14)
    omega = np.array([0.2, -0.1, 0.3])
    R_dot = rotation_from_quat(a) @ S(omega)
    h = 1e-6
    fd = (rotation_from_quat(a + h * quat_derivative(a, omega)) -
          rotation_from_quat(a - h * quat_derivative(a, omega))) / (2 * h)
    np.testing.assert_allclose(fd, R_dot, atol=1e-8)


def test_euler_at_ninety_degrees_pitch_is_finite_and_consistent():
    q = quat_from_euler(0.3, np.pi / 2, -0.2)
    e = euler_from_quat(q)
    assert np.all(np.isfinite(e)) and e[1] == pytest.approx(np.pi / 2, abs=1e-7)
    np.testing.assert_allclose(Rzyx(*e), rotation_from_quat(q), atol=1e-7)


def test_paper_eq_11_special_case_of_eq_10():
    W, zG, zB = 131.6, 0.02, -0.01
    for phi, theta, psi in RNG.uniform(-1.2, 1.2, size=(30, 3)):
        g = g_restoring(W, W, [0, 0, zG], [0, 0, zB], Rzyx(phi, theta, psi))
        np.testing.assert_allclose(g, g_special(W, zG, zB, phi, theta), atol=1e-12)


def test_general_restoring_force_sinks_a_heavy_vehicle_and_rights_it():
    v = load_vehicle("bluerov2_heavy")
    g = g_restoring(v.W, v.B, v.r_G, v.r_B, np.eye(3))
    np.testing.assert_allclose(g, [0, 0, -(v.W - v.B), 0, 0, 0], atol=1e-12)   # tau - g pushes down
    g_roll = g_restoring(v.W, v.B, v.r_G, v.r_B, Rzyx(0.2, 0, 0))
    assert g_roll[3] > 0           # positive roll gives a positive g, i.e. a moment back towards upright


def test_coriolis_matrices_are_skew_symmetric():
    v = load_vehicle("bluerov2_heavy")
    for nu in RNG.normal(size=(10, 6)):
        for C in (C_RB(v.mass, [0.01, -0.02, 0.03], v.inertia_CO, nu), C_A(v.M_A, nu)):
            np.testing.assert_allclose(C, -C.T, atol=1e-12)
