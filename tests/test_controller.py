"""The six-DOF controller: frames and wrapping, feed-forward, manual axes, anti-windup, bumpless transfer,
and closed-loop steps on the nonlinear plant (estimate built from the plant's true state) against the
the paper's targets: rise <= 2 s, settling (5 % band) <= 5 s, steady error <= 5 %, overshoot <= 30 %."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from autopilot.control import Allocator, Controller, Setpoint
from autopilot.params import Params
from sim.sitl.lab import Feedback

LOOP_HZ = 50.0               # SCHED_LOOP_RATE default
PLANT_DT = 0.005             # sim.DEFAULT_DT
STEPS = ((0, 1.0), (1, 1.0), (2, 1.0), (3, math.radians(10)), (4, math.radians(10)), (5, math.radians(10)))
DOF = ("x", "y", "z", "roll", "pitch", "yaw")


# The fields the controller reads, filled from the plant's true state (no EKF): the lab's feedback value.
TrueEstimate = Feedback


def estimate_at(eta, nu=np.zeros(6)) -> TrueEstimate:
    from autopilot.rotations import quat_from_euler, rotation_from_quat
    q = np.array(quat_from_euler(*eta[3:]))
    R = rotation_from_quat(q)
    eta, nu = np.asarray(eta, float), np.asarray(nu, float)
    return TrueEstimate(eta[:3].copy(), R @ nu[:3], nu[:3].copy(), q, eta[3:].copy(), nu[3:].copy())


def truth_estimate(plant) -> TrueEstimate:
    return estimate_at(plant.eta, plant.nu)


def make(structure: int | None = None, frame: int = 2, **overrides):
    p = Params()
    p.set("FRAME_CONFIG", frame)
    if structure is not None:
        p["CTL_STRUCTURE"] = structure
    for name, value in overrides.items():
        p[name] = value
    alloc = Allocator(p)
    return p, alloc, Controller(p, alloc)


def step_response(dof: int, size: float, structure: int | None = None, seconds: float = 8.0,
                  vehicle: str = "bluerov2_heavy", frame: int = 2, current=(0.0, 0.0, 0.0), **overrides):
    """Closed-loop step of `size` (m or rad) in one DOF from rest at 5 m depth, all six DOFs held;
    overrides are parameter values (e.g. CTL_RESTORE=0).

    Returns (t, y, initial, target, controller, plant) with y the stepped DOF of the true eta.
    """
    from sim import Plant
    _, alloc, ctl = make(structure, frame, **overrides)
    plant = Plant(vehicle, sensors=False, current=current)
    eta0 = np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.0])
    plant.reset(eta=eta0)
    target = eta0.copy()
    target[dof] += size
    sp = Setpoint.hold_all(target[:3], target[3:])
    dt, sub = 1.0 / LOOP_HZ, int(round(1.0 / LOOP_HZ / PLANT_DT))
    t, y = [], []
    for i in range(int(seconds * LOOP_HZ)):
        u = alloc.allocate(ctl.update(dt, truth_estimate(plant), sp))
        for _ in range(sub):
            plant.step(PLANT_DT, u)
        t.append((i + 1) * dt)
        y.append(plant.eta[dof])
    return np.array(t), np.array(y), eta0[dof], target[dof], ctl, plant


# ----- the control law on a single tick ----------------------------------------------------------------
def test_position_error_is_formed_in_ned_and_rotated_into_the_body():
    _, _, ctl = make()
    yawed = estimate_at([0, 0, 5, 0, 0, math.pi / 2])          # facing east
    tau = ctl.update(0.02, yawed, Setpoint.hold_all([1.0, 0, 5], [0, 0, math.pi / 2]))
    # north is the body's port side (-y) when facing east
    assert tau[1] < -1.0 and abs(tau[0]) < 1e-6 * abs(tau[1])


def test_yaw_error_is_wrapped_to_the_short_way_round():
    _, _, ctl = make()
    est = estimate_at([0, 0, 5, 0, 0, math.radians(-179)])
    tau = ctl.update(0.02, est, Setpoint.hold_all([0, 0, 5], [0, 0, math.radians(179)]))
    assert tau[5] < 0.0                                        # turn 2 deg to port, not 358 to starboard
    assert ctl.outputs.error[5] == pytest.approx(math.radians(-2), abs=1e-9)


def test_restoring_compensation_cancels_nominal_weight_and_righting_moment():
    p, _, ctl = make()
    phi = math.radians(20)
    est = estimate_at([0, 0, 5, phi, 0, 0])
    sp = Setpoint.hold_all([0, 0, 5], [phi, 0, 0])
    tau = ctl.update(0.02, est, sp)                             # no error, at rest: only g(eta) remains
    W = 13.5 * 9.82
    wb, bg = p["CTL_NET_WEIGHT"], p["CTL_BG"]
    assert tau[3] == pytest.approx(bg * (W - wb) * math.sin(phi), rel=1e-9)   # Fossen eq. 4.6
    assert tau[2] == pytest.approx(-wb * math.cos(phi), rel=1e-9)
    p["CTL_RESTORE"] = 0                                        # picked up through params.subscribe
    assert np.allclose(ctl.update(0.02, est, sp), 0.0, atol=1e-12)


def test_reference_feed_forward_uses_nominal_mass_and_damping():
    _, alloc, ctl = make()
    est = estimate_at([0, 0, 5, 0, 0, 0], [0.3, 0, 0, 0, 0, 0])
    sp = Setpoint(position_ned=[0, 0, 5], velocity_ned=[0.3, 0, 0], accel_ned=[0.2, 0, 0], attitude=[0, 0, 0])
    tau = ctl.update(0.02, est, sp)
    M, Dl, Dq = alloc.frame.M_diag[0], alloc.frame.D_lin[0], alloc.frame.D_quad[0]
    assert tau[0] == pytest.approx(M * 0.2 + Dl * 0.3 + Dq * 0.09, rel=1e-6)   # tracking exactly: ff only


def test_manual_axes_scale_the_frame_capability_and_free_axes_get_nothing():
    _, alloc, ctl = make()
    tau = ctl.update(0.02, estimate_at([0, 0, 5, 0.1, 0, 0]), Setpoint.manual_only([0.5, 0, -1.0, 0, 0, 0.25]))
    assert np.allclose(tau, alloc.axis_limits * np.array([0.5, 0, -1.0, 0, 0, 0.25]))
    out = ctl.outputs
    assert np.all(np.isnan(out.p)) and np.all(np.isnan(out.target)) and np.allclose(out.tau, tau)


def test_uncontrollable_pitch_is_left_alone_on_the_six_thruster_frame():
    _, _, ctl = make(frame=1)
    tau = ctl.update(0.02, estimate_at([0, 0, 5, 0, 0.2, 0]), Setpoint.hold_all([0, 0, 5], [0, 0, 0]))
    assert tau[4] == 0.0 and np.all(np.isfinite(tau))


def test_velocity_only_axis_tracks_a_velocity_target():
    for structure in (0, 1):
        _, _, ctl = make(structure)
        sp = Setpoint(position_ned=[np.nan, np.nan, 5], velocity_ned=[0.4, np.nan, np.nan], attitude=[0, 0, 0])
        slow = ctl.update(0.02, estimate_at([0, 0, 5, 0, 0, 0], [0.1, 0, 0, 0, 0, 0]), sp)
        _, _, ctl = make(structure)
        fast = ctl.update(0.02, estimate_at([0, 0, 5, 0, 0, 0], [0.7, 0, 0, 0, 0, 0]), sp)
        assert slow[0] > fast[0] and slow[0] > 0.0


def test_integrator_does_not_wind_up_while_thrusters_saturate():
    """A 20 m step in x: thrust saturates for seconds. With back-calculation the velocity integrator
    stays small, so the vehicle does not overshoot the far target by much."""
    _, alloc, ctl = make(1)
    from sim import Plant
    plant = Plant("bluerov2_heavy", sensors=False)
    plant.reset(eta=[0, 0, 5, 0, 0, 0])
    sp = Setpoint.hold_all([20.0, 0, 5], [0, 0, 0])
    xs = []
    for _ in range(int(40 * LOOP_HZ)):
        u = alloc.allocate(ctl.update(1 / LOOP_HZ, truth_estimate(plant), sp))
        for _ in range(4):
            plant.step(PLANT_DT, u)
        xs.append(plant.eta[0])
    assert max(xs) < 20.5 and abs(xs[-1] - 20.0) < 0.05


def test_bumpless_reset_keeps_the_wrench_on_a_mode_change():
    _, _, ctl = make(1)
    est = estimate_at([0, 0, 5, 0, 0, 0])
    for _ in range(100):
        tau = ctl.update(0.02, est, Setpoint.hold_all([0.05, 0, 5.03], [0, 0, 0.02]))
    assert np.all(np.abs(tau / ctl.allocator.frame.M_diag) < 2.0)   # inside IMAX, so the integrator can carry it
    ctl.reset(est)
    # the new mode holds where the vehicle is: the wrench carries on from where it was, no jump to zero
    after = ctl.update(0.02, est, Setpoint.hold_all([0, 0, 5], [0, 0, 0]))
    assert np.allclose(after, tau, rtol=0.05, atol=0.05 * np.abs(tau).max())


def test_bad_input_raises():
    _, _, ctl = make()
    est = estimate_at([0, 0, 5, 0, 0, 0])
    with pytest.raises(ValueError):
        ctl.update(0.0, est, Setpoint())
    with pytest.raises(ValueError):
        Setpoint(position_ned=[0, 0])
    with pytest.raises(ValueError):
        Setpoint(manual=[2, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError):
        Setpoint(attitude=[0, np.inf, 0])
    bad = replace(estimate_at([0, 0, 5, 0, 0, 0]), position_ned=np.array([np.nan, 0, 5]))
    with pytest.raises(ValueError):
        ctl.update(0.02, bad, Setpoint.hold_all([0, 0, 5], [0, 0, 0]))


def test_a_wrong_length_estimate_is_refused_and_changes_nothing():
    _, _, ctl = make()
    sp = Setpoint.hold_all([0.5, 0, 5], [0, 0, 0.2])
    ctl.update(0.02, estimate_at([0, 0, 5, 0, 0, 0]), sp)
    before = ctl.outputs
    full = estimate_at([0, 0, 5, 0, 0, 0])
    short = replace(full, quaternion=full.quaternion[:3])
    with pytest.raises(ValueError, match="wrong length"):
        ctl.update(0.02, short, sp)
    after = ctl.outputs
    for name in ("target", "error", "p", "i", "d", "tau"):
        assert np.array_equal(getattr(before, name), getattr(after, name), equal_nan=True), name


def test_gain_derivation_uses_the_frames_nominal_figures():
    from autopilot.control import frames, params as control_params
    f = frames.frame(2)
    axes = ("X", "Y", "Z", "RLL", "PIT", "YAW")
    assert np.allclose([control_params._M[a] for a in axes], f.M_diag)
    assert np.allclose([control_params._D[a] for a in axes], f.D_lin)


# ----- closed loop on the nonlinear plant -------------------------------------------------------------------
@pytest.mark.parametrize("structure", [0, 1], ids=["single_loop", "cascade"])
@pytest.mark.parametrize("dof,size", STEPS, ids=[f"{d}" for d in DOF])
def test_step_meets_the_paper_targets_on_the_heavy(structure, dof, size):
    from gcs_tools.lab.metrics import step_info
    t, y, y0, target, ctl, plant = step_response(dof, size, structure)
    info = step_info(t, y, y0, target)
    assert info.meets(), f"{DOF[dof]} structure {structure}: {info}"
    others = np.delete(plant.eta - np.r_[0, 0, 5.0, 0, 0, 0] - np.eye(6)[dof] * size, dof)
    assert np.all(np.abs(others) < 0.02)                       # the other DOFs stayed put


def test_the_controllers_loops_are_the_pid_class():
    """Single loop, level and facing north: the heave wrench is M_zz times what a lone PID with the same gains
    makes of the same depth errors and rates (one definition of the PID for both)."""
    from autopilot.control import PID
    p, alloc, ctl = make(0, CTL_RESTORE=0)
    ref = ctl.pids[2]
    lone = PID(ref.kp, ref.ki, ref.kd, ref.imax, ref.output_max, ref.d_filter_hz)
    m_z = alloc.frame.M_diag[2]
    sp = Setpoint.hold_all([0.0, 0.0, 5.0], [0.0, 0.0, 0.0])
    for i in range(40):
        depth, w = 5.3 - 0.01 * i, -0.5 + 0.02 * i
        tau = ctl.update(0.02, estimate_at([0, 0, depth, 0, 0, 0], [0, 0, w, 0, 0, 0]), sp)
        assert tau[2] == pytest.approx(m_z * lone.update(5.0 - depth, w, 0.02), rel=1e-12, abs=1e-12)
    assert ctl.outputs.i[2] == pytest.approx(m_z * lone.i) and lone.i != 0.0
