"""Test helper: an analytic truth trajectory and the noisy HAL samples a vehicle flying it would give.

The manoeuvre is a sum of sinusoids in NED position and zyx Euler angles, so every derivative is
exact: body rates omega = T(Theta)^-1 Theta_dot (Fossen (2021) eq. 2.41) and specific force
f = R^T (a_ned - [0, 0, g]) (what an accelerometer measures). The sensors add white noise at
datasheet-like levels (bluerov2_heavy.md), constant IMU biases and the acoustic fix latency; every
random source is a numpy Generator spawned from one seed. This is not a mock of the EKF's inputs: it
is an independent, exact model of them (the simulated plant's sensors are tested on their own).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from autopilot.hal import DvlSample, ImuSample, MagSample, PositionFix, PressureSample

G = 9.80665
P_ATM = 101300.0
PA_PER_M = 9800.0   # ArduSub's conversion, BARO_SPEC_GRAV = 1


@dataclass(frozen=True)
class Manoeuvre:
    """Smooth scripted motion: NED position [m] and zyx Euler angles [rad] as sums of sinusoids.

    Each axis is offset + sum_k a_k sin(w_k t + phase_k), amplitudes [m or rad], frequencies [rad/s].
    The default swims a few metres each way at up to ~0.8 m/s, rolls and pitches by ~8 deg and turns
    through +-70 deg of heading (yaw changes make the accelerometer biases observable).
    """

    offset: tuple = (0.0, 0.0, 3.0, 0.0, 0.0, 0.5)
    terms: tuple = (
        ((8.0, 0.10, 0.0),),                    # north
        ((6.0, 0.07, 0.5),),                    # east
        ((1.5, 0.05, 0.0),),                    # down
        ((0.14, 0.30, 0.0), (0.03, 1.1, 0.2)),  # roll
        ((0.10, 0.23, 1.0),),                   # pitch
        ((1.2, 0.05, 0.0), (0.1, 0.4, 0.3)),    # yaw
    )

    def _series(self, t: np.ndarray, order: int) -> np.ndarray:
        """(6, n): the order-th time derivative of [N, E, D, roll, pitch, yaw] at times t."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.zeros((6, t.size))
        for i, terms in enumerate(self.terms):
            if order == 0:
                out[i] += self.offset[i]
            for a, w, ph in terms:
                arg = w * t + ph
                out[i] += a * w ** order * (np.sin, np.cos, lambda x: -np.sin(x), lambda x: -np.cos(x))[order % 4](arg)
            if order == 0:
                # Start at the offset: subtract the value at t = 0 so the origin is where the vehicle boots.
                out[i] -= sum(a * np.sin(ph) for a, w, ph in terms) if i < 3 else 0.0
        return out

    def state(self, t) -> "TruthPoints":
        """Exact truth at times t (array)."""
        pos_att = self._series(t, 0)
        rates = self._series(t, 1)
        acc = self._series(t, 2)
        phi, theta, psi = pos_att[3:6]
        R = rotation_zyx(phi, theta, psi)                       # (n, 3, 3)
        cphi, sphi, cth, sth = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
        dphi, dth, dpsi = rates[3:6]
        # omega = T^-1(phi, theta) Theta_dot, Fossen (2021) eq. 2.41.
        omega = np.stack((dphi - sth * dpsi,
                          cphi * dth + cth * sphi * dpsi,
                          -sphi * dth + cth * cphi * dpsi), axis=1)
        v_ned = rates[0:3].T
        a_ned = acc[0:3].T
        gravity = np.array([0.0, 0.0, G])
        f_body = np.einsum("nji,nj->ni", R, a_ned - gravity)   # R^T (a - g)
        v_body = np.einsum("nji,nj->ni", R, v_ned)
        return TruthPoints(t=np.atleast_1d(np.asarray(t, dtype=float)), position=pos_att[0:3].T,
                           velocity=v_ned, euler=pos_att[3:6].T, R=R, omega=omega,
                           specific_force=f_body, velocity_body=v_body)


@dataclass(frozen=True)
class TruthPoints:
    """Truth at n times: position, velocity (NED), euler (zyx), R body->NED (n,3,3), omega and specific force (body)."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    euler: np.ndarray
    R: np.ndarray
    omega: np.ndarray
    specific_force: np.ndarray
    velocity_body: np.ndarray


def rotation_zyx(phi, theta, psi) -> np.ndarray:
    """(n, 3, 3) rotation body -> NED, R = Rz(psi) Ry(theta) Rx(phi), Fossen (2021) eq. 2.18."""
    cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
    return np.stack((
        np.stack((cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st), axis=-1),
        np.stack((sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf), axis=-1),
        np.stack((-st, ct * sf, ct * cf), axis=-1)), axis=-2)


@dataclass(frozen=True)
class SensorSet:
    """Rates [Hz] and one-sigma noise of the sensors (defaults after bluerov2_heavy.md)."""

    imu_hz: float = 200.0
    gyro_density: float = 1.75e-4          # rad/s/sqrt(Hz), MPU-9250
    accel_density: float = 2.9e-3          # m/s^2/sqrt(Hz)
    gyro_bias: tuple = (0.01, -0.008, 0.005)      # rad/s (about 0.5 deg/s)
    accel_bias: tuple = (0.05, -0.04, 0.03)       # m/s^2
    pressure_hz: float = 25.0
    pressure_std_pa: float = 20.0          # 0.2 mbar, about 2 mm of water
    dvl_hz: float = 10.0
    dvl_std: float = 0.01                  # m/s per axis
    fix_hz: float = 1.0
    fix_std: float = 0.5                   # m per horizontal axis
    fix_latency: float = 0.5               # s
    mag_hz: float = 50.0
    mag_ned: tuple = (0.2, 0.02, 0.45)     # gauss: declination atan2(0.02, 0.2) = 5.7 deg
    mag_std: float = 0.002                 # gauss per axis
    stop: dict = field(default_factory=dict)   # sensor name -> (t_from, t_to): no samples in that window

    @property
    def declination(self) -> float:
        return float(np.arctan2(self.mag_ned[1], self.mag_ned[0]))


def make_samples(man: Manoeuvre, duration: float, sensors: SensorSet = SensorSet(), seed: int = 0) -> list:
    """Every HAL sample of `duration` seconds, sorted by delivery time (a fix arrives after its latency).

    Returns a list of (delivery_time, sample).
    """
    rngs = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(5)]
    out: list = []

    def times(hz: float, name: str) -> np.ndarray:
        t = np.arange(1, int(np.floor(duration * hz)) + 1) / hz
        if name in sensors.stop:
            a, b = sensors.stop[name]
            t = t[(t < a) | (t >= b)]
        return t

    # IMU: the rate and specific force at mid-interval, so rate * dt is the interval's increment to O(dt^3).
    dt = 1.0 / sensors.imu_hz
    t = times(sensors.imu_hz, "imu")
    tr = man.state(t - 0.5 * dt)
    sg = sensors.gyro_density * np.sqrt(sensors.imu_hz)
    sa = sensors.accel_density * np.sqrt(sensors.imu_hz)
    gyro = tr.omega + np.asarray(sensors.gyro_bias) + rngs[0].normal(0.0, sg, tr.omega.shape)
    accel = tr.specific_force + np.asarray(sensors.accel_bias) + rngs[0].normal(0.0, sa, tr.omega.shape)
    out += [(ti, ImuSample(t=ti, gyro=g, accel=a, dt=dt)) for ti, g, a in zip(t.tolist(), gyro, accel)]

    t = times(sensors.pressure_hz, "pressure")
    depth = man.state(t).position[:, 2]
    press = P_ATM + PA_PER_M * depth + rngs[1].normal(0.0, sensors.pressure_std_pa, t.size)
    out += [(ti, PressureSample(t=ti, pressure_pa=float(p), temperature_c=10.0))
            for ti, p in zip(t.tolist(), press)]

    t = times(sensors.dvl_hz, "dvl")
    vb = man.state(t).velocity_body + rngs[2].normal(0.0, sensors.dvl_std, (t.size, 3))
    out += [(ti, DvlSample(t=ti, velocity=v, altitude_m=5.0, valid=True)) for ti, v in zip(t.tolist(), vb)]

    t = times(sensors.fix_hz, "position")
    pos = man.state(t).position + rngs[3].normal(0.0, sensors.fix_std, (t.size, 3))
    out += [(ti + sensors.fix_latency, PositionFix(t=ti, position_ned=p, std_m=sensors.fix_std))
            for ti, p in zip(t.tolist(), pos)]

    t = times(sensors.mag_hz, "mag")
    R = man.state(t).R
    m = np.einsum("nji,j->ni", R, np.asarray(sensors.mag_ned)) + rngs[4].normal(0.0, sensors.mag_std, (t.size, 3))
    out += [(ti, MagSample(t=ti, field=f)) for ti, f in zip(t.tolist(), m)]

    out.sort(key=lambda item: item[0])
    return out


@dataclass(frozen=True)
class Flight:
    """Estimates and truth side by side at every prediction: (n,) times, (n, 3) arrays."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    euler: np.ndarray
    position_std: np.ndarray
    velocity_std: np.ndarray
    attitude_std: np.ndarray
    gyro_bias: np.ndarray
    accel_bias: np.ndarray
    truth: TruthPoints
    attitude_error: np.ndarray   # (n, 3) rotation vector of R_est R_true^T, NED axes [rad]

    def rms(self, what: str, after: float = 0.0) -> np.ndarray:
        """Per-axis RMS error of 'position', 'velocity' or 'attitude' for t >= after."""
        m = self.t >= after
        err = self.attitude_error if what == "attitude" else getattr(self, what) - getattr(self.truth, what)
        return np.sqrt(np.mean(err[m] ** 2, axis=0))

    def inside_3sigma(self, what: str, after: float = 0.0) -> np.ndarray:
        """Per-axis fraction of time the truth lies inside the estimate's 3-sigma bound."""
        m = self.t >= after
        err = self.attitude_error if what == "attitude" else getattr(self, what) - getattr(self.truth, what)
        std = getattr(self, what + "_std")
        return np.mean(np.abs(err[m]) <= 3.0 * std[m], axis=0)


def fly(estimator, man: Manoeuvre, samples: list, on_sample=None) -> Flight:
    """Feed the samples to the estimator in delivery order; record its estimate after each prediction.

    on_sample(estimator, delivery_t, sample) may return a replacement sample (or None to drop it).
    """
    rows = []
    last_t = None
    for t_del, s in samples:
        if on_sample is not None:
            s = on_sample(estimator, t_del, s)
            if s is None:
                continue
        estimator.handle(s)
        if estimator.aligned and estimator.t != last_t:
            last_t = estimator.t
            rows.append(estimator.estimate)
    t = np.array([e.t for e in rows])
    tr = man.state(t)
    stack = lambda name: np.array([getattr(e, name) for e in rows])
    q = stack("quaternion")
    R_est = _rotation_from_quats(q)
    E = np.einsum("nij,nkj->nik", R_est, tr.R)        # R_est R_true^T = I + S(err)
    att_err = 0.5 * np.stack((E[:, 2, 1] - E[:, 1, 2], E[:, 0, 2] - E[:, 2, 0], E[:, 1, 0] - E[:, 0, 1]), axis=1)
    return Flight(t=t, position=stack("position_ned"), velocity=stack("velocity_ned"), euler=stack("euler"),
                  position_std=stack("position_std"), velocity_std=stack("velocity_std"),
                  attitude_std=stack("attitude_std"), gyro_bias=stack("gyro_bias"),
                  accel_bias=stack("accel_bias"), truth=tr, attitude_error=att_err)


def _rotation_from_quats(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q.T
    return np.stack((
        np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)), axis=-1),
        np.stack((2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)), axis=-1),
        np.stack((2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)), axis=-1)), axis=-2)


def default_params(sensors: SensorSet = SensorSet(), **overrides) -> dict:
    """The estimator's parameter defaults (from its PARAMS) plus the core ones it reads, as a dict."""
    from autopilot.estimator.params import PARAMS
    values = {d.name: d.default for d in PARAMS}
    values["BARO_SPEC_GRAV"] = 1.0
    values["COMPASS_DEC"] = sensors.declination
    values.update(overrides)
    return values
