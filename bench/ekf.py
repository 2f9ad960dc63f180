"""EKF cost on the hot path: microseconds per IMU sample, per prediction and per update of each kind.

Run: .venv/bin/python bench/ekf.py [--seconds 60]
Feeds the analytic manoeuvre of tests/ekf_truth.py (200 Hz IMU, 25 Hz depth, 10 Hz DVL, 1 Hz fixes,
50 Hz compass) and times each call; then the whole filter's cost per simulated second, on that
manoeuvre and on the samples and control ticks recorded from a running GUIDED vehicle (sim.sitl), replayed
into a fresh Estimator (best of 5, process CPU time, so other load on the machine matters less).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
from ekf_truth import Manoeuvre, SensorSet, default_params, make_samples  # noqa: E402

from autopilot.estimator import Estimator  # noqa: E402
from autopilot.hal import ImuSample  # noqa: E402
from sim.sitl import SimulatedVehicle  # noqa: E402


def time_calls(fn, args_list, repeat=3) -> float:
    """Best-of-`repeat` mean microseconds per call of fn(*args) over args_list."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for args in args_list:
            fn(*args)
        best = min(best, (time.perf_counter() - t0) / len(args_list))
    return best * 1e6


def vehicle_replay(seconds: float, repeat: int = 5) -> None:
    """The filter's cost on a real vehicle's data: record what the autopilot feeds its estimator
    (handle and predict_to, in order), then replay it into fresh estimators."""

    v = SimulatedVehicle(seed=0, current=(0.2, 0.0, 0.0), eta=[0, 0, 5, 0, 0, 0])
    est = v.autopilot.estimator
    calls = []
    handle, predict_to = est.handle, est.predict_to

    def recording_handle(sample):
        calls.append(("handle", sample))
        return handle(sample)

    def recording_predict_to(t):
        calls.append(("predict_to", t))
        return predict_to(t)

    est.handle, est.predict_to = recording_handle, recording_predict_to
    v.run(5.0)
    assert v.set_mode("GUIDED").ok and v.arm().ok
    assert v.set_target(position=(5.0, 2.0, 6.0), yaw=0.5).ok
    v.run(seconds - 5.0)
    n_ticks = sum(name == "predict_to" for name, _ in calls)
    values = {name: v.params[name] for name in v.params.names()}
    # The defaults, then every depth and compass reading EKF3's 50 ms sensorIntervalMin lets through.
    for label, overrides in (("defaults", {}), ("EKF3 50 ms intervals", {"EK_HGT_INTV": 0.05, "EK_YAW_INTV": 0.05})):
        best = float("inf")
        for _ in range(repeat):
            fresh = Estimator({**values, **overrides})
            t0 = time.process_time()
            for name, arg in calls:
                getattr(fresh, name)(arg)
            best = min(best, time.process_time() - t0)
        print(f"vehicle replay ({label}): {best / seconds * 1e3:.2f} ms per simulated second "
              f"({len(calls) - n_ticks} samples, {n_ticks} control ticks in {seconds:.0f} s, GUIDED)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated seconds of data")
    args = ap.parse_args()
    ss = SensorSet()
    man = Manoeuvre()
    samples = [s for _, s in make_samples(man, args.seconds, ss, seed=0)]
    warm = Estimator(default_params(ss))   # loads (or compiles) the numba kernels outside the timing
    for s in samples[:len(samples) // 20]:
        warm.handle(s)
    est = Estimator(default_params(ss))

    # Whole filter: every sample through handle(), as the autopilot would.
    t0 = time.perf_counter()
    for s in samples:
        est.handle(s)
    total = time.perf_counter() - t0
    n_imu = sum(isinstance(s, ImuSample) for s in samples)
    print(f"whole filter: {total / args.seconds * 1e3:.2f} ms per simulated second "
          f"({args.seconds / total:.0f}x real time for the EKF alone; {len(samples)} samples, {n_imu} IMU)")

    # Per call, on the aligned filter. Updates are timed against a saved covariance so every call
    # sees the same P (a filter that fused the same reading 1000 times would be a different filter).
    imu = [s for s in samples if isinstance(s, ImuSample)][:2000]
    dt = imu[0].dt
    t_last = est.t
    imu_shifted = [(ImuSample(t=t_last + (k + 1) * dt, gyro=s.gyro, accel=s.accel, dt=dt),)
                   for k, s in enumerate(imu)]
    est._predict_dt = 1e9  # accumulate only: the per-sample cost
    us_imu = min(time_calls(est.handle, imu_shifted[k * 400:(k + 1) * 400], repeat=1) for k in range(5))
    est._read_params()
    n = 500
    us_pred = []
    for k in range(5):
        calls = []
        for j in range(n):
            est._da = [1e-3, -2e-3, 5e-4]
            est._dv = [0.01, 0.02, -0.196]
            est._dt_acc = 0.02
            t1 = time.perf_counter()
            est._predict()
            calls.append(time.perf_counter() - t1)
        us_pred.append(np.median(calls) * 1e6)
    print(f"IMU sample (accumulate only): {us_imu:6.1f} us")
    print(f"predict:                      {min(us_pred):6.1f} us")

    # Updates: readings equal to the filter's own prediction, so each passes its gate and is fused
    # (a rejected reading costs far less and would flatter the figure). Each call starts from the
    # same covariance, so it sees the filter it would see in flight.
    P0 = est._P.copy()
    R = est._R_nb
    readings = {
        "depth": (est.fuse_depth, (est.t, float(est._p[2]))),
        "DVL": (est.fuse_dvl, (est.t, R.T @ est._v)),
        "compass heading": (est.fuse_mag, (est.t, R.T @ np.asarray(ss.mag_ned))),
        "position fix": (est.fuse_position,
                         (est.t, est._hist_p[int(np.argmin(np.abs(est._hist_t - est.t)))].copy(), 0.5)),
    }
    n = 1000
    for name, (fn, a) in readings.items():
        best = float("inf")
        for _ in range(5):
            tot = 0.0
            for _ in range(n):
                est._P = P0.copy()
                t1 = time.perf_counter()
                fused = fn(*a)
                tot += time.perf_counter() - t1
                assert fused, f"{name} reading was not fused"
            best = min(best, tot / n)
        print(f"update {name + ':':22s} {best * 1e6:6.1f} us")
    est._estimate = None
    t1 = time.perf_counter()
    for _ in range(n):
        est._estimate = None
        est.estimate
    print(f"estimate snapshot:            {(time.perf_counter() - t1) / n * 1e6:6.1f} us")
    vehicle_replay(args.seconds)


if __name__ == "__main__":
    main()
