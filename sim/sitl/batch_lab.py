"""The lab's batched fast path: n vehicles on true-state feedback under the real control law and allocation.

`BatchLabVehicle` is n `LabVehicle(feedback="truth")` at once: one sim.BatchPlant (sensorless, the plant's own
RK4 kernel over rows), and at every control tick one compiled loop over the vehicles that forms each one's
true-state feedback as LabVehicle does (sim/_snapshot.fill for eta, R(q) nu for the NED velocity), runs the
Controller's own kernel (autopilot/control/control_law.py) on that vehicle's PID states and the Allocator's
kernel (allocation._allocate) on its wrench. The configuration (gains, frame rows, allocation matrices) is
the one a LabVehicle's Controller and Allocator build from the same parameters, so both paths do the same
arithmetic; tests/test_batch_lab.py holds the batch equal to n scalar LabVehicles.
Frames: NED earth, body FRD; SI units, radians.
"""
from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from autopilot.control.allocation import _allocate
from autopilot.control.control_law import OK, control_law
from autopilot.control.pid import N_STATE
from sim import BatchPlant
from sim import _snapshot
from sim.sitl.lab import DOFS, LabVehicle
from compiled import njit
from sim.truth import ETA, vector_size


@njit(cache=True)
def _tick(dt, X, U, VC, p, t, work, xdot, tv, fb_q, fb_eul, fb_pos, fb_vned, fb_omega, sp_pos, sp_vel, sp_acc,
          sp_att, sp_rates, manual, cfg, frame6, gains, states, active, target, error, ff, tau, delivered, learn,
          P, B, hi, lo, inv_fwd, inv_rev, d2, eta_out):
    """One control tick of every vehicle: truth feedback, control law, allocation -> U; returns -1 or the first
    vehicle whose control law refused its input."""
    for i in range(X.shape[0]):
        _snapshot.fill(X[i], U[i], VC[i], p, t, math.nan, work, xdot, tv)
        for k in range(3):
            fb_pos[i, k] = X[i, k]
            fb_omega[i, k] = X[i, 10 + k]
            fb_eul[i, k] = tv[ETA + 3 + k]
        for k in range(4):
            fb_q[i, k] = X[i, 3 + k]
        for k in range(6):
            eta_out[i, k] = tv[ETA + k]
        w, x, y, z = X[i, 3], X[i, 4], X[i, 5], X[i, 6]
        u, v, wb = X[i, 7], X[i, 8], X[i, 9]
        fb_vned[i, 0] = (1.0 - 2.0 * (y * y + z * z)) * u + 2.0 * (x * y - z * w) * v + 2.0 * (x * z + y * w) * wb
        fb_vned[i, 1] = 2.0 * (x * y + z * w) * u + (1.0 - 2.0 * (x * x + z * z)) * v + 2.0 * (y * z - x * w) * wb
        fb_vned[i, 2] = 2.0 * (x * z - y * w) * u + 2.0 * (y * z + x * w) * v + (1.0 - 2.0 * (x * x + y * y)) * wb
        out, status = control_law(dt, fb_q[i], fb_eul[i], fb_pos[i], fb_vned[i], fb_omega[i], sp_pos[i], sp_vel[i],
                                  sp_acc[i], sp_att[i], sp_rates[i], manual, False, cfg, frame6, gains, states[i],
                                  active[i], target[i], error[i], ff[i], tau[i], delivered[i], learn[i])
        if status != OK:
            return i
        cmd, thrust, dlv, s_lin, s_rot = _allocate(out[0], out[1], out[2], out[3], out[4], out[5], P, B, hi, lo,
                                                   inv_fwd, inv_rev, d2)
        for k in range(6):
            tau[i, k] = out[k]
            delivered[i, k] = dlv[k]
        for k in range(U.shape[1]):
            U[i, k] = cmd[k]
        learn[i] = True
    return -1


class BatchLabVehicle:
    """n vehicles of one model, each held by the real control law on its true state (LabVehicle, feedback truth).

    vehicle, params, param_values, depth, dt as LabVehicle; current: (3,) or (n, 3) NED [m/s], constant.
    hold(reference, active) as LabVehicle.hold with reference (6,) for all or (n, 6) each; run(seconds) returns
    t [s] (ticks) and eta (ticks, n, 6), the true pose at each control tick."""

    def __init__(self, vehicle="bluerov2_heavy", n: int = 1, params=None, param_values: dict | None = None,
                 current: Sequence[float] = (0.0, 0.0, 0.0), depth: float = 5.0, dt: float = 0.005) -> None:
        self.template = lab = LabVehicle(vehicle, params=params, param_values=param_values, feedback="truth",
                                         depth=depth, align_s=0.0, dt=dt)
        self.n, self.dt, self.tick_dt = int(n), float(dt), lab.tick_dt
        self.steps_per_tick = int(round(self.tick_dt / self.dt))
        if abs(self.steps_per_tick * self.dt - self.tick_dt) > 1e-12:
            raise ValueError(f"the control period {self.tick_dt} s must be a whole number of steps of {dt} s")
        self.plant = BatchPlant(lab.model, self.n, current=current, seafloor_depth=50.0)
        self.plant.reset(eta=[0.0, 0.0, depth, 0.0, 0.0, 0.0])
        ctl, alloc = lab.controller, lab.allocator
        # the arrays the Controller and Allocator hand their kernels (autopilot/control), built from the params
        self._cfg, self._frame6 = ctl._cfg.copy(), ctl._frame6.copy()
        self._gains = ctl._gains[ctl.structure].copy()
        self._alloc = (alloc.P, alloc.B, alloc._hi, alloc._lo, alloc._inv_fwd, alloc._inv_rev,
                       alloc.frame.deadband ** 2)
        n6 = (self.n, 6)
        self._states = np.zeros((self.n, 6, N_STATE))
        self._active = np.zeros(n6, dtype=bool)
        self._target, self._error, self._ff = np.full(n6, math.nan), np.zeros(n6), np.zeros(n6)
        self._tau, self._delivered = np.zeros(n6), np.zeros(n6)
        self._learn = np.zeros(self.n, dtype=bool)
        self._sp = [np.full((self.n, k), math.nan) for k in (3, 3, 3, 3, 3)]    # pos, vel, acc, att, rates
        self._manual = np.full(6, math.nan)
        self._fb = [np.zeros((self.n, k)) for k in (4, 3, 3, 3, 3)]             # q, euler, pos, v_ned, omega
        self._U = np.zeros((self.n, len(lab.model.thrusters)))
        self._work, self._xdot = np.zeros_like(self.plant._work), np.zeros(self.plant._X.shape[1])
        self._tv = np.zeros(vector_size(len(lab.model.thrusters)))
        self.control_on = False
        self.t = 0.0

    def hold(self, reference, active: Sequence[str] = DOFS) -> None:
        ref = np.broadcast_to(np.asarray(reference, dtype=float), (self.n, 6))
        mask = np.array([d in active for d in DOFS])
        for i in range(self.n):                     # the Setpoint LabVehicle.hold builds, vehicle by vehicle
            self.template.hold(ref[i], active)
            sp = self.template.setpoint
            for arr, value in zip(self._sp, (sp.position_ned, sp.velocity_ned, sp.accel_ned, sp.attitude, sp.rates)):
                arr[i] = value
        self.template.control_on = False
        if not self.control_on and mask.any():
            # Controller.reset before the first update: nothing active yet, only no back-calculation next tick
            self._learn[:] = False
        self.control_on = bool(mask.any())

    def run(self, seconds: float) -> dict[str, np.ndarray]:
        ticks = int(round(seconds / self.tick_dt))
        eta = np.zeros((ticks, self.n, 6))
        ts = np.zeros(ticks)
        plant = self.plant
        for j in range(ticks):
            ts[j] = self.t
            bad = _tick(self.tick_dt, plant._X, self._U, plant._current.velocity_ned, plant._p, plant.t,
                        self._work, self._xdot, self._tv, *self._fb, *self._sp, self._manual, self._cfg,
                        self._frame6, self._gains, self._states, self._active, self._target, self._error, self._ff,
                        self._tau, self._delivered, self._learn, *self._alloc, eta[j])
            if bad >= 0:
                raise ValueError(f"vehicle {bad}: the control law refused its feedback or set-point (not finite)")
            if not self.control_on:
                self._U[:] = 0.0
            for _ in range(self.steps_per_tick):
                plant.step(self.dt, self._U)
            self.t += self.tick_dt
        return {"t": ts, "eta": eta}
