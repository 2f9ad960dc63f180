"""The EKF against analytic truth (tests/ekf_truth.py): accuracy, consistency, gating, flags, biases, delays."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from filterpy.kalman import ExtendedKalmanFilter

from tests.ekf_truth import Manoeuvre, SensorSet, default_params, fly, make_samples
from autopilot.estimator import Estimate, Estimator
from autopilot.estimator import ekf
from autopilot.estimator.kernels import condition_P, gated_update, inject_error
from autopilot import rotations as qt
from autopilot.estimator.params import PARAMS
from autopilot.hal import BatterySample, DvlSample, ImuSample, LeakSample, MagSample, PositionFix, PressureSample

MAN = Manoeuvre()
SENSORS = SensorSet()
DURATION = 120.0
SETTLE = 10.0   # [s] after which errors are scored (alignment and bias convergence transients)


@pytest.fixture(scope="module")
def samples():
    return make_samples(MAN, DURATION, SENSORS, seed=1)


@pytest.fixture(scope="module")
def flight(samples):
    est = Estimator(default_params(SENSORS))
    fl = fly(est, MAN, samples)
    return est, fl


# ----------------------------------------------------------------- rotation helpers
def test_quaternion_helpers_agree_with_each_other():
    rng = np.random.default_rng(0)
    for roll, pitch, yaw in rng.uniform([-3, -1.5, -3], [3, 1.5, 3], (50, 3)):
        q = qt.quat_from_euler(roll, pitch, yaw)
        assert np.allclose(qt.euler_from_quat(q), (roll, pitch, yaw), atol=1e-9)
        R = qt.rotation_from_quat(q)
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.isclose(np.linalg.det(R), 1.0)
        # R = Rz(yaw) Ry(pitch) Rx(roll) (Fossen eq. 2.18): the body x axis points along yaw/pitch.
        assert np.allclose(R[:, 0], [math.cos(yaw) * math.cos(pitch), math.sin(yaw) * math.cos(pitch),
                                     -math.sin(pitch)], atol=1e-12)
    # A rotation vector about z by 0.3 rad composed twice equals one of 0.6 rad.
    a = qt.quat_from_rotvec(0.0, 0.0, 0.3)
    assert np.allclose(qt.quat_multiply(a, a), qt.quat_from_rotvec(0.0, 0.0, 0.6), atol=1e-12)
    assert np.allclose(qt.skew([1.0, 2.0, 3.0]) @ [4.0, 5.0, 6.0], np.cross([1, 2, 3], [4, 5, 6]))
    with pytest.raises(ValueError):
        qt.quat_normalize((0.0, 0.0, 0.0, 0.0))


# ----------------------------------------------------------------- accuracy and consistency
def test_rms_errors_against_truth(flight):
    est, fl = flight
    pos = fl.rms("position", SETTLE)
    vel = fl.rms("velocity", SETTLE)
    att = np.degrees(fl.rms("attitude", SETTLE))
    # Measured (seed 1): horizontal 0.08/0.05 m, depth 2 mm, velocity 4 mm/s, tilt 0.06 deg, yaw 0.2 deg.
    assert pos[2] < 0.01, pos
    assert np.hypot(pos[0], pos[1]) < 0.25, pos
    assert vel.max() < 0.02, vel
    assert att[0:2].max() < 0.15, att
    assert att[2] < 0.5, att


def test_truth_inside_three_sigma(flight):
    _, fl = flight
    for group in ("position", "velocity", "attitude"):
        inside = fl.inside_3sigma(group, SETTLE)
        assert inside.min() > 0.95, (group, inside)


def test_bias_estimates_converge(flight):
    _, fl = flight
    assert np.abs(fl.gyro_bias[-1] - SENSORS.gyro_bias).max() < 5e-4      # rad/s, truth ~0.01
    assert np.abs(fl.accel_bias[-1] - SENSORS.accel_bias).max() < 0.015   # m/s^2, truth ~0.05


def test_covariance_symmetric_positive_definite_and_estimate_consistent(flight):
    est, fl = flight
    P = est._P
    assert np.allclose(P, P.T, atol=1e-15)
    assert np.linalg.eigvalsh(P).min() > 0.0
    e = est.estimate
    assert isinstance(e, Estimate)
    assert np.isclose(np.linalg.norm(e.quaternion), 1.0)
    assert np.allclose(e.eta, np.concatenate((e.position_ned, e.euler)))
    assert np.allclose(e.nu[0:3], qt.rotation_from_quat(e.quaternion).T @ e.velocity_ned)
    assert e.attitude_ok and e.velocity_ok and e.depth_ok and e.horiz_pos_ok
    assert e.rejected == {"dvl": 0, "position": 0, "depth": 0, "mag": 0}
    assert max(e.velocity_test_ratio, e.position_test_ratio, e.height_test_ratio, e.mag_test_ratio) < 1.0


def test_without_dvl_one_hz_fixes_still_hold_position():
    ss = dataclasses.replace(SENSORS, stop={"dvl": (0.0, 1e9)})
    fl = fly(Estimator(default_params(ss)), MAN, make_samples(MAN, 90.0, ss, seed=2))
    pos = fl.rms("position", SETTLE)
    # Measured 0.61 m; the raw 0.5 m-per-axis fixes alone would give 0.71 m.
    assert np.hypot(pos[0], pos[1]) < 0.7, pos
    assert fl.inside_3sigma("position", SETTLE).min() > 0.95


def test_tilt_of_a_vehicle_at_rest_does_not_drift():
    """At rest, tilt and the horizontal accelerometer bias trade against each other; compass noise
    entering the heading Jacobian once drove pitch 1.6 deg off in a minute. It must stay put."""
    still = Manoeuvre(offset=(0.0, 0.0, 3.0, 0.0, 0.0, 0.0), terms=(((0.0, 0.1, 0.0),),) * 6)
    fl = fly(Estimator(default_params(SENSORS)), still, make_samples(still, 60.0, SENSORS, seed=1))
    late = fl.t > 40.0
    assert np.degrees(np.abs(fl.attitude_error[late, 0:2]).max()) < 0.6   # measured 0.3 deg
    assert np.abs(fl.accel_bias[-1, 0:2] - SENSORS.accel_bias[0:2]).max() < 0.1


# ----------------------------------------------------------------- alignment and input handling
def test_alignment_from_first_accelerometer_and_compass_samples(samples):
    est = Estimator(default_params(SENSORS))
    for _, s in samples:
        est.handle(s)
        if est.aligned:
            break
    truth = MAN.state(np.array([est.t]))
    e = est.estimate
    err = np.degrees(np.abs([qt.wrap_pi(a) for a in e.euler - truth.euler[0]]))
    assert err[0:2].max() < 1.0 and err[2] < 3.0, err
    assert est.t < 0.2


def test_bad_input_raises_and_changes_nothing(flight):
    est = Estimator(default_params(SENSORS))
    for _, s in make_samples(MAN, 5.0, SENSORS, seed=3):
        est.handle(s)
    before = est.estimate
    P = est._P.copy()
    pending = {k: id(v) for k, v in est._pending.items()}
    bad = [ImuSample(t=5.01, gyro=np.array([np.nan, 0.0, 0.0]), accel=np.zeros(3), dt=0.005),
           ImuSample(t=5.01, gyro=np.zeros(3), accel=np.zeros(3), dt=0.0),
           PressureSample(t=5.01, pressure_pa=math.inf, temperature_c=10.0),
           DvlSample(t=5.01, velocity=np.array([0.1, np.nan, 0.0]), altitude_m=3.0, valid=True),
           PositionFix(t=5.0, position_ned=np.array([1.0, 2.0]), std_m=0.5),
           MagSample(t=5.01, field=np.array([0.0, 0.0, 0.4]))]
    for s in bad:
        with pytest.raises(ValueError):
            est.handle(s)
    with pytest.raises(TypeError):
        est.handle("not a sample")
    est.handle(BatterySample(t=5.01, voltage_v=15.0, current_a=3.0, consumed_ah=0.1))
    est.handle(LeakSample(t=5.01, leak=False))
    assert est.estimate is before and np.array_equal(est._P, P)
    assert {k: id(v) for k, v in est._pending.items()} == pending


def test_predict_to_folds_the_waiting_imu_samples(samples):
    est = Estimator(default_params(SENSORS))
    imu = [s for _, s in samples if isinstance(s, ImuSample)]
    mag = next(s for _, s in samples if isinstance(s, MagSample))
    est.handle(mag)
    for s in imu[:40]:                   # 0.2 s: aligns after 0.1 s, then predicts every 0.02 s
        est.handle(s)
    est.handle(imu[40])                  # one 5 ms sample waits for the next 20 ms prediction
    assert est.t == pytest.approx(imu[39].t)
    e = est.predict_to(imu[40].t)
    assert e.t == pytest.approx(imu[40].t) and est.t == pytest.approx(imu[40].t)


# ----------------------------------------------------------------- gating
WILD = {
    "depth": lambda s: dataclasses.replace(s, pressure_pa=s.pressure_pa + 9800.0 * 3.0),      # +3 m
    "dvl": lambda s: dataclasses.replace(s, velocity=s.velocity + np.array([1.0, 0.0, 0.0])),  # +1 m/s
    "position": lambda s: dataclasses.replace(s, position_ned=s.position_ned + np.array([20.0, -10.0, 0.0])),
    "mag": lambda s: dataclasses.replace(s, field=np.array([-s.field[1], s.field[0], s.field[2]])),  # 90 deg
}
KIND_OF = {PressureSample: "depth", DvlSample: "dvl", PositionFix: "position", MagSample: "mag"}


@pytest.mark.parametrize("kind", list(WILD))
def test_a_wild_reading_is_rejected_and_counted(kind, flight):
    ref_est, ref = flight
    samples = make_samples(MAN, 60.0, SENSORS, seed=1)
    injected = {"t": 40.0}

    def corrupt(est, t_del, s):
        # Every reading in one 50 ms window: the filter samples a sensor at most every 50 ms (as EKF3),
        # so exactly one of them is taken for fusion, and must be refused.
        # (Fixes come at 1 Hz: a 1 s window holds one.)
        if 40.0 <= t_del < 40.0 + (1.0 if kind == "position" else 0.05) and KIND_OF.get(type(s)) == kind:
            return WILD[kind](s)
        return s

    est = Estimator(default_params(SENSORS))
    fl = fly(est, MAN, samples, on_sample=corrupt)
    assert est.estimate.rejected == {k: int(k == kind) for k in WILD}
    # Not fused: the estimate stays with the reference flight (same seed, without the wild reading).
    m = (fl.t >= injected["t"]) & (fl.t < injected["t"] + 5.0)
    ref_at = {name: np.array([np.interp(fl.t[m], ref.t, getattr(ref, name)[:, i]) for i in range(3)]).T
              for name in ("position", "velocity")}
    assert np.abs(fl.position[m] - ref_at["position"]).max() < 0.05
    assert np.abs(fl.velocity[m] - ref_at["velocity"]).max() < 0.01
    assert np.degrees(np.abs(fl.attitude_error[m]).max()) < 0.5


def test_the_covariance_prediction_is_filterpys_ekf_predict():
    """P = F P F^T + Q in ekf.py against filterpy's ExtendedKalmanFilter.predict with the same F and Q (the
    ones the strapdown kernel wrote for that prediction), over the predictions of a manoeuvre, each followed
    by the same conditioning."""
    est = Estimator(default_params(SENSORS))
    compared = 0
    for k, (_, s) in enumerate(make_samples(MAN, 6.0, SENSORS, seed=2)):
        if not (est.aligned and type(s) is ImuSample and est._dt_acc + s.dt >= est._predict_dt - 1e-9):
            est.handle(s)
            continue
        nothing_to_fuse = not est._pending         # then P after the prediction is the prediction's alone
        P0 = est._P.copy()
        est.handle(s)                              # this sample completes the interval: the filter predicts
        kf = ExtendedKalmanFilter(15, 1)
        kf.x, kf.P, kf.F, kf.Q = np.zeros(15), P0, est._F.copy(), est._Q.copy()
        kf.predict()
        condition_P(kf.P, ekf._VAR_MIN, ekf._VAR_MAX, True)
        if nothing_to_fuse:
            assert not np.allclose(P0, est._P)
            assert np.allclose(est._P, kf.P, rtol=1e-12, atol=1e-15), k
            compared += 1
    assert compared > 50


@pytest.mark.parametrize("m", [1, 2, 3])
def test_the_compiled_update_is_filterpys_ekf_update(m):
    """kernels.gated_update against filterpy's ExtendedKalmanFilter.update (Joseph form) on random SPD
    covariances, Jacobians and noises: the same P and the same error injected into the nominal state."""
    rng = np.random.default_rng(m)
    var_min, var_max = 1e-12, np.full(15, 1e6)
    for _ in range(20):
        A = rng.normal(size=(15, 15))
        P0 = A @ A.T / 15 + 0.01 * np.eye(15)
        H = rng.normal(size=(m, 15))
        B = rng.normal(size=(m, m))
        R = B @ B.T + 0.1 * np.eye(m)
        y = rng.normal(size=m) * 0.1
        nom0, q0 = rng.normal(size=15), tuple(qt.quat_normalize(rng.normal(size=4)))

        kf = ExtendedKalmanFilter(15, m)
        kf.P, kf.x, kf.R = P0.copy(), np.zeros(15), R
        kf.update(y, lambda x: H, lambda x: np.zeros(m))
        nom_ref, R_ref = nom0.copy(), np.eye(3)
        q_ref = inject_error(nom_ref, kf.x.copy(), R_ref, kf.P, var_min, var_max, *q0)

        P, nom, R_nb = P0.copy(), nom0.copy(), np.eye(3)
        ratio, *q = gated_update(nom, P, R_nb, H, R, y, 1e9, var_min, var_max, *q0)   # gate wide open
        S = H @ P0 @ H.T + R
        assert ratio == pytest.approx(float(y @ y) / (1e9 * np.trace(S)))
        assert not np.allclose(P, P0) and np.allclose(P, kf.P, rtol=1e-10, atol=1e-13)
        assert np.allclose(nom, nom_ref, rtol=1e-10, atol=1e-13)
        assert np.allclose(q, q_ref, rtol=1e-10, atol=1e-13) and np.allclose(R_nb, R_ref, atol=1e-12)


def test_the_compiled_update_refuses_beyond_the_gate_and_changes_nothing():
    P0, nom0 = np.diag(np.arange(1.0, 16.0)), np.arange(15.0)
    H = np.zeros((1, 15))
    H[0, 2] = 1.0
    P, nom, R_nb = P0.copy(), nom0.copy(), np.eye(3)
    # S = P[2, 2] + R = 3 + 1; y^2 = 100: the ratio is 100 / (gate2 * 4)
    ratio, *q = gated_update(nom, P, R_nb, H, np.eye(1), np.array([10.0]), 4.0 ** 2, 1e-12, np.full(15, 1e6),
                             1.0, 0.0, 0.0, 0.0)
    assert ratio == pytest.approx(100.0 / 64.0) and tuple(q) == (1.0, 0.0, 0.0, 0.0)
    assert np.array_equal(P, P0) and np.array_equal(nom, nom0) and np.array_equal(R_nb, np.eye(3))
    P[2, 2] = np.nan                 # a corrupted covariance: refused, not fused
    ratio, *q = gated_update(nom, P, R_nb, H, np.eye(1), np.array([0.1]), 4.0 ** 2, 1e-12, np.full(15, 1e6),
                             1.0, 0.0, 0.0, 0.0)
    assert math.isnan(ratio) and np.array_equal(nom, nom0)


def test_heading_innovations_wrap_across_180_degrees():
    """A declination near 180 deg (close to a magnetic pole): the measured field's direction flips between +-180
    deg with the noise, and the innovation must wrap, or every other reading looks 360 deg off and is refused."""
    ss = dataclasses.replace(SENSORS, mag_ned=(-0.2, 0.0005, 0.45))     # declination 179.86 deg
    est = Estimator(default_params(ss))
    fl = fly(est, MAN, make_samples(MAN, 40.0, ss, seed=8))
    assert est.estimate.rejected["mag"] == 0
    assert np.all(fl.rms("attitude", SETTLE) < math.radians(1.0))


def test_a_rejected_reading_reports_its_test_ratio():
    est = Estimator(default_params(SENSORS))
    for _, s in make_samples(MAN, 10.0, SENSORS, seed=4):
        est.handle(s)
    assert est.estimate.height_test_ratio < 1.0
    assert not est.fuse_depth(est.t, float(est.estimate.position_ned[2]) + 2.0)
    assert est.estimate.height_test_ratio > 1.0 and est.estimate.rejected["depth"] == 1


def test_innovations_are_measured_minus_predicted_and_the_test_ratio_grows_with_their_square():
    est = Estimator(default_params(SENSORS))
    assert all(math.isnan(v) for inn in est.innovations.values() for v in inn)      # no reading yet
    for _, s in make_samples(MAN, 10.0, SENSORS, seed=4):
        est.handle(s)
    inn = est.innovations
    assert {k: len(v) for k, v in inn.items()} == {"dvl": 3, "position": 2, "depth": 1, "mag": 1}
    assert all(math.isfinite(v) for k, vs in inn.items() for v in vs)
    assert max(abs(v) for v in inn["dvl"]) < 0.1 and abs(inn["depth"][0]) < 0.1      # a filter that tracks
    depth = float(est.estimate.position_ned[2])
    assert not est.fuse_depth(est.t, depth + 2.0)             # refused, and still reported
    assert est.innovations["depth"][0] == pytest.approx(2.0, abs=1e-12)
    ratio = est.estimate.height_test_ratio
    assert not est.fuse_depth(est.t, depth - 4.0)             # a refused reading leaves P as it was
    assert est.innovations["depth"][0] == pytest.approx(-4.0, abs=1e-12)
    assert est.estimate.height_test_ratio == pytest.approx(4.0 * ratio, rel=1e-12)


def test_persistent_disagreement_resets_to_the_sensor():
    """A depth sensor that steps by 1 m and stays there is believed after EK_HGT_TMO (EKF3 does the same)."""
    samples = make_samples(MAN, 30.0, SENSORS, seed=5)
    step = lambda est, t, s: (dataclasses.replace(s, pressure_pa=s.pressure_pa + 9800.0)
                              if isinstance(s, PressureSample) and t >= 15.0 else s)
    est = Estimator(default_params(SENSORS))
    fl = fly(est, MAN, samples, on_sample=step)
    assert est.estimate.rejected["depth"] >= 3
    late = fl.t > 20.0
    assert np.abs(fl.position[late, 2] - fl.truth.position[late, 2] - 1.0).max() < 0.05


# ----------------------------------------------------------------- health flags
def _flags(est_list):
    return {k: np.array([getattr(e, k) for e in est_list])
            for k in ("t", "depth_ok", "velocity_ok", "horiz_pos_ok", "attitude_ok")}


def _fly_recording(params, sensors, duration, seed):
    est = Estimator(params)
    rows = []
    for _, s in make_samples(MAN, duration, sensors, seed=seed):
        est.handle(s)
        if est.aligned and (not rows or rows[-1].t != est.t):
            rows.append(est.estimate)
    return est, _flags(rows), rows


def test_depth_flag_drops_when_pressure_stops_and_recovers():
    ss = dataclasses.replace(SENSORS, stop={"pressure": (20.0, 30.0)})
    _, f, _ = _fly_recording(default_params(ss), ss, 40.0, seed=6)
    t, ok = f["t"], f["depth_ok"]
    assert ok[(t > 2.0) & (t < 20.0)].all()
    assert not ok[(t > 21.1) & (t < 30.0)].any()          # EK_HGT_TMO = 1 s
    assert ok[t > 30.2].all()
    assert f["horiz_pos_ok"][t > 2.0].all()               # nothing else is affected


def test_velocity_and_position_flags_drop_without_aiding_and_recover():
    ss = dataclasses.replace(SENSORS, stop={"dvl": (20.0, 40.0), "position": (20.0, 40.0)})
    _, f, _ = _fly_recording(default_params(ss), ss, 50.0, seed=7)
    t = f["t"]
    for flag in ("velocity_ok", "horiz_pos_ok"):
        assert f[flag][(t > 2.0) & (t < 20.0)].all(), flag
        assert not f[flag][(t > 25.6) & (t < 40.0)].any(), flag      # EK_POS_TMO = 5 s (+ fix latency)
        assert f[flag][t > 41.0].all(), flag
    assert f["depth_ok"][t > 2.0].all() and f["attitude_ok"][t > 2.0].all()


def test_position_flag_drops_when_its_std_grows_past_the_limit():
    """Fixes stop, a (noisier) DVL goes on: dead reckoning is aiding, but the position sigma grows
    (0.14 m at 20 s to 0.28 m at 80 s, measured) past EK_POS_STD_MAX, and shrinks when fixes return."""
    ss = dataclasses.replace(SENSORS, dvl_std=0.1, stop={"position": (20.0, 80.0)})
    params = default_params(ss, EK_POS_STD_MAX=0.22, EK_DVL_M_NSE=0.1)
    _, f, rows = _fly_recording(params, ss, 90.0, seed=8)
    t, ok = f["t"], f["horiz_pos_ok"]
    std = np.array([r.position_std[:2].max() for r in rows])
    assert ok[(t > 10.0) & (t < 20.0)].all()
    late = (t > 60.0) & (t < 80.0)
    assert not ok[late].any() and std[late].min() > 0.22
    assert ok[t > 85.0].all()
    assert f["velocity_ok"][t > 2.0].all()


# ----------------------------------------------------------------- delayed fixes
def test_delayed_fixes_are_fused_at_their_time_of_validity():
    """With 1 s of latency and no DVL, pretending a fix is current biases the track by v * latency."""
    ss = dataclasses.replace(SENSORS, fix_latency=1.0, stop={"dvl": (0.0, 1e9)})
    samples = make_samples(MAN, 90.0, ss, seed=2)
    naive = [(td, dataclasses.replace(s, t=td) if isinstance(s, PositionFix) else s) for td, s in samples]
    proper = np.hypot(*fly(Estimator(default_params(ss)), MAN, samples).rms("position", SETTLE)[0:2])
    wrong = np.hypot(*fly(Estimator(default_params(ss)), MAN, naive).rms("position", SETTLE)[0:2])
    # Measured over seeds 2..6: 0.54..0.72 m against 0.71..0.92 m.
    assert proper < 0.8 and proper < 0.9 * wrong, (proper, wrong)


def test_a_fix_older_than_the_history_is_refused(flight):
    est = Estimator(default_params(SENSORS))
    for _, s in make_samples(MAN, 10.0, SENSORS, seed=9):
        est.handle(s)
    n = est.estimate.rejected["position"]
    assert not est.fuse_position(est.t - 5.0, np.zeros(3), 0.5)
    assert est.estimate.rejected["position"] == n + 1


# ----------------------------------------------------------------- parameters
def test_params_are_valid_and_the_real_store_works():
    names = [d.name for d in PARAMS]
    assert len(names) == len(set(names)) and all(len(n) <= 16 for n in names)
    from autopilot.params.values import Params
    p = Params()
    est = Estimator(p)
    p["EK_PREDICT_HZ"] = 25.0          # a change is picked up through subscribe
    assert est._predict_dt == pytest.approx(0.04)
    for _, s in make_samples(MAN, 3.0, SENSORS, seed=10):
        est.handle(s)
    assert est.aligned and np.isfinite(est.estimate.position_ned).all()


# ----------------------------------------------------------------- IMU rates and fusion decimation
@pytest.mark.parametrize("predict_hz", [50.0, 100.0])
def test_imu_integrated_at_the_loop_rate_is_predicted_one_sample_at_a_time(predict_hz):
    """A 50 Hz IMU (dt = 0.02 s, as a loop-rate integrated sample): each sample is one prediction over its own
    dt, whether that equals the prediction period (50 Hz) or exceeds it (100 Hz), and accuracy holds."""
    ss = dataclasses.replace(SENSORS, imu_hz=50.0)
    est = Estimator(default_params(ss, EK_PREDICT_HZ=predict_hz))
    fl = fly(est, MAN, make_samples(MAN, 60.0, ss, seed=1))
    steps = np.diff(fl.t)
    assert np.allclose(steps[steps < 0.1], 0.02)       # one prediction per sample, none split or merged
    assert np.isclose(fl.t[-1], 60.0)
    pos, vel = fl.rms("position", SETTLE), fl.rms("velocity", SETTLE)
    att = np.degrees(fl.rms("attitude", SETTLE))
    assert pos[2] < 0.01 and np.hypot(pos[0], pos[1]) < 0.25 and vel.max() < 0.02, (pos, vel)
    assert att[0:2].max() < 0.15 and att[2] < 0.5, att
    assert fl.inside_3sigma("attitude", SETTLE).min() > 0.95


def test_fusion_interval_per_sensor_decimates_the_readings(samples):
    """EK_YAW_INTV = 0.1 s takes every fifth 50 Hz compass reading; 0 takes each (one per 50 Hz prediction)."""
    counts = {}
    for interval in (0.0, 0.1):
        est = Estimator(default_params(SENSORS, EK_YAW_INTV=interval))
        fused = []
        fuse_mag = est.fuse_mag
        est.fuse_mag = lambda t, field: fused.append(t) or fuse_mag(t, field)
        for _, s in samples:
            if s.t > 20.0:
                break
            est.handle(s)
        counts[interval] = len(fused)
        assert est._gates["mag"].rejected == 0
    assert 990 <= counts[0.0] <= 1000          # 20 s at 50 Hz, less the alignment
    assert 195 <= counts[0.1] <= 200
