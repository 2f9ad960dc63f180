"""Behaviour of the simulated sensors: physics of each reading, noise figures, rates, latency, faults."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import autopilot.hal as hal
from sim.sensors import (SENSOR_NAMES, DvlConfig, ImuConfig, MagConfig, PositionConfig, PressureConfig,
                         SensorConfig, SensorSuite, samples)
from sim.truth import TrueState
from sim.battery import Battery

STEP = 0.005
G = 9.81
QUIET_IMU = ImuConfig(gyro_noise_density=0.0, accel_noise_density=0.0, gyro_bias_random_walk=0.0,
                      accel_bias_random_walk=0.0, gyro_turn_on_bias_std=0.0, accel_turn_on_bias_std=0.0)


def quat(phi=0.0, theta=0.0, psi=0.0) -> np.ndarray:
    """zyx Euler angles to [w, x, y, z] (body to NED), via scipy as an independent reference."""
    x, y, z, w = Rotation.from_euler("ZYX", [psi, theta, phi]).as_quat()
    return np.array([w, x, y, z])


def truth(t=0.0, pos=(0.0, 0.0, 5.0), euler=(0.0, 0.0, 0.0), nu=(0.0,) * 6, nu_dot=(0.0,) * 6,
          seafloor=30.0) -> TrueState:
    return TrueState(t=t, eta=np.array([*pos, *euler], float), nu=np.array(nu, float), quaternion=quat(*euler),
                     nu_dot=np.array(nu_dot, float), current_ned=np.zeros(3), seafloor_depth=seafloor,
                     thrust_n=np.zeros(8), current_a=np.zeros(8))


def run(suite, seconds, step=STEP, make=None, **kw):
    """Step a suite through time; make(t) builds the truth (default: at rest). Returns (t_delivered, sample)."""
    make = make or (lambda t: truth(t, **kw))
    got = []
    for k in range(int(round(seconds / step))):
        t = k * step
        got += [(t, s) for s in suite.update(make(t))]
    return got


def of(got, kind):
    return [s for _, s in got if isinstance(s, kind)]


def same(a, b) -> bool:
    if type(a) is not type(b):
        return False
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if not np.array_equal(np.asarray(x), np.asarray(y), equal_nan=np.asarray(x).dtype.kind == "f"):
            return False
    return True


# --- interface ---------------------------------------------------------------------------------
def test_sample_classes_match_the_hal_one_to_one():
    for name in ("ImuSample", "MagSample", "PressureSample", "DvlSample", "PositionFix", "BatterySample", "LeakSample"):
        sim_fields = [(f.name, str(f.type)) for f in dataclasses.fields(getattr(samples, name))]
        hal_fields = [(f.name, str(f.type)) for f in dataclasses.fields(getattr(hal, name))]
        assert sim_fields == hal_fields, name


def test_suite_lists_and_indexes_its_sensors():
    suite = SensorSuite()
    assert tuple(s.name for s in suite.sensors) == SENSOR_NAMES
    assert suite["dvl"] is suite.sensors[SENSOR_NAMES.index("dvl")]
    with pytest.raises(KeyError, match="sensors: imu"):
        suite["sonar"]


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="seed"):
        SensorSuite(seed=-1)
    with pytest.raises(TypeError):
        SensorSuite(config=ImuConfig())
    with pytest.raises(ValueError, match="ImuConfig.rate_hz"):
        ImuConfig(rate_hz=0.0)
    for output in (60.0, 400.0):          # not a whole number of samples per output
        with pytest.raises(ValueError, match="whole multiple"):
            ImuConfig(output_rate_hz=output)
    with pytest.raises(ValueError, match="noise_std_pa"):
        PressureConfig(noise_std_pa=float("nan"))
    suite = SensorSuite()
    with pytest.raises(TypeError, match="TrueState"):
        suite.update((0.0, np.zeros(6)))
    suite.update(truth(1.0))
    with pytest.raises(ValueError, match="goes back"):
        suite.update(truth(0.5))
    suite.reset()
    assert any(isinstance(s, samples.ImuSample) for s in suite.update(truth(0.5)))


# --- determinism --------------------------------------------------------------------------------
def moving(t):
    return truth(t, pos=(0.5 * t, 0.1 * t, 5.0 + 0.05 * t), euler=(0.1 * math.sin(t), 0.05, 0.2 * t),
                 nu=(0.5, 0.1, 0.05, 0.02, 0.01, 0.2), nu_dot=(0.01, 0.0, 0.0, 0.0, 0.0, 0.0))


def test_same_seed_gives_identical_streams_and_another_seed_does_not():
    a = run(SensorSuite(seed=7), 3.0, make=moving)
    b = run(SensorSuite(seed=7), 3.0, make=moving)
    c = run(SensorSuite(seed=8), 3.0, make=moving)
    assert len(a) == len(b) > 350          # 3 s of every stream: 150 IMU, 150 mag, 60 depth, ...
    assert all(ta == tb and same(x, y) for (ta, x), (tb, y) in zip(a, b))
    assert not same(of(a, samples.ImuSample)[0], of(c, samples.ImuSample)[0])


def test_calling_only_when_due_gives_the_stream_of_calling_every_step():
    """The plant asks is_due() and skips the update otherwise: with a 1 ms step most steps are skipped,
    and the samples (with faults, a leak and delayed fixes) are the same as when updating every step."""
    every, gated, battery = SensorSuite(seed=3), SensorSuite(seed=3), Battery()
    got_every, got_gated, skipped = [], [], 0
    for k in range(3000):
        t = k * 0.001
        for suite in (every, gated):
            if k == 700:
                suite["dvl"].inject(("bias", 0.3))
                suite["position"].inject("stop")
            if k == 1600:
                suite.clear_faults()
        leaking = 1234 <= k < 2100
        tv = moving(t).vector()
        got_every += every.update_vector(tv, battery, leaking)
        if gated.is_due(t, leaking):
            got_gated += gated.update_vector(tv, battery, leaking)
        else:
            skipped += 1
    assert skipped > 2000                            # 50 Hz IMU, 50 Hz mag on a 1 kHz step: most skipped
    assert len(got_every) == len(got_gated) > 300
    assert all(same(a, b) for a, b in zip(got_every, got_gated))
    kinds = {type(s).__name__ for s in got_gated}
    assert kinds == {"ImuSample", "MagSample", "PressureSample", "DvlSample", "PositionFix", "BatterySample",
                     "LeakSample"}
    leaks = [(s.t, s.leak) for s in got_gated if isinstance(s, samples.LeakSample)]
    assert (pytest.approx(1.234), True) in leaks and (pytest.approx(2.1), False) in leaks   # at once on a change


def test_truth_vector_round_trip_and_bad_sizes():
    tr = moving(1.5)
    back = TrueState.from_vector(np.array(tr.vector()))
    assert all(np.array_equal(np.asarray(getattr(tr, f.name)), np.asarray(getattr(back, f.name)))
               for f in dataclasses.fields(tr))
    with pytest.raises(ValueError, match="eta"):
        SensorSuite().update(dataclasses.replace(tr, eta=np.zeros(5)))
    with pytest.raises(ValueError, match="current_a"):
        dataclasses.replace(tr, current_a=np.zeros(7)).vector()
    with pytest.raises(ValueError, match="truth vector"):
        TrueState.from_vector(np.zeros(30))


# --- IMU ------------------------------------------------------------------------------------------
def test_imu_white_noise_matches_the_configured_density():
    cfg = dataclasses.replace(ImuConfig(), gyro_bias_random_walk=0.0, accel_bias_random_walk=0.0)
    imu = of(run(SensorSuite(SensorConfig(g=G, imu=cfg), seed=1), 100.0), samples.ImuSample)
    assert len(imu) == 5000 and imu[0].dt == pytest.approx(1 / 50)
    gyro = np.array([s.gyro for s in imu])
    accel = np.array([s.accel for s in imu])
    # a 50 Hz output is the mean of four 200 Hz samples: sigma = density * sqrt(200) / sqrt(4)
    # = density * sqrt(output rate), ICM-20602 4 mdps/sqrt(Hz) and 100 ug/sqrt(Hz) at 50 Hz
    np.testing.assert_allclose(gyro.std(axis=0), math.radians(4e-3) * math.sqrt(50.0), rtol=0.1)
    np.testing.assert_allclose(accel.std(axis=0), 100e-6 * 9.80665 * math.sqrt(50.0), rtol=0.1)


def test_imu_bias_random_walk_grows_with_the_configured_density():
    """With no white noise, the reading minus truth is the bias: its increments over a lag tau have
    std B sqrt(tau) (a random walk), checked at one sample and at 0.5 s."""
    cfg = dataclasses.replace(ImuConfig(), gyro_noise_density=0.0, accel_noise_density=0.0)
    imu = of(run(SensorSuite(SensorConfig(g=G, imu=cfg), seed=2), 100.0), samples.ImuSample)
    gyro = np.array([s.gyro for s in imu]) / cfg.gyro_bias_random_walk
    accel = (np.array([s.accel for s in imu]) - (0, 0, -G)) / cfg.accel_bias_random_walk
    walks = np.hstack([gyro, accel])  # six independent walks, unit density
    k = cfg.samples_per_output
    assert k == 4
    for lag in (1, 25):
        steps = np.diff(walks[::lag], axis=0)
        expected = math.sqrt((lag * k - (k * k - 1) / (3 * k)) / cfg.rate_hz)
        assert steps.std() == pytest.approx(expected, rel=0.06), lag


def test_turn_on_bias_differs_between_units_and_stays_put():
    cfg = dataclasses.replace(QUIET_IMU, gyro_turn_on_bias_std=0.01)
    one = of(run(SensorSuite(SensorConfig(imu=cfg), seed=1), 1.0), samples.ImuSample)
    two = of(run(SensorSuite(SensorConfig(imu=cfg), seed=2), 1.0), samples.ImuSample)
    assert np.abs(one[0].gyro).max() > 1e-4 and not np.allclose(one[0].gyro, two[0].gyro)
    np.testing.assert_array_equal(one[0].gyro, one[-1].gyro)


def test_accelerometer_reads_minus_g_level_and_at_rest():
    s = of(run(SensorSuite(SensorConfig(g=G, imu=QUIET_IMU)), 0.1), samples.ImuSample)[-1]
    np.testing.assert_allclose(s.accel, (0.0, 0.0, -G), atol=1e-12)
    np.testing.assert_allclose(s.gyro, 0.0, atol=1e-15)


@pytest.mark.parametrize("phi,theta,psi", [(0.0, 0.5, 0.0), (0.35, 0.0, 1.0), (0.3, -0.6, -2.0), (0.0, math.pi / 2, 0.0)])
def test_accelerometer_rotates_gravity_when_tilted(phi, theta, psi):
    suite = SensorSuite(SensorConfig(g=G, imu=QUIET_IMU))
    s = suite.update(truth(euler=(phi, theta, psi)))[0]
    expected = G * np.array([math.sin(theta), -math.sin(phi) * math.cos(theta), -math.cos(phi) * math.cos(theta)])
    np.testing.assert_allclose(s.accel, expected, atol=1e-9)   # Fossen (2021) eq. 11's direction of gravity
    R = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
    np.testing.assert_allclose(s.accel, -R.T @ (0, 0, G), atol=1e-9)


def test_accelerometer_sees_the_centripetal_and_linear_acceleration():
    """Steady turn at u = 1 m/s, r = 0.5 rad/s: the centripetal r u = 0.5 m/s^2 points to starboard
    (the centre of a clockwise turn); a surge acceleration adds along x; the gyro reads the rates."""
    suite = SensorSuite(SensorConfig(g=G, imu=QUIET_IMU))
    s = suite.update(truth(nu=(1.0, 0.0, 0.0, 0.0, 0.0, 0.5), nu_dot=(0.2, 0.0, 0.0, 0.0, 0.0, 0.0)))[0]
    np.testing.assert_allclose(s.accel, (0.2, 0.5, -G), atol=1e-12)
    np.testing.assert_allclose(s.gyro, (0.0, 0.0, 0.5), atol=1e-15)


# --- magnetometer --------------------------------------------------------------------------------
def test_magnetometer_rotates_the_earth_field_into_body_axes():
    cfg = MagConfig(noise_std_gauss=0.0)
    m = np.array(cfg.field_ned)
    assert np.linalg.norm(m) == pytest.approx(cfg.strength_gauss)
    assert math.degrees(math.atan2(m[2], math.hypot(m[0], m[1]))) == pytest.approx(65.0)
    read = lambda euler: SensorSuite(SensorConfig(mag=cfg))["mag"]._measure(truth(euler=euler).vector(), None, False).field
    np.testing.assert_allclose(read((0, 0, 0)), m, atol=1e-12)
    np.testing.assert_allclose(read((0, 0, math.pi / 2)), (m[1], -m[0], m[2]), atol=1e-12)  # heading east
    euler = (0.4, -0.3, 2.5)
    R = Rotation.from_euler("ZYX", euler[::-1]).as_matrix()
    np.testing.assert_allclose(read(euler), R.T @ m, atol=1e-12)


def test_magnetometer_noise_matches_its_std():
    mags = of(run(SensorSuite(), 100.0), samples.MagSample)
    assert len(mags) == 5000
    np.testing.assert_allclose(np.array([s.field for s in mags]).std(axis=0), MagConfig().noise_std_gauss, rtol=0.1)


# --- pressure ------------------------------------------------------------------------------------
@pytest.mark.parametrize("rho", [997.0, 1029.0])
def test_pressure_depth_round_trip_within_resolution(rho):
    cfg = PressureConfig(noise_std_pa=0.0, rho=rho)
    sensor = SensorSuite(SensorConfig(g=G, pressure=cfg))["pressure"]
    half_step_m = cfg.resolution_pa / (rho * G) / 2
    for z in np.linspace(0.0, 250.0, 2001):
        p = sensor._measure(truth(pos=(0, 0, z)).vector(), None, False).pressure_pa
        assert p == pytest.approx(cfg.p_atm_pa + rho * G * z, abs=cfg.resolution_pa / 2 + 1e-6)
        assert sensor.depth_from_pressure(p) == pytest.approx(z, abs=half_step_m + 1e-9)
        assert abs(p / cfg.resolution_pa - round(p / cfg.resolution_pa)) < 1e-6   # quantised


def test_pressure_clips_to_range_and_reads_the_air_above_the_surface():
    sensor = SensorSuite(SensorConfig(pressure=PressureConfig(noise_std_pa=0.0)))["pressure"]
    assert sensor._measure(truth(pos=(0, 0, 400.0)).vector(), None, False).pressure_pa == 30e5
    assert sensor._measure(truth(pos=(0, 0, -0.5)).vector(), None, False).pressure_pa == pytest.approx(101300.0, abs=10.0)


def test_pressure_noise_and_temperature():
    cfg = PressureConfig()
    got = of(run(SensorSuite(SensorConfig(pressure=cfg)), 200.0, step=0.05), samples.PressureSample)
    assert len(got) == 4000
    p = np.array([s.pressure_pa for s in got])
    expected = math.sqrt(cfg.noise_std_pa ** 2 + cfg.resolution_pa ** 2 / 12)   # noise plus quantisation
    assert p.std() == pytest.approx(expected, rel=0.1)
    assert np.mean([s.temperature_c for s in got]) == pytest.approx(cfg.temperature_c, abs=0.01)


# --- DVL -----------------------------------------------------------------------------------------
def dvl_at(altitude=10.0, speed=0.5, seafloor=None):
    suite = SensorSuite()
    floor = 5.0 + altitude if seafloor is None else seafloor
    return suite.update(truth(nu=(speed, 0, 0, 0, 0, 0), seafloor=floor))[3]


def test_dvl_reports_velocity_over_ground_and_altitude_in_range():
    s = dvl_at(altitude=10.0, speed=0.5)
    assert isinstance(s, samples.DvlSample) and s.valid
    np.testing.assert_allclose(s.velocity, (0.5, 0, 0), atol=5 * math.hypot(0.003, 0.005))
    assert s.altitude_m == pytest.approx(10.0, abs=0.05)


@pytest.mark.parametrize("kw,sees_bottom", [(dict(altitude=60.0), False), (dict(altitude=0.02), False),
                                            (dict(seafloor=math.nan), False), (dict(speed=2.5), True)])
def test_dvl_loses_lock_out_of_range_over_max_speed_or_without_a_floor(kw, sees_bottom):
    s = dvl_at(**kw)
    assert not s.valid and np.all(np.isnan(s.velocity))
    assert math.isfinite(s.altitude_m) == sees_bottom


@pytest.mark.parametrize("altitude,rate", [(0.06, 26.0), (25.0, 7.0), (49.9, 4.0), (math.inf, 4.0)])
def test_dvl_ping_rate_follows_altitude(altitude, rate):
    """26 Hz near the floor, 4 Hz at 50 m (A50 datasheet), the ping period linear in between."""
    got = of(run(SensorSuite(), 10.0, seafloor=5.0 + altitude), samples.DvlSample)
    assert abs(len(got) - 10.0 * rate) <= 1.5


# --- acoustic position -----------------------------------------------------------------------------
def test_position_fixes_arrive_late_with_their_time_of_validity():
    cfg = PositionConfig()
    got = [(t, s) for t, s in run(SensorSuite(), 6.0, make=lambda t: truth(t, pos=(100.0 + t, 0.0, 5.0)))
           if isinstance(s, samples.PositionFix)]
    assert [s.t for _, s in got] == pytest.approx([0.0, 1.0, 2.0, 3.0, 4.0, 5.0])
    for delivered, fix in got:
        assert delivered - fix.t == pytest.approx(cfg.latency_s, abs=STEP)
        slant = math.hypot(100.0 + fix.t, 5.0)
        assert fix.std_m == pytest.approx(cfg.std_fraction_of_range * slant)
        assert abs(fix.position_ned[0] - (100.0 + fix.t)) < 5 * fix.std_m   # where it was, not where it is


def test_position_noise_follows_range_with_a_floor():
    fast = PositionConfig(rate_hz=200.0)
    for x, std in ((0.0, fast.std_floor_m), (300.0, fast.std_fraction_of_range * 300.0)):
        fixes = of(run(SensorSuite(SensorConfig(position=fast)), 20.0, pos=(x, 0.0, 0.0)), samples.PositionFix)
        err = np.array([f.position_ned for f in fixes]) - (x, 0.0, 0.0)
        assert len(fixes) > 3800 and fixes[0].std_m == pytest.approx(std)
        np.testing.assert_allclose(err.std(axis=0), std, rtol=0.1)


# --- rates ---------------------------------------------------------------------------------------
def test_each_sensor_keeps_its_rate_even_when_not_a_multiple_of_the_step():
    cfg = SensorConfig(pressure=PressureConfig(rate_hz=23.0), imu=ImuConfig(rate_hz=300.0, output_rate_hz=300.0))
    got = run(SensorSuite(cfg), 10.0, seafloor=math.nan)
    counts = {kind: len(of(got, kind)) for kind in (samples.ImuSample, samples.MagSample, samples.PressureSample,
                                                    samples.LeakSample)}
    assert counts[samples.PressureSample] in (230, 231)
    assert counts[samples.ImuSample] == 2000          # 300 Hz asked, capped at one per 5 ms step
    assert counts[samples.MagSample] == 500 and counts[samples.LeakSample] == 10
    assert of(got, samples.BatterySample) == []       # no battery connected


# --- power and leak --------------------------------------------------------------------------------
def test_power_monitor_reads_the_battery():
    suite, battery = SensorSuite(), Battery()
    got = []
    for k in range(400):
        battery.step(STEP, 30.0)
        got += suite.update(truth(k * STEP), battery=battery)
    power = [s for s in got if isinstance(s, samples.BatterySample)]
    assert len(power) == 20
    assert power[-1].voltage_v == pytest.approx(battery.voltage_v, abs=0.1)
    assert power[-1].current_a == pytest.approx(31.0, abs=0.5)
    assert power[-1].t == pytest.approx(1.9)
    assert power[-1].consumed_ah == pytest.approx(31.0 * (power[-1].t + STEP) / 3600.0)   # 381 steps of 31 A


def test_leak_detector_reports_at_1_hz_and_at_once_on_a_change():
    suite = SensorSuite()
    got = []
    for k in range(int(3.0 / STEP)):
        t = k * STEP
        got += [(t, s) for s in suite.update(truth(t), leaking=t >= 1.5) if isinstance(s, samples.LeakSample)]
    assert [(t, s.leak) for t, s in got] == [(0.0, False), (1.0, False), (pytest.approx(1.5), True), (2.0, True)]


# --- faults --------------------------------------------------------------------------------------
KIND = {"imu": samples.ImuSample, "mag": samples.MagSample, "pressure": samples.PressureSample,
        "dvl": samples.DvlSample, "position": samples.PositionFix, "power": samples.BatterySample,
        "leak": samples.LeakSample}
BIAS = {"imu": ("gyro", np.array([0.1, -0.2, 0.3])), "mag": ("field", 0.05), "pressure": ("pressure_pa", 500.0),
        "dvl": ("velocity", np.array([0.2, 0.0, 0.0])), "position": ("position_ned", np.array([3.0, -4.0, 0.0])),
        "power": ("voltage_v", -1.5)}


def twin_runs(name, fault, seconds=3.5, fault_at=1.0, clear_at=2.0):
    """One seeded run twice, a fault injected in the second between fault_at and clear_at.
    Returns [(t, samples of that sensor in run a, in run b)] for every step."""
    a, b, battery = SensorSuite(seed=5), SensorSuite(seed=5), Battery()
    rows = []
    for k in range(int(round(seconds / STEP))):
        t = k * STEP
        if abs(t - fault_at) < 1e-9:
            b[name].inject(fault)
        if abs(t - clear_at) < 1e-9:
            b[name].clear_fault()
        tr = moving(t)
        pick = lambda out: [s for s in out if isinstance(s, KIND[name])]
        rows.append((t, pick(a.update(tr, battery, t > 0.5)), pick(b.update(tr, battery, t > 0.5))))
    return rows


def after_clear(rows, name, clear_at=2.0):
    settle = PositionConfig().latency_s if name == "position" else 0.0
    return [(sa, sb) for t, sa, sb in rows if t >= clear_at + settle - 1e-9]


@pytest.mark.parametrize("name", SENSOR_NAMES)
def test_stop_fault_silences_a_sensor_until_cleared(name):
    rows = twin_runs(name, "stop")
    assert any(sa for t, sa, _ in rows if 1.0 <= t < 2.0)
    assert not any(sb for t, _, sb in rows if 1.0 <= t < 2.0)
    assert all(sb == [] or len(sa) == len(sb) for _, sa, sb in rows)
    resumed = after_clear(rows, name)
    assert any(sa for sa, _ in resumed)
    assert all(len(sa) == len(sb) and all(map(same, sa, sb)) for sa, sb in resumed)   # the same stream again


@pytest.mark.parametrize("name", SENSOR_NAMES)
def test_freeze_fault_repeats_the_last_values_with_new_timestamps(name):
    rows = twin_runs(name, "freeze")
    before = [s for t, _, sb in rows if t < 1.0 for s in sb][-1]
    frozen = [(x, y) for t, sa, sb in rows if 1.0 <= t < 2.0 for x, y in zip(sa, sb)]
    assert len(frozen) >= 1
    for x, y in frozen:
        assert y.t == x.t
        assert same(y, dataclasses.replace(before, t=x.t))
    if name not in ("leak", "position"):   # the leak state does not change in that second
        assert not same(frozen[-1][0], dataclasses.replace(before, t=frozen[-1][0].t))
    assert all(all(map(same, sa, sb)) for sa, sb in after_clear(rows, name))


@pytest.mark.parametrize("name", [n for n in SENSOR_NAMES if n != "leak"])
def test_bias_fault_adds_its_value_to_the_reading(name):
    field, value = BIAS[name]
    rows = twin_runs(name, ("bias", value))
    biased = [(x, y) for t, sa, sb in rows if 1.0 <= t < 2.0 for x, y in zip(sa, sb)]
    assert len(biased) >= 1
    for x, y in biased:
        np.testing.assert_allclose(getattr(y, field) - getattr(x, field), value, atol=1e-9)
        others = [f.name for f in dataclasses.fields(x) if f.name != field]
        assert same(dataclasses.replace(y, **{field: getattr(x, field)}), x), others
    assert all(all(map(same, sa, sb)) for sa, sb in after_clear(rows, name))


def test_bias_on_another_field_and_scalar_bias_on_a_vector():
    suite = SensorSuite(SensorConfig(g=G, imu=QUIET_IMU))
    suite["imu"].inject(("bias", 0.5, "accel"))
    s = suite.update(truth())[0]
    np.testing.assert_allclose(s.accel, (0.5, 0.5, 0.5 - G), atol=1e-12)
    np.testing.assert_allclose(s.gyro, 0.0, atol=1e-15)
    assert suite["imu"].bias[0] == "accel"


@pytest.mark.parametrize("name,fault", [("imu", "explode"), ("imu", ("bias", [1.0, 2.0])), ("imu", ("bias", "x")),
                                        ("imu", ("bias", math.nan)), ("imu", ("bias", 1.0, "dt")),
                                        ("leak", ("bias", 1.0)), ("dvl", ("drift", 1.0)), ("pressure", None)])
def test_a_bad_fault_is_refused_and_changes_nothing(name, fault):
    suite = SensorSuite()
    suite[name].inject("freeze")
    with pytest.raises(ValueError, match=name):
        suite[name].inject(fault)
    assert suite[name].fault == "freeze" and suite[name].bias is None
