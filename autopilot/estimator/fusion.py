"""The estimator's measurement models: depth, DVL velocity, compass heading and delayed acoustic fixes.

These are methods of `Estimator` (ekf.py), kept in a file of their own as ArduPilot keeps EKF3's
AP_NavEKF3_PosVelFusion.cpp and AP_NavEKF3_MagFusion.cpp beside AP_NavEKF3_core.cpp: each forms its
measurement's innovation and Jacobian H against the nominal state (self._p, _v, _q, _R_nb; error-state
layout 0:3 dp, 3:6 dv, 6:9 dtheta, 9:12 db_g, 12:15 db_a, see ekf.py) and changes the filter only through
Estimator._fuse (gate, update, inject), _should_reset and _reset_states. Frames: NED, body FRD; SI units.
"""
from __future__ import annotations

import math

import numpy as np

from autopilot.rotations import euler_from_quat, quat_from_euler, quat_normalize, rotation_from_quat, wrap_pi


class MeasurementFusion:
    """fuse_depth, fuse_dvl, fuse_mag, fuse_position: each returns True if the reading was fused."""

    def fuse_depth(self, t: float, depth: float) -> bool:
        """Depth [m, positive down] from the pressure sensor; measurement h = p_D."""
        if self._fuse("depth", t, self._H_depth, self._r_depth, np.array([depth - self._p[2]])):
            return True
        if self._should_reset("depth", t, self._hgt_tmo):
            self._p[2] = depth
            self._reset_states([2], [self._r_depth[0, 0]])
        return False

    def fuse_dvl(self, t: float, v_body: np.ndarray) -> bool:
        """DVL velocity over ground, body FRD [m/s]; h = R^T v, H = [0, R^T, R^T S(v), 0, 0]."""
        R = self._R_nb
        hx = R.T @ self._v
        H = self._H_dvl
        H[:, 3:6] = R.T                 # the velocity block of the error state
        vx, vy, vz = self._v.tolist()
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
        # R^T S(v): the body velocity's sensitivity to the NED attitude error (R_true^T = R^T (I - S(dtheta))).
        H[:, 6:9] = ((r10 * vz - r20 * vy, r20 * vx - r00 * vz, r00 * vy - r10 * vx),
                     (r11 * vz - r21 * vy, r21 * vx - r01 * vz, r01 * vy - r11 * vx),
                     (r12 * vz - r22 * vy, r22 * vx - r02 * vz, r02 * vy - r12 * vx))
        if self._fuse("dvl", t, H, self._r_dvl, v_body - hx):
            return True
        if self._should_reset("dvl", t, self._pos_tmo):
            self._v[:] = self._R_nb @ v_body
            self._reset_states([3, 4, 5], [self._r_dvl[0, 0]] * 3)
        return False

    def fuse_mag(self, t: float, field: np.ndarray) -> bool:
        """Magnetometer heading: the direction of the measured field rotated into NED by the whole
        estimated attitude, against the declination COMPASS_DEC.

        alpha = atan2(m_E, m_N) with m_ned = R m_body. With R_true = (I + S(dtheta)) R the true field
        is m_ned + dtheta x m_ned, so alpha_true - alpha = dtheta . (m_ned x e_perp) / |m_h|, where e_perp
        is the horizontal unit vector 90 deg right of the field: H = [-(Z/H_h) cos D, -(Z/H_h) sin D, 1].
        The tilt terms matter: with a steep field (inclination ~65 deg) a roll error of 1 deg moves
        a tilt-compensated heading by ~2 deg, and ignoring that correlation makes the filter overconfident.
        """
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = self._R_nb.tolist()
        mx, my, mz = field.tolist()
        # The reading is up to one predict step older than the state: bring it to the state's time by the
        # body rotation since (m_b(now) = m_b(t) - omega x m_b(t) * dtau). Without this, a turn at rate r
        # biases the heading innovation by r * dtau and the filter learns it as gyro bias.
        dtau = self.t - t
        if dtau > 0.0:
            wx, wy, wz = (self._gyro - self._bg).tolist()
            mx, my, mz = (mx - (wy * mz - wz * my) * dtau, my - (wz * mx - wx * mz) * dtau,
                          mz - (wx * my - wy * mx) * dtau)
        mn = r00 * mx + r01 * my + r02 * mz
        me = r10 * mx + r11 * my + r12 * mz
        md = r20 * mx + r21 * my + r22 * mz
        mh = math.hypot(mn, me)
        if mh < 1e-6 * (abs(md) + 1e-12):
            return False   # field vertical in NED: no heading information
        alpha = math.atan2(me, mn)
        H = self._H_yaw
        # The Jacobian is taken at the expected field direction (the declination), not at the measured
        # one: the measured direction carries the very noise that makes up the innovation, and the
        # product of the two would bias the filter (a steady pitch drift, 1.5 deg/min at 2 mG noise).
        k = md / mh
        H[0, 6], H[0, 7], H[0, 8] = -k * self._cos_dec, -k * self._sin_dec, 1.0
        if self._fuse("mag", t, H, self._r_yaw, np.array([wrap_pi(self._declination - alpha)])):
            return True
        if self._should_reset("mag", t, self._pos_tmo):
            roll, pitch, _ = euler_from_quat(self._q)
            self._q = quat_normalize(quat_from_euler(roll, pitch, self._mag_yaw(field, roll, pitch)))
            rotation_from_quat(self._q, self._R_nb)
            self._reset_states([8], [self._r_yaw[0, 0]])
        return False

    def fuse_position(self, t: float, position_ned: np.ndarray, std_m: float) -> bool:
        """Acoustic fix, north and east [m], valid at t (<= now): against the stored position at t."""
        hist_t = self._hist_t
        i = int(np.argmin(np.abs(hist_t - t)))
        if t < hist_t[i] - self._predict_dt or not math.isfinite(hist_t[i]):
            # Older than the history we keep: too late to fuse honestly.
            self._gates["position"].rejected += 1
            self._estimate = None
            return False
        tau = max(0.0, self.t - hist_t[i])
        # The position then, as the present estimate minus the distance the predictions have moved it
        # since: corrections fused after t_fix (the previous fix, say) then count, not only those before.
        p_then = self._p - (self._disp - self._hist_p[i])
        H = self._H_pos
        H[0, 3] = H[1, 4] = -tau
        var = max(std_m, self._pos_nse) ** 2
        R = np.eye(2) * var
        innovation = position_ned[0:2] - p_then[0:2]
        if self._fuse("position", t, H, R, innovation):
            return True
        if self._should_reset("position", t, self._pos_tmo):
            self._p[0:2] += innovation      # keep the motion since t_fix
            self._reset_states([0, 1], [var, var])
        return False
