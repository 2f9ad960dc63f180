"""The six-DOF controller: estimate + set-point -> body wrench tau = [X, Y, Z, K, M, N] [N, N m], body FRD.

Two structures (CTL_STRUCTURE):
  0 single loop, one PID per DOF as in the seed's Fig. 5: a_k = PID_k(e_k), with D on the measured rate.
  1 cascade as ArduSub: position P -> velocity PID (AC_PosControl), angle P -> rate PID (AC_AttitudeControl).
Errors: position errors are formed in NED and rotated into the body frame, e_b = R(q)^T (p_ref - p)
(Fossen 2021 eq. 2.18); Euler-angle errors (yaw wrapped to +-pi) are mapped to body axes with
T(phi, theta)^-1 (Fossen 2021 eq. 2.41), so a body-rate loop can act on them.
Every loop outputs an acceleration; tau_k = M_kk a_k with the nominal inertia (incl. added mass) of the frame,
plus feed-forward: M_kk a_ref (in a_k), the nominal damping D(v_ref) v_ref (CTL_FF_DAMP), and the nominal
restoring forces g(eta) (CTL_RESTORE, Fossen 2021 eq. 4.6) on the DOFs that are held. Manual axes add
manual_k * the allocator's capability along DOF k. DOFs the frame cannot actuate are left alone.
Anti-windup: before each update the controller reads back what the allocator delivered for the previous tau and
tells each PID the fraction of its output that reached the water (back-calculation, pid.py).
Gains and their derivation: params.py. Units: SI, radians; frames NED and body FRD.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from autopilot.control.allocation import DOF_NAMES
from autopilot.control.pid import PID
from autopilot.control.setpoint import _NAN6

_TRANS_AXES = ("X", "Y", "Z")
_ROT_AXES = ("RLL", "PIT", "YAW")
_ROT_RATE_MAX = ("ATC_RATE_R_MAX", "ATC_RATE_P_MAX", "ATC_RATE_Y_MAX")
_ZERO3 = (0.0, 0.0, 0.0)


def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class ControlOutputs:
    """Telemetry of the last update, per DOF [x, y, z, roll, pitch, yaw] (6-arrays).

    target: NED position [m] / velocity [m/s] target, attitude [rad] / body-rate [rad/s] target, nan if free.
    error: position error rotated into the body frame [m] and attitude error on body axes [rad]
      (equal to setpoint - measurement when the vehicle is level and, for x and y, facing north).
    p, i, d, ff: the force-producing PID's terms as wrench [N, N m]; tau: the wrench asked for (incl. manual).
    error, p, i, d, ff are nan for DOFs whose loop is idle.
    """
    target: np.ndarray
    error: np.ndarray
    p: np.ndarray
    i: np.ndarray
    d: np.ndarray
    ff: np.ndarray
    tau: np.ndarray


class Controller:
    """Six-DOF controller over an Allocator's nominal frame; reads its gains from `params` (cached)."""

    def __init__(self, params, allocator):
        self.params = params
        self.allocator = allocator
        frame = allocator.frame
        self._M = frame.M_diag.tolist()
        self._D_lin = frame.D_lin.tolist()
        self._D_quad = frame.D_quad.tolist()
        self._W = frame.W
        self._free = [name in allocator.uncontrollable for name in DOF_NAMES]
        self._limits = allocator.axis_limits.tolist()
        self.single = [PID() for _ in range(6)]
        self.inner = [PID() for _ in range(6)]
        self._active = [False] * 6
        self._target = [math.nan] * 6
        self._error = [0.0] * 6
        self._ff = [0.0] * 6
        self._tau = (0.0,) * 6
        self._load()
        self._dirty = False
        subscribe = getattr(params, "subscribe", None)
        if subscribe is not None:
            subscribe(self._on_param)

    # ----- parameters --------------------------------------------------------------------------------
    def _on_param(self, name: str, value) -> None:
        self._dirty = True

    def _load(self) -> None:
        p = self.params
        self.structure = int(p["CTL_STRUCTURE"])
        self.restore = bool(p["CTL_RESTORE"])
        self.ff_damp = bool(p["CTL_FF_DAMP"])
        self.net_weight = float(p["CTL_NET_WEIGHT"])
        self.bg = float(p["CTL_BG"])
        for k, axis in enumerate(_TRANS_AXES + _ROT_AXES):
            a_max = self._limits[k] / self._M[k]
            self.single[k].set_gains(p[f"CTL_{axis}_P"], p[f"CTL_{axis}_I"], p[f"CTL_{axis}_D"],
                                     p[f"CTL_{axis}_IMAX"], a_max, p[f"CTL_{axis}_FLTD"])
            prefix = ("PSC_VELZ" if axis == "Z" else "PSC_VELXY") if k < 3 else f"ATC_RAT_{axis}"
            self.inner[k].set_gains(p[f"{prefix}_P"], p[f"{prefix}_I"], p[f"{prefix}_D"],
                                    p[f"{prefix}_IMAX"], a_max, p[f"{prefix}_FLTD"])
        self.kp_pos = (p["PSC_POSXY_P"], p["PSC_POSXY_P"], p["PSC_POSZ_P"])
        self.kp_ang = (p["ATC_ANG_RLL_P"], p["ATC_ANG_PIT_P"], p["ATC_ANG_YAW_P"])
        self.vel_xy_max = p["CTL_VELXY_MAX"] or math.inf
        self.vel_z_max = p["CTL_VELZ_MAX"] or math.inf
        self.rate_max = tuple(math.radians(p[n]) or math.inf for n in _ROT_RATE_MAX)

    @property
    def pids(self) -> list[PID]:
        """The six force-producing PIDs of the selected structure."""
        return self.single if self.structure == 0 else self.inner

    # ----- the control law --------------------------------------------------------------------------
    def update(self, dt: float, estimate, setpoint) -> np.ndarray:
        """One tick: dt [s] since the last, the estimate (NED / body FRD) and the Setpoint -> tau (6)."""
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ValueError(f"controller dt must be a positive number of seconds, got {dt}")
        if self._dirty:
            self._dirty = False
            self._load()
        pids = self.pids
        self._anti_windup(pids)
        qw, qx, qy, qz = estimate.quaternion.tolist()
        # R(q) body -> NED, Fossen 2021 eq. 2.72.
        r00 = 1 - 2 * (qy * qy + qz * qz); r01 = 2 * (qx * qy - qw * qz); r02 = 2 * (qx * qz + qw * qy)
        r10 = 2 * (qx * qy + qw * qz); r11 = 1 - 2 * (qx * qx + qz * qz); r12 = 2 * (qy * qz - qw * qx)
        r20 = 2 * (qx * qz - qw * qy); r21 = 2 * (qy * qz + qw * qx); r22 = 1 - 2 * (qx * qx + qy * qy)

        def to_body(v):   # R^T v
            a, b, c = v
            return (r00 * a + r10 * b + r20 * c, r01 * a + r11 * b + r21 * c, r02 * a + r12 * b + r22 * c)

        # Per-tick state and constants as locals: in this hot path an attribute lookup costs as much as the
        # arithmetic it feeds.
        tau = [0.0] * 6
        target, error, ffs, active, free = self._target, self._error, self._ff, self._active, self._free
        M, D_lin, D_quad, ff_damp = self._M, self._D_lin, self._D_quad, self.ff_damp
        cascade = self.structure == 1
        eul = estimate.euler.tolist()
        phi, theta, psi = eul

        # --- translation: NED errors, body-frame loops ---
        pos, vel, acc = setpoint.position_ned.tolist(), setpoint.velocity_ned.tolist(), setpoint.accel_ned.tolist()
        p_ned, v_ned = estimate.position_ned.tolist(), estimate.velocity_ned.tolist()
        e_n, v_ref, a_ref, v_meas, v_cmd = [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3, [0.0] * 3
        held_any = False
        for j in range(3):
            if pos[j] == pos[j]:
                e_n[j] = pos[j] - p_ned[j]
                target[j] = pos[j]
            elif vel[j] == vel[j]:
                target[j] = vel[j]
            else:
                target[j] = math.nan
                continue
            held_any = True
            v_ref[j] = vel[j] if vel[j] == vel[j] else 0.0
            a_ref[j] = acc[j] if acc[j] == acc[j] else 0.0
            v_meas[j] = v_ned[j]
            v_cmd[j] = self.kp_pos[j] * e_n[j] + v_ref[j]
        if held_any:
            e_b = to_body(e_n)
            # A plain hold has no feed-forward: zero vectors need no rotating (the common case).
            a_b = to_body(a_ref) if any(a_ref) else _ZERO3
            v_ref_b = to_body(v_ref) if any(v_ref) else _ZERO3
            if cascade:
                h = math.hypot(v_cmd[0], v_cmd[1])
                if h > self.vel_xy_max:
                    v_cmd[0] *= self.vel_xy_max / h
                    v_cmd[1] *= self.vel_xy_max / h
                v_cmd[2] = max(-self.vel_z_max, min(self.vel_z_max, v_cmd[2]))
                v_cmd_b, v_meas_b = to_body(v_cmd), to_body(v_meas)
            else:
                rate_b = to_body([v_meas[j] - v_ref[j] for j in range(3)])
            g_b = self._restoring_lin(phi, theta) if self.restore else _ZERO3
        for k in range(3):
            if not held_any or free[k]:
                active[k] = False
                error[k] = 0.0
                continue
            if not active[k]:
                self._activate(k, 0.0)
            error[k] = e_b[k]
            if cascade:
                a = pids[k].update_from(v_cmd_b[k], v_meas_b[k], dt, a_b[k])
            else:
                a = pids[k].update(e_b[k], rate_b[k], dt, a_b[k])
            ff = g_b[k]
            if ff_damp:
                vr = v_ref_b[k]
                ff += D_lin[k] * vr + D_quad[k] * abs(vr) * vr
            ffs[k] = ff + M[k] * a_b[k]
            tau[k] = M[k] * a + ff

        # --- rotation: Euler errors mapped to body axes, body-rate loops ---
        att, rates = setpoint.attitude.tolist(), setpoint.rates.tolist()
        omega = estimate.omega_body.tolist()
        e_eu, w_ref, held = [0.0] * 3, [0.0] * 3, [False] * 3
        for j in range(3):
            if att[j] == att[j]:
                e_eu[j] = _wrap_pi(att[j] - eul[j])
                target[3 + j] = att[j]
            elif rates[j] == rates[j]:
                target[3 + j] = rates[j]
            else:
                target[3 + j] = math.nan
                continue
            held[j] = True
            w_ref[j] = rates[j] if rates[j] == rates[j] else 0.0
        sphi, cphi, sth, cth = math.sin(phi), math.cos(phi), math.sin(theta), math.cos(theta)
        # T(phi, theta)^-1, Fossen 2021 eq. 2.41: Euler-rate-like errors -> body axes.
        e_rot = (e_eu[0] - sth * e_eu[2], cphi * e_eu[1] + cth * sphi * e_eu[2],
                 -sphi * e_eu[1] + cth * cphi * e_eu[2])
        g_rot = (self._restoring_rot(sphi, cphi, sth, cth) if self.restore else _ZERO3)
        for j in range(3):
            k = 3 + j
            if not held[j] or free[k]:
                active[k] = False
                error[k] = 0.0
                continue
            if not active[k]:
                self._activate(k, omega[j])
            error[k] = e_rot[j]
            if cascade:
                lim = self.rate_max[j]
                w_cmd = max(-lim, min(lim, self.kp_ang[j] * e_rot[j] + w_ref[j]))
                a = pids[k].update_from(w_cmd, omega[j], dt)
            else:
                a = pids[k].update(e_rot[j], omega[j] - w_ref[j], dt)
            ff = g_rot[j]
            if ff_damp:
                wr = w_ref[j]
                ff += D_lin[k] * wr + D_quad[k] * abs(wr) * wr
            ffs[k] = ff
            tau[k] = M[k] * a + ff

        # --- manual axes: the pilot's share of the frame's capability ---
        manual = setpoint.manual
        if manual is not _NAN6:              # the shared "no manual axis" default: nothing to add
            limits = self._limits
            for k, m in enumerate(manual.tolist()):
                if m == m:
                    tau[k] += m * limits[k]
        if not math.isfinite(sum(tau)):
            raise ValueError("controller output is not finite: check the estimate and the set-point")
        self._tau = tuple(tau)
        return np.array(tau)

    def _restoring_lin(self, phi: float, theta: float) -> tuple[float, float, float]:
        """First three rows of g(eta) with the nominal W - B (Fossen 2021 eq. 4.6) [N]."""
        wb = self.net_weight
        return (wb * math.sin(theta), -wb * math.cos(theta) * math.sin(phi),
                -wb * math.cos(theta) * math.cos(phi))

    def _restoring_rot(self, sphi, cphi, sth, cth) -> tuple[float, float, float]:
        """Last three rows of g(eta) for r_G = 0, r_B = (0, 0, -BG): BG B (c th s phi, s th, 0) [N m]."""
        bgb = self.bg * (self._W - self.net_weight)
        return (bgb * cth * sphi, bgb * sth, 0.0)

    def _activate(self, k: int, rate: float) -> None:
        """A DOF becomes held: its PID starts from rest, with the D filter and differencing primed."""
        self.pids[k].reset(output=0.0, rate=rate, measurement=None)
        self._active[k] = True

    def _anti_windup(self, pids) -> None:
        """Back-calculation: the fraction of each DOF's last tau that the allocator delivered."""
        alloc = self.allocator
        if alloc.requested != self._tau:
            return          # the allocator did not see our last wrench (e.g. disarmed): nothing to learn
        delivered = alloc.delivered.tolist()
        for k in range(6):
            t = self._tau[k]
            if self._active[k] and abs(t) > 1e-9:
                fraction = delivered[k] / t
                if fraction < 1.0 - 1e-9:
                    pids[k].saturated(fraction)

    def reset(self, estimate=None) -> None:
        """Bumpless transfer on a mode change: running PIDs keep their output with the D filters at the
        current rates (the new mode's set-point starts at the current state, so the error is ~0)."""
        rates = [0.0] * 6
        if estimate is not None:
            rates = np.concatenate((estimate.velocity_body, estimate.omega_body)).tolist()
        for k, pid in enumerate(self.pids):
            if self._active[k]:
                pid.reset(output=pid.output, rate=rates[k] if self.structure == 0 else 0.0,
                          measurement=rates[k] if self.structure == 1 else None)
        self._tau = (math.nan,) * 6      # do not back-calculate against the previous mode's wrench

    @property
    def outputs(self) -> ControlOutputs:
        """Per-DOF telemetry of the last update (built on demand, off the hot path); nan where a loop is idle."""
        pids = self.pids
        m = np.where(self._active, self._M, np.nan)      # wrench scale of the active loops, nan elsewhere
        return ControlOutputs(target=np.array(self._target), error=m / m * np.array(self._error),
                              p=m * np.array([p.p for p in pids]), i=m * np.array([p.i for p in pids]),
                              d=m * np.array([p.d for p in pids]), ff=m / m * np.array(self._ff),
                              tau=np.array(self._tau))
