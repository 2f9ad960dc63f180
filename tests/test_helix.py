"""The paper eq. 16 helix: consistent derivatives, right geometry, constant speed, sane at 100 m radius."""
import math

import numpy as np
import pytest

from autopilot.mission.helix import Helix


def fd_check(h, times, step=1e-3):
    """Central differences of position and velocity against the analytic velocity and acceleration."""
    worst_v = worst_a = 0.0
    for t in times:
        p_m, p_p = h.position(t - step), h.position(t + step)
        v_m, v_p = h.velocity(t - step), h.velocity(t + step)
        worst_v = max(worst_v, np.max(np.abs((p_p - p_m) / (2 * step) - h.velocity(t))))
        worst_a = max(worst_a, np.max(np.abs((v_p - v_m) / (2 * step) - h.acceleration(t))))
    return worst_v, worst_a


@pytest.mark.parametrize("clockwise", [True, False])
def test_derivatives_match_finite_differences(clockwise):
    h = Helix((3.0, -2.0, 5.0), radius=2.0, depth_change=3.0, turns=2.0, speed=0.5,
              clockwise=clockwise, start_angle=0.7)
    times = np.linspace(0.5, h.duration - 0.5, 37)
    worst_v, worst_a = fd_check(h, times)
    assert worst_v < 1e-6
    assert worst_a < 1e-6
    # and the acceleration is not trivially zero: centripetal R v_h^2 / R^2
    assert np.linalg.norm(h.acceleration(1.0)) == pytest.approx(h.curvature * 0.25, rel=1e-9)


def test_radius_depth_per_turn_and_constant_speed():
    h = Helix((10.0, 20.0, 4.0), radius=3.0, depth_change=-2.0, turns=4.0, speed=0.4, start_angle=1.0)
    ts = np.linspace(0.0, h.duration, 2001)
    P = np.array([h.position(t) for t in ts])
    V = np.array([h.velocity(t) for t in ts[1:-1]])
    r = np.hypot(P[:, 0] - 10.0, P[:, 1] - 20.0)
    assert np.allclose(r, 3.0, atol=1e-9)
    assert np.allclose(np.linalg.norm(V, axis=1), 0.4, atol=1e-12)
    # depth goes linearly with the angle turned: -0.5 m per turn, from 4 m to 2 m
    assert P[0, 2] == pytest.approx(4.0) and P[-1, 2] == pytest.approx(2.0)
    angle = np.unwrap(np.arctan2(P[:, 1] - 20.0, P[:, 0] - 10.0))
    assert angle[-1] - angle[0] == pytest.approx(4 * 2 * math.pi, rel=1e-9)      # clockwise: bearing grows
    per_turn = np.diff(P[:, 2]) / np.diff(angle) * 2 * math.pi
    assert np.allclose(per_turn, -0.5, atol=1e-6)
    # the start is where start_angle says: bearing 1 rad from the centre
    assert math.atan2(P[0, 1] - 20.0, P[0, 0] - 10.0) == pytest.approx(1.0)


def test_counter_clockwise_turns_the_other_way_and_heading_follows_velocity():
    h = Helix((0.0, 0.0, 0.0), radius=5.0, depth_change=0.0, turns=1.0, speed=1.0, clockwise=False)
    p0, p1 = h.position(0.0), h.position(1.0)
    assert math.atan2(p1[1], p1[0]) < math.atan2(p0[1], p0[0])                  # bearing decreases
    for s in (0.0, 3.0, 10.0, 25.0):
        _, v, _ = h.state_at(s, 1.0)
        assert math.atan2(v[1], v[0]) == pytest.approx(h.heading(s), abs=1e-12)
    assert np.allclose(h.end_ned, h.start_ned, atol=1e-9)                       # a circle closes


def test_rests_outside_its_time_span():
    h = Helix((0.0, 0.0, 1.0), radius=2.0, depth_change=1.0, turns=1.0, speed=0.5)
    assert np.allclose(h.position(-5.0), h.start_ned)
    assert np.allclose(h.position(h.duration + 5.0), h.end_ned)
    assert not np.any(h.velocity(h.duration + 1.0))


def test_paper_100m_helix_is_sane():
    h = Helix.paper_eq16(speed=0.5, turns=2.0, centre_ned=(0.0, 0.0, 2.0))
    # paper eq. 16: x = 100 cos t, y = 100 sin t, |dz/dt| = 2 with t the angle
    for angle in (0.0, 1.0, 2.5, 7.0):
        s = angle * h.rho
        p, _, _ = h.state_at(s, 0.0)
        assert p == pytest.approx([100 * math.cos(angle), 100 * math.sin(angle), 2.0 + 2.0 * angle], abs=1e-9)
    assert h.length == pytest.approx(2 * 2 * math.pi * math.hypot(100.0, 2.0))
    assert h.duration == pytest.approx(h.length / 0.5)                          # about 42 min for two turns
    ts = np.linspace(0.0, h.duration, 5001)
    V = np.array([h.velocity(t) for t in ts[1:-1]])
    A = np.array([h.acceleration(t) for t in ts[1:-1]])
    assert np.allclose(np.linalg.norm(V, axis=1), 0.5, atol=1e-12)
    # mostly horizontal, a little descent: 0.5 * 2 / sqrt(100^2 + 2^2) = 0.01 m/s down
    assert np.allclose(V[:, 2], 0.5 * 2.0 / math.hypot(100.0, 2.0), atol=1e-12)
    # centripetal 0.5^2 / 100 (a little less for the pitch), pointing at the axis
    assert np.allclose(np.linalg.norm(A, axis=1), 0.25 * 100.0 / (100.0**2 + 4.0), rtol=1e-9)
    P = np.array([h.position(t) for t in ts[1:-1]])
    inward = -(P[:, :2]) / np.linalg.norm(P[:, :2], axis=1)[:, None]
    assert np.allclose(np.sum(A[:, :2] * inward, axis=1), np.linalg.norm(A, axis=1), rtol=1e-9)
    worst_v, worst_a = fd_check(h, np.linspace(10.0, h.duration - 10.0, 11), step=0.5)
    assert worst_v < 1e-6 and worst_a < 1e-8


@pytest.mark.parametrize("kwargs", [dict(radius=0.0), dict(radius=-1.0), dict(turns=0.0), dict(speed=math.nan),
                                    dict(depth_change=math.inf), dict(centre_ned=(0, 0)),
                                    dict(centre_ned=(0, math.nan, 0))])
def test_bad_input_refused(kwargs):
    args = dict(centre_ned=(0.0, 0.0, 0.0), radius=1.0, depth_change=1.0, turns=1.0, speed=0.5)
    args.update(kwargs)
    with pytest.raises(ValueError):
        Helix(**args)
