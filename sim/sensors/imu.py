"""The IMU: gyro and accelerometer in body FRD, white noise plus bias random walk plus turn-on bias.

gyro  = omega + b_g + n_g                                   [rad/s]
accel = f + b_a + n_a,  f = v_dot + omega x v - R^T [0, 0, g]   [m/s^2]
f is the specific force: the body's acceleration relative to the (non-rotating, flat) earth
expressed in body axes, v_dot + omega x v (the derivative of a vector seen from the rotating body
frame, Fossen 2021 ch. 3; here nu_dot[0:3] + nu[3:6] x nu[0:3]) minus gravity in body axes, so a level
vehicle at rest reads (0, 0, -g). R is the body-to-NED rotation of the truth quaternion.

Like ArduPilot's AP_InertialSensor, which hands the EKF delta-angles and delta-velocities accumulated
over its loop, the IMU samples at rate_hz (200 Hz) and delivers at output_rate_hz (50 Hz, the control
loop's) the MEAN of each period's samples, with dt = the period covered. The truth part (omega, f) is
integrated by the plant inside its compiled step at every plant step (sim/_snapshot.integrate_imu, into
`sums`), so Python runs only once per output. Without a plant integrating (SensorSuite.update from a
TrueState) a sample holds the truth at its instant. Output times sit on multiples of the period from
the clock's zero (the first sample after a reset covers a shorter period), so they coincide with the
autopilot's control ticks.
Noise: per rate_hz sample sigma_d = density * sqrt(rate_hz) white noise plus a bias walking by
density * sqrt(1 / rate_hz) (see noise.py), the same numbers in the same order as a 200 Hz stream;
a delivered sample carries their mean over its k samples (white std density * sqrt(output_rate_hz)).
Both are drawn and averaged BLOCK_ROWS outputs at a time with numpy, leaving only the truth-dependent
sums to Python per output.
"""
from __future__ import annotations

import numpy as np

from ..truth import NU, NU_DOT, QUAT, T
from .config import ImuConfig
from .noise import Sensor, discrete_std, random_walk_step_std
from .samples import ImuSample

assert NU == QUAT + 4 and NU_DOT == NU + 6   # _measure unpacks q, nu and nu_dot in one slice


def ned_to_body(qw: float, qx: float, qy: float, qz: float, a: float, b: float, c: float) -> tuple[float, float, float]:
    """R^T (a, b, c): an NED vector in body axes, R the body-to-NED rotation of unit quaternion
    [w, x, y, z] (Fossen 2021 ch. 2, unit quaternions). Scalar maths: cheaper than numpy on 3-vectors."""
    r00 = 1.0 - 2.0 * (qy * qy + qz * qz); r01 = 2.0 * (qx * qy - qw * qz); r02 = 2.0 * (qx * qz + qw * qy)
    r10 = 2.0 * (qx * qy + qw * qz); r11 = 1.0 - 2.0 * (qx * qx + qz * qz); r12 = 2.0 * (qy * qz - qw * qx)
    r20 = 2.0 * (qx * qz - qw * qy); r21 = 2.0 * (qy * qz + qw * qx); r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    return (r00 * a + r10 * b + r20 * c, r01 * a + r11 * b + r21 * c, r02 * a + r12 * b + r22 * c)


BLOCK_ROWS = 256     # outputs (of k rate_hz samples each) whose noise one numpy call draws


class Imu(Sensor):
    """IMU sampling at rate_hz, delivering period means at output_rate_hz, figures in ImuConfig. `gyro_bias` and
    `accel_bias` give the current true biases (turn-on plus random walk) for tests and truth logs.
    `sums` is the integration buffer the plant adds to every step: [omega dt (3), f dt (3), dt]."""
    name = "imu"
    BIAS_FIELDS = {"gyro": 3, "accel": 3}

    def __init__(self, config: ImuConfig, g: float, rng: np.random.Generator):
        super().__init__(config.output_rate_hz)
        self.config, self.g = config, float(g)
        self._dt = 1.0 / config.output_rate_hz
        self._k = config.samples_per_output
        self._sigma_g = discrete_std(config.gyro_noise_density, config.rate_hz)
        self._sigma_a = discrete_std(config.accel_noise_density, config.rate_hz)
        self._walk_g = random_walk_step_std(config.gyro_bias_random_walk, config.rate_hz)
        self._walk_a = random_walk_step_std(config.accel_bias_random_walk, config.rate_hz)
        turn_on = rng.standard_normal(6)
        self._rng = rng
        self._b = ([config.gyro_turn_on_bias_std * x for x in turn_on[:3]]
                   + [config.accel_turn_on_bias_std * x for x in turn_on[3:]])   # the present bias
        self._white_scale = np.repeat((self._sigma_g, self._sigma_a), 3)
        self._walk_scale = np.repeat((self._walk_g, self._walk_a), 3)
        self._bias_rows: list[list[float]] = []     # the bias at the end of each output period
        self._noise_rows: list[list[float]] = []    # mean of bias + white noise over each period
        self._i = BLOCK_ROWS
        self.sums = np.zeros(7)
        self.reset()

    def reset(self) -> None:
        """As Sensor.reset; also drops the partial integration and puts the next output at the clock's zero."""
        super().reset()
        self.sums[:] = 0.0
        self._next_sample = self.due = 0.0     # the output grid starts at t = 0, as the control ticks

    @property
    def gyro_bias(self) -> np.ndarray:
        return np.array(self._b[:3])

    @property
    def accel_bias(self) -> np.ndarray:
        return np.array(self._b[3:])

    def _refill(self) -> None:
        """The next BLOCK_ROWS outputs' noise: per rate_hz sample 12 standard normals (6 white, 6 walk
        steps), b_j = b_j-1 + walk n_j as a running sum (sequential, so exactly the loop it replaces),
        then the mean of bias + white over each output's k samples."""
        k = self._k
        n = self._rng.standard_normal((BLOCK_ROWS * k, 12))
        steps = n[:, 6:] * self._walk_scale
        steps[0] += self._b
        bias = np.cumsum(steps, axis=0)
        self._bias_rows = bias[k - 1::k].tolist()
        self._noise_rows = (n[:, :6] * self._white_scale + bias).reshape(BLOCK_ROWS, k, 6).mean(axis=1).tolist()
        self._i = 0

    def _measure(self, tv, battery, leaking) -> ImuSample:
        sums = self.sums
        if sums[6] > 0.0:         # the plant integrated the truth since the last sample: its period mean
            sx, sy, sz, fx, fy, fz, dt = sums.tolist()
            sums[:] = 0.0
            k = 1.0 / dt
            p, q, r, fx, fy, fz = sx * k, sy * k, sz * k, fx * k, fy * k, fz * k
        else:                     # the truth at this instant
            qw, qx, qy, qz, u, v, w, p, q, r, ud, vd, wd = tv[QUAT:NU_DOT + 3]   # q, nu, nu_dot[:3]: adjacent
            g = self.g  # R^T [0, 0, g] = g times the third row of R (ned_to_body, written out)
            gx, gy, gz = 2.0 * g * (qx * qz - qw * qy), 2.0 * g * (qy * qz + qw * qx), g * (1.0 - 2.0 * (qx * qx + qy * qy))
            # specific force f = v_dot + omega x v - R^T g_ned
            fx, fy, fz = ud + q * w - r * v - gx, vd + r * u - p * w - gy, wd + p * v - q * u - gz
            dt = self._dt
        if self._i >= BLOCK_ROWS:
            self._refill()
        i = self._i
        self._i = i + 1
        self._b = self._bias_rows[i]
        e = self._noise_rows[i]
        gyro = np.array((p + e[0], q + e[1], r + e[2]))
        accel = np.array((fx + e[3], fy + e[4], fz + e[5]))
        return ImuSample(tv[T], gyro, accel, dt)
