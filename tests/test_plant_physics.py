"""The plant's physics: each test computes what the model predicts and checks the simulation shows it."""
import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sim import CurrentVariation, Plant, load_vehicle
from sim import _rk4
from sim.environment import WaterCurrent, submerged_fraction
from sim.kinematics import Rzyx, euler_from_quat, quat_from_euler, rotation_from_quat
from sim import _snapshot
from sim.kinetics import floor_reaction, floor_velocity, state_derivative
from sim.thrusters import ThrusterArrays, command_for_thrust, current_draw, steady_thrust

DT = 0.005
HEAVY = load_vehicle("bluerov2_heavy")


def neutral(v=HEAVY, **changes):
    """The vehicle made neutrally buoyant (W = B), other changes on top."""
    return dataclasses.replace(v, volume=v.mass / v.rho, **changes)


def run(plant, u, seconds, record=None):
    u = np.asarray(u, dtype=float)
    out = []
    for _ in range(int(round(seconds / DT))):
        plant.step(DT, u)
        if record is not None:
            out.append(record(plant))
    return np.array(out)


def zero_crossings(t, y):
    i = np.nonzero(np.sign(y[1:]) != np.sign(y[:-1]))[0]
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


# ----- the fast kernel is the reference model ----------------------------------------------------
@pytest.mark.parametrize("name", ["bluerov2_heavy", "bluerov2", "paper_5thruster"])
def test_kernel_derivative_equals_reference_model(name):
    rng = np.random.default_rng(7)
    base = load_vehicle(name)
    # off-centre CG and CB, products of inertia and a full added-mass matrix exercise every term
    A = np.diag(base.added_mass.diagonal()) + 0.3 * np.ones((6, 6)) * 0.1
    v = dataclasses.replace(base, r_G=[0.01, -0.005, 0.02], r_B=[-0.003, 0.004, -0.01], added_mass=A,
                            inertia=[[0.26, 0.01, -0.02], [0.01, 0.23, 0.015], [-0.02, 0.015, 0.37]])
    n = len(v.thrusters)
    p = _rk4.pack_params(v, math.inf)
    work, out = np.zeros(_rk4.work_size(n)), np.zeros(13 + n)
    for z in (5.0, 0.05, -0.3):                      # deep, half out of the water, above the surface
        x = np.concatenate([[1.0, -2.0, z], quat_from_euler(*rng.uniform(-1, 1, 3)), rng.normal(0, 0.5, 6),
                            rng.uniform(-30, 30, n)])
        u, vc = rng.uniform(-1, 1, n), rng.normal(0, 0.3, 3)
        assert _rk4.derivative(x, u, vc, p, out, work)
        np.testing.assert_allclose(out, state_derivative(v, x, u, vc), rtol=1e-12, atol=1e-12)


def test_truth_snapshot_equals_the_readable_model():
    """The compiled snapshot (sim/_snapshot.py) against sim/kinematics.py and sim/kinetics.py: Euler
    angles through the 90 deg pitch singularity, nu_dot, thrust, current draw and the water current."""
    rng = np.random.default_rng(3)
    arrays = ThrusterArrays.of(HEAVY.thrusters)
    for euler in ([0.3, -0.4, 2.9], [0.0, math.pi / 2, 0.7], [0.2, -math.pi / 2, -1.0], [-3.0, 1.2, -3.1]):
        plant = Plant(HEAVY, current=rng.normal(0, 0.3, 3), sensors=False)
        plant.reset(eta=[1.0, -2.0, 7.0, *euler], nu=rng.normal(0, 0.3, 6))
        at_reset = plant.truth()                     # exactly on the singularity for +-90 deg
        np.testing.assert_allclose(Rzyx(*at_reset.eta[3:]), rotation_from_quat(plant.quaternion), atol=1e-9)
        np.testing.assert_array_equal(at_reset.eta[3:], euler_from_quat(plant.quaternion))
        u = rng.uniform(-1, 1, 8)
        run(plant, u, 0.05)
        truth, x = plant.truth(), plant.state_vector
        assert truth.t == pytest.approx(0.05)
        np.testing.assert_allclose(truth.eta[:3], x[:3], rtol=0, atol=0)
        np.testing.assert_allclose(truth.eta[3:], euler_from_quat(x[3:7]), atol=1e-12)
        np.testing.assert_allclose(Rzyx(*truth.eta[3:]), rotation_from_quat(x[3:7]), atol=1e-9)
        np.testing.assert_array_equal(truth.quaternion, x[3:7])
        np.testing.assert_array_equal(truth.nu, x[7:13])
        np.testing.assert_allclose(truth.nu_dot, state_derivative(HEAVY, x, u, plant.current_ned)[7:13],
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(truth.thrust_n, x[13:])
        np.testing.assert_allclose(truth.current_a, current_draw(arrays, x[13:]), rtol=1e-12)
        np.testing.assert_array_equal(truth.current_ned, plant.current_ned)
        assert math.isnan(truth.seafloor_depth)
        np.testing.assert_array_equal(plant.eta, truth.eta)
        np.testing.assert_array_equal(plant.nu_dot(), truth.nu_dot)
    first, second = plant.truth(), plant.truth()
    first.eta[0] = 99.0                              # snapshots do not share memory
    assert second.eta[0] != 99.0 and plant.eta[0] != 99.0


# ----- energy, restoring, top speed, current -------------------------------------------------------
def test_kinetic_energy_never_increases_without_thrust_current_or_restoring():
    v = neutral(r_B=HEAVY.r_G)                       # W = B and r_G = r_B: g(eta) = 0
    plant = Plant(v, sensors=False)
    plant.reset(eta=[0, 0, 10, 0.3, -0.2, 1.0], nu=[0.8, -0.5, 0.4, 1.5, -1.0, 2.0])
    M = v.M
    energy = run(plant, np.zeros(8), 20.0, lambda p: 0.5 * p.nu @ M @ p.nu)
    assert np.all(np.diff(energy) <= 1e-12 * energy[:-1])
    assert energy[-1] < 0.01 * energy[0]             # and damping really removes it


@pytest.mark.parametrize("axis,inertia_index", [(3, 0), (4, 1)])
def test_roll_and_pitch_oscillate_at_the_restoring_frequency_and_decay(axis, inertia_index):
    v = HEAVY
    k = v.r_G[2] * v.W - v.r_B[2] * v.B              # restoring stiffness [N m / rad] from paper eq. 10
    inertia = v.inertia[inertia_index, inertia_index] + v.added_mass[axis, axis]
    omega_n = math.sqrt(k / inertia)
    assert omega_n == pytest.approx({3: 1.72, 4: 1.91}[axis], abs=0.015)     # the reference's figures
    zeta_term = v.D_lin[axis, axis] / (2.0 * inertia)
    omega_d = math.sqrt(omega_n ** 2 - zeta_term ** 2)                       # small-amplitude damped frequency
    eta0 = np.zeros(6)
    eta0[2], eta0[axis] = 10.0, math.radians(10.0)
    plant = Plant(v, sensors=False)
    plant.reset(eta=eta0)
    angle = run(plant, np.zeros(8), 12.0, lambda p: p.eta[axis])
    t = DT * np.arange(1, len(angle) + 1)
    crossings = zero_crossings(t, angle)
    assert len(crossings) >= 3
    half_periods = np.diff(crossings)
    # late half-periods (small amplitude, where quadratic damping no longer matters) give omega_d
    assert math.pi / half_periods[-1] == pytest.approx(omega_d, rel=0.02)
    peaks = [np.max(np.abs(angle[(t > a) & (t < b)])) for a, b in zip(crossings[:-1], crossings[1:])]
    assert np.all(np.diff(peaks) < 0) and peaks[0] < math.radians(10.0)


def test_full_forward_settles_at_the_speed_where_thrust_equals_drag():
    v = HEAVY
    T = v.configuration_matrix()
    arrays = ThrusterArrays.of(v.thrusters)
    vertical = ThrusterArrays.of(v.thrusters[4:])
    u = np.zeros(8)
    u[:4] = [1, 1, -1, -1]                           # the four vectored horizontals, all pushing forward
    tau_h = T @ steady_thrust(arrays, u)
    X = tau_h[0]
    d1, d2 = v.D_lin[0, 0], v.D_quad[0]
    u_top = (-d1 + math.sqrt(d1 ** 2 + 4 * d2 * X)) / (2 * d2)   # X = d1 u + d2 u^2
    assert 0.85 < u_top < 0.95
    # Open loop the Heavy cannot hold its attitude at speed: the horizontals sit 8.5 cm below CO (a
    # nose-up moment) and the Munk moment (Z_wdot - X_udot) u w outweighs the 1 cm BG. So the verticals
    # hold roll and pitch level (PD on the true attitude) and carry W - B; surge stays open loop.
    plant = Plant(v, sensors=False)
    plant.reset(eta=[0, 0, 10, 0, 0, 0])
    for _ in range(int(20.0 / DT)):
        e, nu = plant.eta, plant.nu
        want = [-(v.W - v.B), -tau_h[3] - 20 * e[3] - 5 * nu[3], -tau_h[4] - 20 * e[4] - 5 * nu[4]]
        f_v = np.linalg.lstsq(T[2:5, 4:], want, rcond=None)[0]
        u[4:] = command_for_thrust(vertical, np.clip(f_v, -39.9, 51.4))
        plant.step(DT, u)
    nu = plant.nu
    assert nu[0] == pytest.approx(u_top, rel=1e-3)
    np.testing.assert_allclose(nu[1:], 0.0, atol=2e-3)
    np.testing.assert_allclose(plant.eta[3:5], 0.0, atol=2e-3)


def test_constant_current_carries_a_neutral_vehicle_at_its_velocity():
    current = np.array([0.3, -0.2, 0.05])
    v = neutral()
    plant = Plant(v, current=current, sensors=False)
    plant.reset(eta=[0, 0, 20, 0, 0, 0.7])
    seconds = 40.0
    run(plant, np.zeros(8), seconds)
    v_ned = rotation_from_quat(plant.quaternion) @ plant.nu[:3]
    # sway has only quadratic damping, so its relative velocity dies like (m + Y_vdot) / (Y_v|v| t)
    slowest = (v.mass + v.added_mass[1, 1]) / (v.D_quad[1] * seconds)
    np.testing.assert_allclose(v_ned, current, atol=1.2 * slowest)
    np.testing.assert_allclose(plant.nu[3:], 0.0, atol=0.02)   # the small residual flow's Munk moments


def test_current_with_rotation_is_handled_in_body_axes():
    """A vehicle spinning in a current still drifts with it: nu_c's body derivative is accounted for."""
    current = np.array([0.4, 0.0, 0.0])
    v = neutral()
    plant = Plant(v, current=current, sensors=False)
    plant.reset(eta=[0, 0, 20, 0, 0, 0], nu=[0.4, 0, 0, 0, 0, 0])
    u = np.zeros(8)
    u[:4] = [-0.5, 0.5, 0.5, -0.5]                   # pure yaw moment from the vectored horizontals
    drift = run(plant, u, 20.0, lambda p: rotation_from_quat(p.quaternion) @ p.nu[:3])
    assert abs(plant.nu[5]) > 0.5                    # it really spins
    np.testing.assert_allclose(drift[-400:].mean(axis=0)[:2], current[:2], atol=0.02)


# ----- integration accuracy and the singularity ----------------------------------------------------
def _reference_trajectory(v, x0, segments, current):
    """solve_ivp (DOP853, tight tolerance) of the same model, command held per segment."""
    p = _rk4.pack_params(v, math.inf)
    work, out = np.zeros(_rk4.work_size(len(v.thrusters))), np.zeros(len(x0))
    x = x0.copy()
    for u, seconds in segments:
        def f(_t, y, u=u):
            _rk4.derivative(y, u, current, p, out, work)
            return out.copy()
        sol = solve_ivp(f, (0.0, seconds), x, method="DOP853", rtol=1e-12, atol=1e-13)
        assert sol.success
        x = sol.y[:, -1]
        x[3:7] /= np.linalg.norm(x[3:7])
    return x


def test_rk4_matches_solve_ivp_over_a_30s_manoeuvre():
    v = HEAVY
    rng = np.random.default_rng(3)
    segments = [(rng.uniform(-0.9, 0.9, 8), 5.0) for _ in range(6)]
    current = np.array([0.2, -0.1, 0.0])
    plant = Plant(v, current=current, sensors=False)
    plant.reset(eta=[0, 0, 30, 0.1, -0.1, 0.5])
    x0 = plant.state_vector
    for u, seconds in segments:
        run(plant, u, seconds)
    x_ref = _reference_trajectory(v, x0, segments, current)
    x = plant.state_vector
    for part in (slice(0, 3), slice(3, 7), slice(7, 13), slice(13, 21)):
        rel = np.linalg.norm(x[part] - x_ref[part]) / np.linalg.norm(x_ref[part])
        assert rel < 1e-6, (part, rel)
    assert np.linalg.norm(x_ref[0:3] - x0[0:3]) > 1.0     # the manoeuvre went somewhere


def test_pitch_through_ninety_degrees_stays_finite_and_correct():
    v = HEAVY
    u = np.zeros(8)
    u[4:] = [1, 1, -1, -1]                           # front verticals up, rear down: a strong nose-up moment
    plant = Plant(v, sensors=False)
    plant.reset(eta=[0, 0, 30, 0, math.radians(60), 0])
    x0 = plant.state_vector

    def rec(p):
        e = p.eta
        assert np.all(np.isfinite(e)) and np.all(np.isfinite(p.nu))
        np.testing.assert_allclose(Rzyx(*e[3:]), rotation_from_quat(p.quaternion), atol=1e-9)
        return e[4]
    pitch = run(plant, u, 3.0, rec)
    assert pitch.max() > math.radians(89.5)          # it went over the top...
    assert pitch[-1] < pitch.max()                   # ...and came down the other side
    x_ref = _reference_trajectory(v, x0, [(u, 3.0)], np.zeros(3))
    np.testing.assert_allclose(rotation_from_quat(plant.quaternion), rotation_from_quat(x_ref[3:7]), atol=1e-6)
    np.testing.assert_allclose(plant.nu, x_ref[7:13], atol=1e-6)


# ----- surface and sea floor -----------------------------------------------------------------------
def test_positively_buoyant_vehicle_floats_at_the_surface():
    v = dataclasses.replace(HEAVY, volume=1.05 * HEAVY.mass / HEAVY.rho)   # 5 % positively buoyant
    z_float = (v.W / v.B - 0.5) * v.hull_height        # where buoyancy * fraction = W
    assert submerged_fraction(z_float, v.hull_height) * v.B == pytest.approx(v.W)
    plant = Plant(v, sensors=False)
    plant.reset(eta=[0, 0, 3, 0, 0, 0])
    depth = run(plant, np.zeros(8), 60.0, lambda p: p.eta[2])
    assert depth.min() > -v.hull_height / 2            # never leaves the water entirely
    assert plant.eta[2] == pytest.approx(z_float, abs=1e-3)
    assert abs(plant.nu[2]) < 1e-3


def test_sea_floor_cannot_be_passed_and_holds_the_vehicle():
    floor = 8.0
    plant = Plant(HEAVY, seafloor_depth=floor)
    plant.reset(eta=[0, 0, 6, 0, 0, 0])
    u = np.zeros(8)
    u[4:] = -1.0                                     # all verticals push down
    limit = floor - HEAVY.hull_height / 2
    depth = run(plant, u, 10.0, lambda p: p.eta[2])
    assert depth.max() <= limit + 1e-12 and depth[-1] == pytest.approx(limit)
    truth = plant.truth()
    assert truth.seafloor_depth == floor
    assert abs(truth.nu[2]) < 1e-9 and abs(truth.nu_dot[2]) < 1e-6      # resting: no motion into the floor
    run(plant, np.zeros(8), 1.0)
    run(plant, np.r_[np.zeros(4), np.ones(4)], 2.0)                       # and it can lift off again
    assert plant.eta[2] < limit - 0.1
    with pytest.raises(ValueError, match="sea floor"):
        plant.reset(eta=[0, 0, floor, 0, 0, 0])


def test_compiled_floor_contact_equals_the_readable_one():
    """sim/_rk4.rk4_step's projection and sim/_snapshot.body_accel's reaction against sim/kinetics.py's
    floor_velocity and floor_reaction, on tilted, spinning states driven into the floor and away from it."""
    rng = np.random.default_rng(11)
    n = len(HEAVY.thrusters)
    work, xdot = np.zeros(_rk4.work_size(n)), np.zeros(13 + n)
    moved = pressed = 0
    for _ in range(40):
        z_max = 7.0
        x = np.concatenate([[1.0, -2.0, z_max], quat_from_euler(*rng.uniform(-0.6, 0.6, 3)),
                            rng.normal(0, 0.5, 6), rng.uniform(-30, 30, n)])
        x[9] = abs(x[9]) + 0.2 if rng.random() < 0.7 else -abs(x[9]) - 0.2      # mostly heading down
        u, vc = rng.uniform(-1, 1, n), rng.normal(0, 0.3, 3)
        p_floor, p_free = _rk4.pack_params(HEAVY, z_max), _rk4.pack_params(HEAVY, math.inf)
        # the acceleration a vehicle on the floor feels
        _snapshot.body_accel(x, u, vc, p_floor, work, xdot)
        free = state_derivative(HEAVY, x, u, vc)[7:13]
        R = rotation_from_quat(x[3:7])
        expected = floor_reaction(R, x[7:13], free)
        np.testing.assert_allclose(xdot[7:13], expected, rtol=1e-12, atol=1e-12)
        pressed += not np.allclose(expected, free)
        # one step into the floor: the free step, clipped to the floor and projected
        on, off = x.copy(), x.copy()
        _rk4.rk4_step(on, u, vc, p_floor, DT, work)
        _rk4.rk4_step(off, u, vc, p_free, DT, work)
        if off[2] > z_max:
            moved += 1
            off[2] = z_max
            off[7:13] = floor_velocity(rotation_from_quat(off[3:7]), off[7:13])
        np.testing.assert_allclose(on, off, rtol=1e-12, atol=1e-12)
    assert moved > 10 and pressed > 10                  # both branches of both contacts were exercised


# ----- thrusters -----------------------------------------------------------------------------------
def test_thruster_curve_dead_band_lag_and_current():
    arrays = ThrusterArrays.of(HEAVY.thrusters[:1])
    assert steady_thrust(arrays, [1.0])[0] == pytest.approx(51.4)
    assert steady_thrust(arrays, [-1.0])[0] == pytest.approx(-39.9)
    assert steady_thrust(arrays, [1.7])[0] == pytest.approx(51.4)                   # saturation
    for pwm in (1473, 1500, 1527):
        assert steady_thrust(arrays, [(pwm - 1500) / 400])[0] == 0.0                # dead band 1472..1528 us
    assert steady_thrust(arrays, [(1540 - 1500) / 400])[0] > 0.0
    assert current_draw(arrays, [51.4])[0] == pytest.approx(24.3)
    assert current_draw(arrays, [-39.9])[0] == pytest.approx(24.3)
    assert current_draw(arrays, [51.4 / 4])[0] == pytest.approx(24.3 / 8)           # |T|^1.5 law
    f = np.array([-30.0, -5.0, 3.0, 40.0])
    arrays4 = ThrusterArrays.of(HEAVY.thrusters[:4])
    np.testing.assert_allclose(steady_thrust(arrays4, command_for_thrust(arrays4, f)), f, rtol=1e-12)
    # lag: 63 % of a step after one time constant (20 ms)
    plant = Plant(HEAVY, sensors=False)
    plant.reset(eta=[0, 0, 10, 0, 0, 0])
    run(plant, np.r_[1.0, np.zeros(7)], 0.02)
    assert plant.thrust_n[0] / 51.4 == pytest.approx(1 - math.exp(-1), abs=1e-4)
    assert plant.truth().current_a[0] == pytest.approx(24.3 * (1 - math.exp(-1)) ** 1.5, rel=1e-3)


# ----- API contracts: bad input, seeds, sensors ------------------------------------------------------
def test_bad_input_is_refused_and_changes_nothing():
    plant = Plant(HEAVY, sensors=False)
    plant.reset(eta=[0, 0, 5, 0.1, 0, 0])
    run(plant, np.full(8, 0.3), 0.1)
    before, t = plant.state_vector, plant.t
    for dt, u in ((DT, [np.nan] + [0.0] * 7), (DT, [0.0] * 7), (0.0, [0.0] * 8), (math.inf, [0.0] * 8)):
        with pytest.raises(ValueError):
            plant.step(dt, u)
    with pytest.raises(ValueError):
        plant.reset(eta=[0, 0, math.nan, 0, 0, 0])
    with pytest.raises(ValueError):
        plant.reset(nu=[0] * 5)
    np.testing.assert_array_equal(plant.state_vector, before)
    assert plant.t == t
    with pytest.raises(ValueError):
        Plant(HEAVY, current=(0.1, math.nan, 0), sensors=False)
    with pytest.raises(ValueError):
        Plant(HEAVY, current_variation=(-1.0, 10.0), sensors=False)


def test_gauss_markov_current_has_the_configured_statistics():
    var = CurrentVariation(std_ms=0.1, time_constant_s=5.0)
    wc = WaterCurrent((0.3, 0.0, 0.0), var, np.random.default_rng(11))
    dt, n = 0.5, 40000
    samples = np.empty((n, 3))
    for i in range(n):
        wc.step(dt)
        samples[i] = wc.velocity_ned
    np.testing.assert_allclose(samples.mean(axis=0), [0.3, 0, 0], atol=0.01)
    np.testing.assert_allclose(samples.std(axis=0), 0.1, rtol=0.1)
    dev = samples[:, 0] - 0.3
    lag = int(5.0 / dt)
    rho = np.corrcoef(dev[:-lag], dev[lag:])[0, 1]
    assert rho == pytest.approx(math.exp(-1.0), abs=0.05)


def test_same_seed_same_run_different_seed_different_run():
    def trace(seed):
        plant = Plant(HEAVY, seed=seed, current=(0.2, 0, 0), current_variation=(0.05, 2.0))
        plant.reset(eta=[0, 0, 5, 0, 0, 0])
        run(plant, np.full(8, 0.2), 1.0)
        samples = plant.sensor_samples()
        return plant.state_vector, [(type(s).__name__, s.t, repr(s)) for s in samples]
    a, b, c = trace(1), trace(1), trace(2)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1] and len(a[1]) > 100
    assert not np.array_equal(a[0], c[0]) and a[1] != c[1]


def test_steady_and_zero_variation_currents_give_the_same_run():
    """A steady current steps and snapshots in one compiled call, a varying one in two (the current
    changes in between); with zero variation both must give the same states and sensor streams."""
    def trace(variation):
        plant = Plant(HEAVY, seed=5, current=(0.2, -0.1, 0.05), current_variation=variation, seafloor_depth=20.0)
        plant.reset(eta=[0, 0, 5, 0.1, -0.2, 1.0])
        states = run(plant, np.linspace(-0.6, 0.6, 8), 1.0, lambda p: p.state_vector)
        return states, [(type(s).__name__, repr(s)) for s in plant.sensor_samples()]
    (xa, sa), (xb, sb) = trace(None), trace((0.0, 5.0))
    np.testing.assert_array_equal(xa, xb)
    assert sa == sb and len(sa) > 120


def test_sensors_battery_and_leak_are_wired_in():
    plant = Plant(HEAVY, seed=3, seafloor_depth=30.0)
    plant.reset(eta=[0, 0, 10, 0, 0, 0])
    run(plant, np.full(8, 0.8), 1.0)
    samples = plant.sensor_samples()
    kinds = {type(s).__name__ for s in samples}
    assert {"ImuSample", "PressureSample", "DvlSample"} <= kinds
    times = [s.t for s in samples if type(s).__name__ != "PositionFix"]
    assert times == sorted(times) and plant.sensor_samples() == []
    assert plant.battery.consumed_ah > 0.0
    # eight thrusters at 0.8 command draw about 8 * 24.3 * (thrust fraction)^1.5 A
    expected = float(np.sum(plant.truth().current_a))
    assert plant.battery.current_a == pytest.approx(expected + plant.battery.idle_current_a, rel=1e-6)
    plant.leaking = True
    run(plant, np.zeros(8), 0.1)
    leaks = [s for s in plant.sensor_samples() if type(s).__name__ == "LeakSample"]
    assert leaks and leaks[-1].leak
    quiet = Plant(HEAVY, sensors=False)
    run(quiet, np.zeros(8), 0.1)
    assert quiet.sensor_samples() == [] and quiet.sensors is None


def test_default_sensors_measure_the_vehicles_water_and_gravity():
    """A real depth sensor measures the real water: P = P_atm + rho g z with the vehicle's rho and g
    (1000 kg/m^3 and 9.82 m/s^2 for the von Benzon figures), not the sensor driver's own density."""
    plant = Plant(HEAVY, seed=2)
    plant.reset(eta=[0, 0, 10, 0, 0, 0])
    depth_at = {}
    for _ in range(int(round(3.0 / DT))):
        plant.step(DT, np.zeros(8))
        depth_at[round(plant.t, 6)] = plant.eta[2]
    readings = [(s.pressure_pa, depth_at[round(s.t, 6)]) for s in plant.sensor_samples()
                if type(s).__name__ == "PressureSample"]
    assert len(readings) == 60
    excess = np.array([p - 101300.0 for p, _ in readings])
    expected = np.array([HEAVY.rho * HEAVY.g * z for _, z in readings])
    # noise 20 Pa rms: the mean error resolves 2 Pa; 997 kg/m^3 at 9.80665 would be off by ~430 Pa
    assert abs(np.mean(excess - expected)) < 10.0
    assert plant.sensors["imu"].g == HEAVY.g == 9.82


def test_imu_delivers_the_mean_of_the_true_rate_and_specific_force_over_its_period():
    """The compiled step integrates omega and f = v_dot + omega x v - R^T g at every plant step; the IMU
    (noise-free here) hands over their mean at 50 Hz on the 20 ms grid, with dt the period covered."""
    from sim.sensors import ImuConfig, SensorConfig, SensorSuite
    quiet = ImuConfig(gyro_noise_density=0.0, accel_noise_density=0.0, gyro_bias_random_walk=0.0,
                      accel_bias_random_walk=0.0, gyro_turn_on_bias_std=0.0, accel_turn_on_bias_std=0.0)
    plant = Plant(HEAVY, seed=1, sensors=SensorSuite(SensorConfig(g=HEAVY.g, imu=quiet)))
    plant.reset(eta=[0, 0, 5, 0.2, -0.1, 0.5])
    u = np.array([0.8, -0.5, 0.6, -0.7, 0.5, 0.4, -0.3, 0.6])    # turns, rolls and accelerates
    omega, force = [], []
    for _ in range(int(round(1.0 / DT))):
        plant.step(DT, u)
        tr = plant.truth()
        R = rotation_from_quat(tr.quaternion)
        omega.append(tr.nu[3:])
        force.append(tr.nu_dot[:3] + np.cross(tr.nu[3:], tr.nu[:3]) - R.T @ (0.0, 0.0, HEAVY.g))
    imu = [s for s in plant.sensor_samples() if type(s).__name__ == "ImuSample"]
    assert len(imu) == 51                       # t = 0.005 (a short first period), then 0.02, 0.04, ..., 1.0
    np.testing.assert_allclose([s.t for s in imu[1:]], 0.02 * np.arange(1, 51), atol=1e-9)
    np.testing.assert_allclose([s.dt for s in imu], [0.005, 0.015] + [0.02] * 49, atol=1e-9)
    ends = [int(round(s.t / DT)) for s in imu]                     # step index of each sample's end
    for start, end, s in zip([0] + ends[:-1], ends, imu):
        np.testing.assert_allclose(s.gyro, np.mean(omega[start:end], axis=0), atol=1e-12)
        np.testing.assert_allclose(s.accel, np.mean(force[start:end], axis=0), atol=1e-9)
    assert np.ptp([s.gyro[2] for s in imu]) > 0.1       # the motion is not trivial


def _samples_key(samples):
    return [(type(s).__name__, repr(s)) for s in samples]


@pytest.mark.parametrize("hold_samples", [False, True])
def test_advance_is_step_by_step_bit_for_bit(hold_samples):
    """Plant.advance (several steps in one compiled call, stopping where a sensor, or with hold_samples the
    IMU, falls due) gives the very states, sensor samples and battery that Plant.step one step at a time gives."""
    a, b = Plant(HEAVY, seed=3, current=(0.3, -0.1, 0.05)), Plant(HEAVY, seed=3, current=(0.3, -0.1, 0.05))
    for p in (a, b):
        p.reset(eta=[0.0, 0.0, 2.0, 0.1, -0.05, 0.3], nu=[0.2, 0.0, 0.1, 0.0, 0.05, 0.0])
    u = np.array([0.6, -0.4, 0.3, 0.0, 0.5, -0.5, 0.2, 0.8])
    calls, kinds = 0, set()
    while a.t < 3.0:
        k = a.advance(DT, u, 7, hold_samples)
        assert 1 <= k <= 7
        samples = []
        for _ in range(k):
            b.step(DT, u)
            samples += b.sensor_samples()
        calls += 1
        assert a.t == b.t
        assert np.array_equal(a.state_vector, b.state_vector)
        held = a.sensor_samples()
        kinds.update(type(s).__name__ for s in held)
        assert _samples_key(held) == _samples_key(samples)
        assert a.battery.consumed_ah == b.battery.consumed_ah and a.battery.current_a == b.battery.current_a
    assert calls < round(3.0 / DT) / (3 if hold_samples else 1.5)      # it did take several steps per call
    assert {"ImuSample", "MagSample", "PressureSample", "DvlSample", "BatterySample"} <= kinds


def test_advance_refuses_bad_input_and_changes_nothing():
    p = Plant(HEAVY, seed=0)
    p.advance(DT, np.zeros(8), 3)
    before, t, used = p.state_vector, p.t, p.battery.consumed_ah
    for dt, u, n in ((DT, np.full(8, np.nan), 4), (math.nan, np.zeros(8), 4), (-DT, np.zeros(8), 4),
                     (DT, np.zeros(7), 4), (DT, np.zeros(8), 0), (DT, np.zeros(8), 2.5)):
        for hold in (False, True):
            with pytest.raises(ValueError):
                p.advance(dt, u, n, hold)
        assert p.t == t and np.array_equal(p.state_vector, before) and p.battery.consumed_ah == used
