"""The navigation filter: a 15-state error-state EKF in the manner of ArduPilot's EKF3.

Nominal state (kept outside the filter): position p and velocity v (NED) [m, m/s], attitude
quaternion q (body FRD -> NED), gyro bias b_g [rad/s] and accelerometer bias b_a [m/s^2] (body).
Error state (x and its covariance P, 15 elements):
    0:3 dp, 3:6 dv, 6:9 dtheta (attitude error about the NED axes: R_true = (I + S(dtheta)) R),
    9:12 db_g, 12:15 db_a.
Why an error state: the attitude error is a minimal 3-vector, so P has no singular quaternion-norm
direction and the update is a multiplicative correction q <- Exp(dtheta) (x) q (Sola (2017) sec. 7,
"global angular error"). After every update the error is injected into the nominal state and x is
reset to zero (the reset Jacobian I - S(dtheta/2) is taken as I: dtheta is small).

Prediction: IMU delta angles and velocities are accumulated between predictions with first-order
coning/sculling terms (as EKF3 does when it down-samples the IMU), and the filter predicts at
EK_PREDICT_HZ. Updates, each gated (EKF3 test ratio = innovation^2 / (gate^2 * innovation variance)):
depth from pressure, DVL body velocity, delayed acoustic position fixes (north, east), and a
magnetometer heading (EKF3's yaw fusion); their measurement models are fusion.py. The update is
filterpy's ExtendedKalmanFilter.update (Joseph form), compiled with the gate and the injection into one kernel
(kernels.gated_update); P's prediction is filterpy's ExtendedKalmanFilter.predict, P = F P F^T + Q, with the
state prediction left out (x is always zero: each correction goes straight into the nominal state). Both are
held equal to filterpy by tests/test_ekf.py. The vehicle does not import filterpy: its package __init__ loads
every filter and filterpy.stats, and so scipy.stats, a third of rov-vehicle's start-up (bench/startup.py), for
one matrix product a prediction.
A measurement waits for the next prediction and is fused against the state at that time (EKF3 likewise
fuses the buffered sample nearest its fusion horizon); as in EKF3 (sensorIntervalMin_ms) a sensor is sampled
at most every EK_*_INTV seconds (depth and compass 0.1 s by default: a 50 Hz compass costs 10 updates a
second, not 50).

Delayed fixes: the filter keeps a short history of the displacement its predictions integrated. The
innovation is formed against the position at the fix's time of validity t_fix (the present position
less the displacement since t_fix, so that corrections made after t_fix are kept), and mapped to
the present through the linearised error propagation dp(t_fix) = dp(now) - tau dv(now), tau = now - t_fix,
i.e. H = [I, -tau I, 0, 0, 0] (the "propagate the innovation" method; exact for the velocity error,
which dominates, and it ignores the attitude and bias error growth over tau, below a second).
"""
from __future__ import annotations

import math

import numpy as np

from autopilot.estimator.estimate import Estimate
from autopilot.estimator.fusion import MeasurementFusion
from autopilot.estimator.kernels import condition_P, gated_update, predict_nominal
from autopilot.rotations import euler_from_quat, quat_from_euler, quat_normalize, rotation_from_quat, wrap_pi
from autopilot.hal import (BatterySample, DvlSample, ImuSample, LeakSample, MagSample, PositionFix,
                           PressureSample)

WATER_PA_PER_M = 9800.0      # Pa per metre of fresh water, ArduSub's AP_Baro conversion
EKF3_TARGET_DT = 0.01        # [s]: the step over which EKF3's *_P_NSE figures are defined (see params.py)

N_STATES = 15
_P, _V, _TH, _BG, _BA = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15)

# Initial one-sigma uncertainties at alignment (EKF3's InitialGyroBiasUncertainty is 2.5 deg/s).
_INIT_VEL_STD = 0.5                   # [m/s]: the vehicle may be drifting at boot
_INIT_TILT_STD = math.radians(2.0)    # [rad]: from a few accelerometer samples
_INIT_YAW_STD = math.radians(10.0)    # [rad]: from the first magnetometer reading
_NO_MAG_YAW_STD = math.radians(90.0)  # [rad]: aligned without a compass, heading unknown
_INIT_GBIAS_STD = math.radians(2.5)   # [rad/s]
_INIT_ABIAS_STD = 0.2                 # [m/s^2]
_INIT_DEPTH_STD = 1.0                 # [m]: before any pressure reading
_ALIGN_MIN_IMU_S = 0.1                # [s] of accelerometer data averaged for roll and pitch
_ALIGN_MAG_WAIT_S = 2.0               # [s] of IMU data to wait for a magnetometer before aligning without
_HISTORY_S = 3.0                      # [s] of position history kept for delayed fixes
_INTERVAL_MARGIN = 1e-6              # [s] taken off each minimum fusion interval: sample times carry rounding
_RESET_MIN_REJECTS = 3                # consecutive rejections (over a timeout) before a reset to the sensor
# Health thresholds on one sigma.
_TILT_STD_OK = math.radians(5.0)
_YAW_STD_OK = math.radians(15.0)
_VEL_STD_OK = 0.5                     # [m/s]
# Variance clamps keep P positive-definite and bounded (EKF3's ConstrainVariances).
_VAR_MIN = 1e-12
_VAR_MAX = np.array([1e6] * 3 + [1e3] * 3 + [10.0] * 3 + [0.1] * 3 + [10.0] * 3)

SENSORS = ("dvl", "position", "depth", "mag")
INNOVATION_SIZES = {"dvl": 3, "position": 2, "depth": 1, "mag": 1}   # body FRD velocity, N E, down, heading


def _all_finite(a: np.ndarray) -> bool:
    """True if every element of the small float array a is finite. On 3-vectors, plain floats cost a
    quarter of np.isfinite(a).all() (a ufunc, a temporary and a reduction), 60 readings a second."""
    return all(map(math.isfinite, a.tolist()))


class _Gate:
    """Bookkeeping for one aiding sensor: last test ratio, rejections, last fusion and the rejection streak."""

    __slots__ = ("ratio", "innovation", "rejected", "last_fused_t", "streak", "streak_since", "taken_t")

    def __init__(self, size: int) -> None:
        self.ratio = 0.0
        self.innovation = (math.nan,) * size     # the last reading's measured - predicted, fused or not
        self.rejected = 0
        self.last_fused_t = -math.inf
        self.streak = 0
        self.streak_since = 0.0
        self.taken_t = -math.inf     # sample time of the last reading taken for fusion


class Estimator(MeasurementFusion):
    """EKF navigation filter fed by HAL samples.

    params: anything with `params["NAME"]` reads (the autopilot's Params; a dict in tests) holding
    the definitions in autopilot/estimator/params.py and BARO_SPEC_GRAV. Values are read at
    construction and again whenever Params reports a change (subscribe), never on the hot path.
    """

    def __init__(self, params) -> None:
        self._params = params
        self._F = np.eye(N_STATES)          # its dt, -S(R f dt) and -R dt blocks are rewritten every prediction
        self._Q = np.zeros((N_STATES, N_STATES))
        self._FP = np.empty((N_STATES, N_STATES))   # F P, the prediction's scratch
        self._P = np.eye(N_STATES)          # the error state's covariance (updated in place by the kernels)
        self._R_nb = np.eye(3)          # rotation body -> NED of the nominal attitude
        self._H_depth = np.zeros((1, N_STATES))
        self._H_depth[0, 2] = 1.0
        self._H_dvl = np.zeros((3, N_STATES))
        self._H_pos = np.zeros((2, N_STATES))
        self._H_pos[0, 0] = self._H_pos[1, 1] = 1.0
        self._H_yaw = np.zeros((1, N_STATES))
        self._read_params()
        if hasattr(params, "subscribe"):
            params.subscribe(self._on_param_change)
        self.reset()

    # ----------------------------------------------------------------- configuration
    def _read_params(self) -> None:
        p = self._params
        self._predict_dt = 1.0 / float(p["EK_PREDICT_HZ"])
        # Continuous-time process noise rates [unit^2 / s]; see params.py for the EKF3 scaling.
        sg, sa = float(p["EK3_GYRO_P_NSE"]), float(p["EK3_ACC_P_NSE"])
        sbg, sba = float(p["EK3_GBIAS_P_NSE"]), float(p["EK3_ABIAS_P_NSE"])
        self._q_rate = EKF3_TARGET_DT * np.array(
            [0.0] * 3 + [sa * sa] * 3 + [sg * sg] * 3 + [sbg * sbg] * 3 + [sba * sba] * 3)
        self._r_depth = np.array([[float(p["EK3_ALT_M_NSE"]) ** 2]])
        self._r_dvl = np.eye(3) * float(p["EK_DVL_M_NSE"]) ** 2
        self._pos_nse = float(p["EK3_POSNE_M_NSE"])
        self._r_yaw = np.array([[float(p["EK3_YAW_M_NSE"]) ** 2]])
        self._gate2 = {  # (gate in sigmas)^2, EKF3: MAX(0.01 * GATE, 1)
            "dvl": max(0.01 * float(p["EK3_VEL_I_GATE"]), 1.0) ** 2,
            "position": max(0.01 * float(p["EK3_POS_I_GATE"]), 1.0) ** 2,
            "depth": max(0.01 * float(p["EK3_HGT_I_GATE"]), 1.0) ** 2,
            "mag": max(0.01 * float(p["EK3_YAW_I_GATE"]), 1.0) ** 2,
        }
        self._pos_std_max = float(p["EK_POS_STD_MAX"])
        self._pos_tmo = float(p["EK_POS_TMO"])
        self._hgt_tmo = float(p["EK_HGT_TMO"])
        self._gnd_press = float(p["BARO1_GND_PRESS"])
        self._pa_per_m = WATER_PA_PER_M * float(p["BARO_SPEC_GRAV"])
        # Minimum time between fused readings per sensor (EKF3's sensorIntervalMin_ms, one figure per sensor).
        self._min_interval = {kind: float(p[name]) - _INTERVAL_MARGIN for kind, name in
                              (("depth", "EK_HGT_INTV"), ("dvl", "EK_DVL_INTV"), ("mag", "EK_YAW_INTV"))}
        self._declination = float(p["COMPASS_DEC"])
        self._cos_dec, self._sin_dec = math.cos(self._declination), math.sin(self._declination)
        n_hist = max(8, int(math.ceil(_HISTORY_S / self._predict_dt)) + 2)
        if getattr(self, "_hist_t", None) is None or len(self._hist_t) != n_hist:
            self._hist_t = np.full(n_hist, -math.inf)
            self._hist_p = np.zeros((n_hist, 3))
            self._hist_i = 0

    def _on_param_change(self, name: str, value) -> None:
        if name.startswith(("EK", "BARO", "COMPASS")):
            self._read_params()

    def reset(self) -> None:
        """Back to unaligned: the next IMU and magnetometer samples align the filter afresh."""
        self.aligned = False
        self.t = 0.0
        # Nominal p, v, b_g, b_a in the error state's layout (6:9 unused, kept zero) so that the
        # injection of an update is one vector add; the named arrays are views into it.
        self._nom = np.zeros(N_STATES)
        self._p, self._v = self._nom[_P], self._nom[_V]
        self._bg, self._ba = self._nom[_BG], self._nom[_BA]
        self._q = (1.0, 0.0, 0.0, 0.0)
        rotation_from_quat(self._q, self._R_nb)
        self._disp = np.zeros(3)        # displacement integrated by the predictions alone (fix history)
        self._P = np.eye(N_STATES)
        self._gyro = np.zeros(3)        # latest raw gyro, for omega_body
        self._clear_delta()
        self._align_f = [0.0, 0.0, 0.0, 0.0]   # summed specific force * dt, and the time summed
        self._align_imu_s = 0.0
        self._mag_field: np.ndarray | None = None
        self._pending: dict[str, object] = {}
        self._gates = {name: _Gate(INNOVATION_SIZES[name]) for name in SENSORS}
        self._hist_t.fill(-math.inf)
        self._estimate: Estimate | None = None

    def _clear_delta(self) -> None:
        # Delta angle / velocity accumulated since the last prediction, in the body frame at its start.
        self._da = [0.0, 0.0, 0.0]
        self._dv = [0.0, 0.0, 0.0]
        self._dt_acc = 0.0
        self._t_imu = self.t

    # ----------------------------------------------------------------- inputs
    def handle(self, sample) -> None:
        """Consume one HAL sample (in time order). Battery and leak samples are ignored.

        Raises TypeError for anything that is not a HAL sample and ValueError for a non-finite or
        inconsistent reading; either way the filter is unchanged.
        """
        kind = type(sample)
        if kind is ImuSample:
            self._on_imu(sample)
        elif kind is PressureSample:
            p = float(sample.pressure_pa)
            if not math.isfinite(p):
                raise ValueError(f"pressure {p!r} Pa is not finite")
            self._take("depth", (float(sample.t), (p - self._gnd_press) / self._pa_per_m))
        elif kind is DvlSample:
            if sample.valid:   # no bottom lock: nothing to fuse
                v = np.asarray(sample.velocity, dtype=float)
                if v.shape != (3,) or not _all_finite(v):
                    raise ValueError(f"DVL velocity {sample.velocity!r} is not a finite 3-vector")
                self._take("dvl", (float(sample.t), v))
        elif kind is PositionFix:
            ned = np.asarray(sample.position_ned, dtype=float)
            std = float(sample.std_m)
            if ned.shape != (3,) or not _all_finite(ned) or not std >= 0.0:
                raise ValueError(f"position fix {sample.position_ned!r} std {sample.std_m!r} is not valid")
            self._pending["position"] = (float(sample.t), ned, std)
        elif kind is MagSample:
            m = np.asarray(sample.field, dtype=float)
            if m.shape != (3,) or not _all_finite(m) or not (m[0] != 0.0 or m[1] != 0.0):
                raise ValueError(f"magnetic field {sample.field!r} is not a finite 3-vector")
            self._mag_field = m
            self._take("mag", (float(sample.t), m))
        elif kind is BatterySample or kind is LeakSample:
            return
        else:
            raise TypeError(f"Estimator.handle: not a HAL sensor sample: {sample!r}")

    def _take(self, kind: str, item: tuple) -> None:
        """Keep a reading for the next prediction. Like EKF3 (sensorIntervalMin_ms), a sensor's readings
        are taken at most every EK_*_INTV seconds; those arriving sooner are dropped, not queued."""
        gate = self._gates[kind]
        if item[0] - gate.taken_t >= self._min_interval[kind]:
            gate.taken_t = item[0]
            self._pending[kind] = item

    def _on_imu(self, s: ImuSample) -> None:
        gx, gy, gz = s.gyro.tolist()
        fx, fy, fz = s.accel.tolist()
        dt = float(s.dt)
        if not (0.0 < dt < 1.0 and math.isfinite(gx + gy + gz + fx + fy + fz)):
            raise ValueError(f"IMU sample at t={s.t!r} is not finite or has a bad dt {s.dt!r}")
        self._gyro = s.gyro
        if not self.aligned:
            a = self._align_f
            a[0] += fx * dt
            a[1] += fy * dt
            a[2] += fz * dt
            a[3] += dt
            self.t = float(s.t)
            self._t_imu = self.t
            self._try_align()
            return
        # First-order coning / sculling (Savage (1998); EKF3 readIMUData): the new increments are rotated
        # into the frame at the start of the accumulation by the angle accumulated so far (plus half the new).
        tx, ty, tz = gx * dt, gy * dt, gz * dt
        vx, vy, vz = fx * dt, fy * dt, fz * dt
        da, dv = self._da, self._dv
        ax, ay, az = da[0] + 0.5 * tx, da[1] + 0.5 * ty, da[2] + 0.5 * tz
        dv[0] += vx + ay * vz - az * vy
        dv[1] += vy + az * vx - ax * vz
        dv[2] += vz + ax * vy - ay * vx
        bx, by, bz = da
        da[0] += tx + 0.5 * (by * tz - bz * ty)
        da[1] += ty + 0.5 * (bz * tx - bx * tz)
        da[2] += tz + 0.5 * (bx * ty - by * tx)
        self._dt_acc += dt
        self._t_imu = float(s.t)
        if self._dt_acc >= self._predict_dt - 1e-9:
            self._predict()
            self._fuse_pending()

    def predict_to(self, t: float) -> Estimate:
        """Fold every IMU sample received up to t into a prediction now (even a short one), fuse the
        waiting measurements and return the estimate. The filter cannot predict past its last IMU sample."""
        if self.aligned and self._dt_acc > 0.0 and self._t_imu <= t + 1e-9:
            self._predict()
            self._fuse_pending()
        return self.estimate

    # ----------------------------------------------------------------- alignment
    def _try_align(self) -> None:
        fx, fy, fz, tsum = self._align_f
        if tsum < _ALIGN_MIN_IMU_S or (self._mag_field is None and tsum < _ALIGN_MAG_WAIT_S):
            return
        # At rest the specific force is R^T [0, 0, -g]: roll and pitch follow (Fossen (2021) eq. 14.27 style).
        roll = math.atan2(-fy, -fz)
        pitch = math.atan2(fx, math.hypot(fy, fz))
        if self._mag_field is not None:
            yaw, yaw_std = self._mag_yaw(self._mag_field, roll, pitch), _INIT_YAW_STD
        else:
            yaw, yaw_std = 0.0, _NO_MAG_YAW_STD
        self._q = quat_normalize(quat_from_euler(roll, pitch, yaw))
        rotation_from_quat(self._q, self._R_nb)
        p_var = self._pos_nse ** 2   # the boot place is the origin, known to the fix noise
        std = np.array([math.sqrt(p_var)] * 2 + [_INIT_DEPTH_STD] + [_INIT_VEL_STD] * 3
                       + [_INIT_TILT_STD] * 2 + [yaw_std] + [_INIT_GBIAS_STD] * 3 + [_INIT_ABIAS_STD] * 3)
        self._P = np.diag(std * std)
        depth = self._pending.pop("depth", None)
        if depth is not None:
            self._p[2] = depth[1]
            self._P[2, 2] = self._r_depth[0, 0]
        fix = self._pending.pop("position", None)
        if fix is not None:
            self._p[0:2] = fix[1][0:2]
            self._P[0, 0] = self._P[1, 1] = max(fix[2], self._pos_nse) ** 2
        self._pending.pop("mag", None)
        self.aligned = True
        self._clear_delta()
        self._record_history()
        self._estimate = None

    def _mag_yaw(self, m: np.ndarray, roll: float, pitch: float) -> float:
        """Heading [rad] from a body-frame field and the given roll and pitch (tilt compensation).

        Levelling the field, m_l = Ry(pitch) Rx(roll) m, gives m_l = Rz(-yaw) [H cos D, H sin D, Z],
        so yaw = D - atan2(m_l,y, m_l,x) with D the declination COMPASS_DEC.
        """
        mx, my, mz = m.tolist()
        cr, sr = math.cos(roll), math.sin(roll)
        cp, sp = math.cos(pitch), math.sin(pitch)
        lx = cp * mx + sp * (sr * my + cr * mz)
        ly = cr * my - sr * mz
        return wrap_pi(self._declination - math.atan2(ly, lx))

    # ----------------------------------------------------------------- prediction
    def _predict(self) -> None:
        # The nominal strapdown step, F and Q in one numba kernel (kernels.py); then P = F P F^T + Q, as
        # filterpy's ExtendedKalmanFilter.predict (held equal to it by tests/test_ekf.py).
        dax, day, daz = self._da
        dvx, dvy, dvz = self._dv
        qw, qx, qy, qz = self._q
        self._q = predict_nominal(self._nom, self._R_nb, self._disp, self._F, self._Q, self._q_rate,
                                  qw, qx, qy, qz, dax, day, daz, dvx, dvy, dvz, self._dt_acc)
        np.matmul(self._F, self._P, out=self._FP)
        np.matmul(self._FP, self._F.T, out=self._P)
        self._P += self._Q
        condition_P(self._P, _VAR_MIN, _VAR_MAX, True)
        self.t = self._t_imu
        self._clear_delta()
        self._record_history()
        self._estimate = None

    def _record_history(self) -> None:
        i = self._hist_i
        self._hist_t[i] = self.t
        self._hist_p[i] = self._disp
        self._hist_i = (i + 1) % len(self._hist_t)

    # ----------------------------------------------------------------- updates
    def _fuse_pending(self) -> None:
        pending = self._pending
        if not pending:
            return
        for kind in ("depth", "dvl", "mag", "position"):
            item = pending.get(kind)
            if item is None:
                continue
            del pending[kind]
            getattr(self, "fuse_" + kind)(*item)

    def _fuse(self, kind: str, t: float, H: np.ndarray, R: np.ndarray, innovation: np.ndarray) -> bool:
        """Gate, then update and inject the error (kernels.gated_update, filterpy's update compiled). True if
        fused."""
        gate = self._gates[kind]
        qw, qx, qy, qz = self._q
        ratio, qw, qx, qy, qz = gated_update(self._nom, self._P, self._R_nb, H, R, innovation,
                                             self._gate2[kind], _VAR_MIN, _VAR_MAX, qw, qx, qy, qz)
        gate.ratio = ratio
        gate.innovation = tuple(innovation.tolist())
        self._estimate = None
        if not ratio <= 1.0:
            if gate.last_fused_t > -math.inf:   # a first reading that disagrees initialises instead
                gate.rejected += 1
            if gate.streak == 0:
                gate.streak_since = t
            gate.streak += 1
            return False
        self._q = (qw, qx, qy, qz)
        gate.streak = 0
        gate.last_fused_t = self.t
        return True

    def _reset_states(self, idx, variances) -> None:
        """After a sensor has been refused for too long: trust it (EKF3 resets to GPS / baro the same way)."""
        P = self._P
        P[idx, :] = 0.0
        P[:, idx] = 0.0
        P[idx, idx] = variances
        self._estimate = None

    def _should_reset(self, kind: str, t: float, timeout: float) -> bool:
        g = self._gates[kind]
        never_fused = g.last_fused_t == -math.inf   # the first reading initialises (EKF3 does the same)
        if never_fused or (g.streak >= _RESET_MIN_REJECTS and t - g.streak_since >= timeout):
            g.streak = 0
            g.last_fused_t = self.t
            return True
        return False

    # ----------------------------------------------------------------- output
    @property
    def estimate(self) -> Estimate:
        """The current estimate (cached until the state changes)."""
        if self._estimate is None:
            self._estimate = self._build_estimate()
        return self._estimate

    @property
    def innovations(self) -> dict[str, tuple]:
        """Each aiding sensor's last innovation, measured - predicted, whether it passed its gate or not (nan
        before its first reading): "dvl" body FRD velocity [m/s], "position" north, east [m], "depth" down [m],
        "mag" heading [rad] (EKF3's NKF3/XKF3 innovations; the test ratios say how they compare with the gates)."""
        return {k: g.innovation for k, g in self._gates.items()}

    @property
    def innovation_values(self) -> tuple:
        """innovations' values back to back: dvl (3), position (2), depth, mag (the telemetry's innovations topic)."""
        g = self._gates
        return g["dvl"].innovation + g["position"].innovation + g["depth"].innovation + g["mag"].innovation

    @property
    def rejected(self) -> dict[str, int]:
        return {k: g.rejected for k, g in self._gates.items()}

    def _build_estimate(self) -> Estimate:
        # One fresh buffer for the state and one for the sigmas, handed out as slices (building eleven small
        # arrays one by one cost about three times as much, 50 times a second); what a control tick does not
        # read (body velocity, biases, sigmas, counts) the Estimate derives on access. Each snapshot owns its
        # data (the buffers are new), and the slices do not overlap.
        std = np.sqrt(self._P.ravel()[::N_STATES + 1])
        s = std.tolist()
        px, py, pz, vx, vy, vz, _, _, _, bgx, bgy, bgz, bax, bay, baz = self._nom.tolist()
        gx, gy, gz = self._gyro.tolist()
        q = self._q
        roll, pitch, yaw = euler_from_quat(q)
        buf = np.array((px, py, pz, vx, vy, vz, q[0], q[1], q[2], q[3], roll, pitch, yaw,
                        gx - bgx, gy - bgy, gz - bgz, bgx, bgy, bgz, bax, bay, baz))
        gates = self._gates
        dvl, pos, depth, mag = gates["dvl"], gates["position"], gates["depth"], gates["mag"]
        t = self.t
        ok = self.aligned
        att_ok = ok and s[6] < _TILT_STD_OK and s[7] < _TILT_STD_OK and s[8] < _YAW_STD_OK
        aided = ok and t - max(dvl.last_fused_t, pos.last_fused_t) <= self._pos_tmo
        return Estimate(
            t=t,
            position_ned=buf[0:3],
            velocity_ned=buf[3:6],
            quaternion=buf[6:10],
            euler=buf[10:13],
            omega_body=buf[13:16],
            attitude_ok=att_ok,
            velocity_ok=aided and max(s[3], s[4], s[5]) < _VEL_STD_OK,
            depth_ok=ok and t - depth.last_fused_t <= self._hgt_tmo,
            horiz_pos_ok=aided and max(s[0], s[1]) < self._pos_std_max,
            velocity_test_ratio=dvl.ratio,
            position_test_ratio=pos.ratio,
            height_test_ratio=depth.ratio,
            mag_test_ratio=mag.ratio,
            biases=buf[16:22],
            std=std,
            rejected_counts=(dvl.rejected, pos.rejected, depth.rejected, mag.rejected),
        )
