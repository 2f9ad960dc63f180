"""Thrust allocation: exact for feasible wrenches, direction kept under saturation, attitude first,
rank-deficient frames reported and handled; nominal frames consistent with the simulator's vehicle files."""
import math

import numpy as np
import pytest

from autopilot.control.allocation import Allocator
from autopilot.control.frames import PAPER_BETA, PAPER_DELTA, frame
from autopilot.params import Params


def allocator(config: int) -> Allocator:
    p = Params()
    p.set("FRAME_CONFIG", config)
    return Allocator(p)


def produced(a: Allocator, u: np.ndarray) -> np.ndarray:
    """The wrench the nominal thrusters make from commands u (steady state)."""
    return a.B @ a.thrust_from_command(u)


def test_heavy_frame_matches_the_reference_singular_values():
    sv = np.linalg.svd(frame(2).B, compute_uv=False)
    assert np.allclose(sv, [2.00, 1.42, 1.42, 0.434, 0.378, 0.240], atol=0.005)


def test_any_feasible_wrench_is_reproduced_exactly():
    a = allocator(2)
    rng = np.random.default_rng(3)
    for _ in range(200):
        tau = rng.uniform(-1, 1, 6) * a.axis_limits * 0.15     # well inside the thrust box
        u = a.allocate(tau)
        assert np.all(np.abs(u) <= 1.0)
        assert np.allclose(produced(a, u), tau, atol=1e-9)
        assert np.allclose(a.delivered, tau, atol=1e-9)
        assert a.scale == (1.0, 1.0)


def test_dead_band_is_compensated():
    a = allocator(2)
    u = a.allocate(np.array([0.5, 0, 0, 0, 0, 0]))           # a tiny surge force
    active = np.abs(u) > 0
    assert np.all(np.abs(u[active]) > 28 / 400)             # commands jump over the dead band
    assert produced(a, u)[0] == pytest.approx(0.5)


def test_saturated_translation_keeps_its_direction_and_yields_to_attitude():
    a = allocator(2)
    tau = np.array([400.0, 150.0, -100.0, 3.0, -2.0, 5.0])   # far beyond what the thrusters give in x, y
    u = a.allocate(tau)
    assert np.max(np.abs(u)) == pytest.approx(1.0)           # at the limit, not beyond
    got = produced(a, u)
    assert np.allclose(got[3:], tau[3:], atol=1e-9)          # attitude delivered in full
    s = got[:3] / tau[:3]
    assert np.allclose(s, s[0]) and 0.0 < s[0] < 1.0         # translation scaled, direction kept
    assert a.scale[0] == pytest.approx(s[0]) and a.scale[1] == 1.0
    assert np.allclose(a.delivered, got)


def test_attitude_alone_too_large_is_scaled_and_translation_dropped():
    a = allocator(2)
    tau = np.array([20.0, 0.0, 0.0, 200.0, 0.0, 100.0])
    u = a.allocate(tau)
    got = produced(a, u)
    assert np.allclose(got[:3], 0.0, atol=1e-9)
    s = got[3:] / np.where(tau[3:] == 0, 1, tau[3:])
    assert s[0] == pytest.approx(s[2]) and 0.0 < s[0] < 1.0 and got[4] == pytest.approx(0.0, abs=1e-9)


def test_axis_limits_are_what_allocate_delivers():
    a = allocator(2)
    for k in range(6):
        for sign in (1.0, -1.0):
            tau = np.zeros(6)
            tau[k] = sign * 10 * a.axis_limits[k]
            a.allocate(tau)
            assert abs(a.delivered[k]) >= a.axis_limits[k] * (1 - 1e-9)
    # surge: four horizontals at 45 deg, equal shares, bound by the 39.9 N reverse thrust
    assert a.axis_limits[0] == pytest.approx(4 * 39.9 * math.cos(math.pi / 4))


def test_paper_frame_couples_sway_and_roll_by_delta_over_sin_beta():
    a = allocator(7)
    assert a.rank == 5
    assert a.coupled == (("y", "roll"),) and a.uncontrollable == ()
    k = PAPER_DELTA / math.sin(PAPER_BETA)
    assert a.coupling_factor("y", "roll") == pytest.approx(k)
    rng = np.random.default_rng(7)
    for _ in range(50):                                     # every achievable wrench obeys K = k Y
        f = rng.uniform(-39.9, 39.9, a.n)
        tau = a.B @ f
        assert tau[3] == pytest.approx(k * tau[1], abs=1e-9)
    # X, Z, M, N stay independent and exact
    tau = np.array([10.0, 0.0, -8.0, 0.0, 0.5, -0.4])
    assert np.allclose(produced(a, a.allocate(tau)), tau, atol=1e-9)


def test_paper_frame_gives_roll_priority_over_sway():
    a = allocator(7)
    a.allocate(np.array([0.0, 10.0, 0.0, 0.0, 0.0, 0.0]))   # pure sway is not achievable
    sway_alone = a.delivered.copy()
    assert sway_alone[3] == pytest.approx(0.3 * sway_alone[1])
    assert abs(sway_alone[1]) < 1.0                          # mostly refused: it would roll the vehicle
    a.allocate(np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0]))    # a roll moment is mostly delivered (with its sway)
    assert 0.85 < a.delivered[3] <= 1.0
    assert np.all(np.isfinite(a.allocate(np.array([1e4, -1e4, 1e4, -1e4, 1e4, -1e4]))))


def test_six_thruster_bluerov2_cannot_pitch():
    a = allocator(1)
    assert a.rank == 5 and a.uncontrollable == ("pitch",) and a.coupled == ()
    assert a.axis_limits[4] == 0.0 and np.all(a.axis_limits[[0, 1, 2, 3, 5]] > 5.0)
    tau = np.array([10.0, -5.0, 8.0, 1.0, 3.0, -2.0])
    got = produced(a, a.allocate(tau))
    assert got[4] == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(np.delete(got, 4), np.delete(tau, 4), atol=1e-9)


def test_nominal_frames_agree_with_the_simulator_vehicle_files():
    sim = pytest.importorskip("sim")
    for name, config in (("bluerov2_heavy", 2), ("paper_5thruster", 7)):
        assert np.allclose(sim.load_vehicle(name).configuration_matrix(), frame(config).B, atol=1e-12)
    true_b = sim.load_vehicle("bluerov2").configuration_matrix()
    nominal = frame(1).B
    assert np.allclose(true_b[[0, 1, 2, 5]], nominal[[0, 1, 2, 5]])     # only the horizontals' 8.5 cm drop
    assert np.allclose(true_b[4, :4], 0.085 * true_b[0, :4])            # differs: M = 0.085 X on the plant


def test_bad_input_is_refused():
    a = allocator(2)
    a.allocate(np.ones(6))
    before = a.delivered.copy()
    for bad in (np.array([np.nan, 0, 0, 0, 0, 0]), np.array([np.inf, 0, 0, 0, 0, 0]), np.zeros(5)):
        with pytest.raises(ValueError):
            a.allocate(bad)
    assert np.array_equal(a.delivered, before)
    with pytest.raises(ValueError, match="FRAME_CONFIG"):
        Allocator({"FRAME_CONFIG": 3})


@pytest.mark.parametrize("config", [1, 2, 7])
def test_the_constraints_are_scipys_left_null_space(config):
    """The left null space is taken from the allocator's own SVD of B (scipy stays out of the vehicle's
    start-up); it is scipy.linalg.null_space(B^T), row-reduced the same way."""
    import scipy.linalg
    from autopilot.control.allocation import _RANK_TOL, _tidy_rows
    a = allocator(config)
    reference = _tidy_rows(scipy.linalg.null_space(a.B.T, rcond=_RANK_TOL).T)
    assert a.constraints.shape == reference.shape == (6 - a.rank, 6)
    assert np.allclose(a.constraints, reference, atol=1e-12)
    assert np.allclose(a.constraints @ a.B, 0.0, atol=1e-12)
