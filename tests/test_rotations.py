"""autopilot/rotations.py: the readable definitions, and their compiled twins held equal to them."""
from __future__ import annotations

import math

import numpy as np
import pytest

from autopilot import rotations as r

RNG = np.random.default_rng(7)
QUATS = [tuple(q / np.linalg.norm(q)) for q in RNG.normal(size=(50, 4))] + [(1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)]
ROTVECS = [tuple(v) for v in RNG.normal(scale=1.5, size=(50, 3))] + [(0.0, 0.0, 0.0), (1e-12, -2e-12, 0.0)]


@pytest.mark.parametrize("q", QUATS[:10])
def test_rotation_matrix_is_orthonormal_and_rotates_as_the_product(q) -> None:
    R = r.rotation_from_quat(q)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and math.isclose(np.linalg.det(R), 1.0, abs_tol=1e-12)
    v = RNG.normal(size=3)
    # R(q) v = q (x) [0, v] (x) q*
    w = r.quat_multiply(r.quat_multiply(q, (0.0, *v)), (q[0], -q[1], -q[2], -q[3]))
    assert np.allclose(R @ v, w[1:], atol=1e-12)


def test_euler_round_trip_and_rotvec_small_angle() -> None:
    for roll, pitch, yaw in RNG.uniform(-1.4, 1.4, size=(20, 3)):
        assert np.allclose(r.euler_from_quat(r.quat_from_euler(roll, pitch, yaw)), (roll, pitch, yaw), atol=1e-12)
    assert r.quat_from_rotvec(0.0, 0.0, 0.0) == (1.0, 0.0, 0.0, 0.0)
    assert np.allclose(r.quat_from_rotvec(0.0, 0.0, math.pi / 2), r.quat_from_euler(0.0, 0.0, math.pi / 2))


@pytest.mark.parametrize("p, q", list(zip(QUATS, reversed(QUATS))))
def test_compiled_quat_multiply_is_the_reference(p, q) -> None:
    assert r.quat_multiply_fast(p, q) == r.quat_multiply(p, q)


@pytest.mark.parametrize("v", ROTVECS)
def test_compiled_quat_from_rotvec_is_the_reference(v) -> None:
    assert np.allclose(r.quat_from_rotvec_fast(*v), r.quat_from_rotvec(*v), rtol=0, atol=1e-15)


@pytest.mark.parametrize("q", QUATS)
def test_compiled_normalize_and_rotation_are_the_reference(q) -> None:
    scaled = tuple(-3.0 * c for c in q)
    assert np.allclose(r.quat_normalize_fast(scaled), r.quat_normalize(scaled), rtol=0, atol=1e-15)
    a, b = np.empty((3, 3)), np.empty((3, 3))
    r.rotation_into(*q, a)
    r.rotation_into_fast(*q, b)
    assert np.array_equal(a, b)


def test_normalize_refuses_a_zero_or_nan_quaternion_in_both() -> None:
    for bad in ((0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 0.0)):
        for f in (r.quat_normalize, r.quat_normalize_fast):
            with pytest.raises(ValueError, match="cannot normalise"):
                f(bad)


def test_compiled_wrap_pi_is_the_reference() -> None:
    for a in list(RNG.uniform(-50.0, 50.0, size=200)) + [math.pi, -math.pi, 0.0, 3 * math.pi]:
        assert r.wrap_pi_fast(a) == r.wrap_pi(a)
        assert -math.pi <= r.wrap_pi(a) < math.pi
