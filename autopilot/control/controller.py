"""The six-DOF controller: estimate + set-point -> body wrench tau = [X, Y, Z, K, M, N] [N, N m], body FRD.

Two structures (CTL_STRUCTURE):
  0 single loop, one PID per DOF as in the paper's Fig. 5: a_k = PID_k(e_k), with D on the measured rate.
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
from autopilot.control.control_law import BAD_SHAPE, N_CFG, OK, control_law
from autopilot.control.pid import N_GAINS, N_STATE, PID, S_D, S_INTEG, S_P
from autopilot.control.setpoint import _NAN6

_TRANS_AXES = ("X", "Y", "Z")
_ROT_AXES = ("RLL", "PIT", "YAW")
_ROT_RATE_MAX = ("ATC_RATE_R_MAX", "ATC_RATE_P_MAX", "ATC_RATE_Y_MAX")
_PID_TERMS = [S_P, S_INTEG, S_D]      # PID.p, .i, .d in a state row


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
    """Six-DOF controller over an Allocator's nominal frame; reads its gains from `params` (cached).

    The arithmetic of update() is the numba kernel control_law.py; the PID gains and states of both structures
    live in the arrays `_gains` (2, 6, N_GAINS) and `_states` (2, 6, N_STATE), and the PID objects in `single`
    and `inner` are views on their rows, so PID terms read the same either way.
    """

    def __init__(self, params, allocator):
        self.params = params
        self.allocator = allocator
        frame = allocator.frame
        self._M = frame.M_diag.tolist()
        self._M_array = np.array(self._M)
        self._W = frame.W
        free = [float(name in allocator.uncontrollable) for name in DOF_NAMES]
        self._limits = allocator.axis_limits.tolist()
        self._frame6 = np.array([self._M, frame.D_lin.tolist(), frame.D_quad.tolist(), self._limits, free])
        self._gains = np.zeros((2, 6, N_GAINS))
        self._states = np.zeros((2, 6, N_STATE))
        self.single = [PID(gains=self._gains[0, k], state=self._states[0, k]) for k in range(6)]
        self.inner = [PID(gains=self._gains[1, k], state=self._states[1, k]) for k in range(6)]
        self._rows = ((self._gains[0], self._states[0]), (self._gains[1], self._states[1]))
        self._cfg = np.zeros(N_CFG)
        self._active = np.zeros(6, dtype=bool)
        self._target = np.full(6, math.nan)
        self._error = np.zeros(6)
        self._ff = np.zeros(6)
        self._tau = (0.0,) * 6
        self._tau_array = np.zeros(6)      # the same, for the kernel's back-calculation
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
        self._cfg[:] = (self.structure, self.restore, self.ff_damp, self.net_weight, self.bg, self._W,
                        self.vel_xy_max, self.vel_z_max, *self.kp_pos, *self.kp_ang, *self.rate_max)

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
        gains, states = self._rows[self.structure]
        alloc = self.allocator
        manual = setpoint.manual
        # Back-calculate only if the allocator saw our last wrench (not e.g. while disarmed).
        tau, status = control_law(
            float(dt), estimate.quaternion, estimate.euler, estimate.position_ned, estimate.velocity_ned,
            estimate.omega_body, setpoint.position_ned, setpoint.velocity_ned, setpoint.accel_ned,
            setpoint.attitude, setpoint.rates, manual, manual is not _NAN6,
            self._cfg, self._frame6, gains, states, self._active, self._target, self._error, self._ff,
            self._tau_array, alloc.delivered, alloc.requested == self._tau)
        if status != OK:
            if status == BAD_SHAPE:
                raise ValueError("estimate or set-point arrays have the wrong length (quaternion 4, manual 6, "
                                 "the others 3)")
            raise ValueError("controller output is not finite: check the estimate and the set-point")
        self._tau = tau
        self._tau_array = out = np.array(tau)
        return out.copy()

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
    def output_arrays(self) -> tuple:
        """What `outputs` is computed from, for a compiled reader (the vehicle's telemetry, sim/sitl/_tick_fill.py):
        (target (6), error (6), ff (6), the PIDs' state rows (6, N_STATE), float64; active (6, bool): the loops that
        ran; M (6): each loop's wrench scale). m = M where active, nan elsewhere, scales the outputs. They are the
        controller's own arrays: read them, never write."""
        return self._target, self._error, self._ff, self._rows[self.structure][1], self._active, self._M_array

    @property
    def outputs(self) -> ControlOutputs:
        """Per-DOF telemetry of the last update (built on demand, off the hot path); nan where a loop is idle."""
        target, error, ff, states, active, M = self.output_arrays
        m = np.where(active, M, np.nan)
        rows = np.empty((7, 6))                          # one fresh array, handed out as its rows
        rows[0] = target
        np.multiply(m / m, error, out=rows[1])
        np.multiply(m, states[:, _PID_TERMS].T, out=rows[2:5])
        np.multiply(m / m, ff, out=rows[5])
        rows[6] = self._tau
        return ControlOutputs(*rows)
