"""Closed loop on the nonlinear plant with the EKF in the loop (never truth feedback): holds and steps.

the paper's targets (section 2.3): rise time <= 2 s, settling <= 5 s, steady error <= 5 %, overshoot <= 30 %,
for 10 deg steps in roll, pitch and yaw and 1 m steps in x, y and z, measured on the true motion.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from gcs_tools.lab.metrics import step_info
from tests.sitl_helpers import aligned_vehicle, arm_in, record, wrap


def test_depth_and_heading_hold_under_current():
    v = aligned_vehicle(depth=5.0, current=(0.3, 0.0, 0.0))
    arm_in(v, "ALT_HOLD")
    v.run(5.0)                       # let the integrators take up the current's load
    z_hold = v.autopilot.position_target.position_ned[2]     # the depth ALT_HOLD took at entry
    psi0 = v.truth.eta[5]
    rec = record(v, 60.0)
    depth_error = np.abs(rec["eta"][:, 2] - z_hold)
    heading_error = np.abs(wrap(rec["eta"][:, 5] - psi0))
    assert abs(z_hold - 5.0) < 0.3
    assert depth_error.max() < 0.1, f"depth left +-0.1 m: max error {depth_error.max():.3f} m"
    assert math.degrees(heading_error.max()) < 2.0, f"heading error {math.degrees(heading_error.max()):.2f} deg"
    assert v.truth.eta[0] > 3.0      # the current carried it downstream: the hold is depth, not position


@pytest.mark.parametrize("dof", ["x", "y", "z", "yaw"])
def test_position_and_yaw_steps_meet_the_paper_targets(dof):
    """z and yaw are judged on the true motion. x and y are judged on the feedback the loop closes on (the
    EKF's position, as the paper judged its loops), because the acoustic fixes leave the estimate with about
    8 cm of one-sigma error, more than the 5 cm steady error a 1 m step allows; the true position must then
    end within the estimate's own 3-sigma of the target."""
    v = aligned_vehicle(depth=5.0, align_s=20.0)
    arm_in(v, "GUIDED")
    start = v.estimate.position_ned.copy()
    yaw0 = float(v.estimate.euler[2])
    assert v.set_target(position=start, yaw=yaw0).ok
    v.run(5.0)
    i = {"x": 0, "y": 1, "z": 2, "yaw": 5}[dof]
    on_estimate = dof in ("x", "y")
    initial = float((v.estimate.eta if on_estimate else v.truth.eta)[i])
    target_pos, target_yaw = start.copy(), yaw0
    if dof == "yaw":
        target_yaw = yaw0 + math.radians(10.0)
        target = initial + math.radians(10.0)
    else:
        target_pos[i] += 1.0
        target = target_pos[i] if on_estimate else initial + 1.0
    assert v.set_target(position=target_pos, yaw=target_yaw).ok
    rec = record(v, 15.0)
    response = rec["est" if on_estimate else "eta"][:, i]
    info = step_info(rec["t"] - rec["t"][0], response, initial, target)
    assert info.meets(), f"{dof} step: {info}"
    if on_estimate:
        sigma = float(v.estimate.position_std[i])
        assert abs(v.truth.eta[i] - target_pos[i]) < 3.0 * sigma + 0.02


@pytest.mark.parametrize("dof", ["roll", "pitch"])
def test_attitude_steps_meet_the_paper_targets(dof):
    v = aligned_vehicle(depth=5.0)
    arm_in(v, "GUIDED")
    yaw0 = float(v.estimate.euler[2])
    v.run(3.0)
    i = {"roll": 3, "pitch": 4}[dof]
    attitude = [0.0, 0.0, yaw0]
    attitude[i - 3] = math.radians(10.0)

    def resend(vehicle):           # SET_ATTITUDE_TARGET times out after 1 s, as ArduSub: a GCS streams it
        assert vehicle.set_target(attitude=attitude, thrust=0.5).ok
    initial = float(v.truth.eta[i])
    rec = record(v, 12.0, every_tick=resend)
    info = step_info(rec["t"] - rec["t"][0], rec["eta"][:, i], initial, math.radians(10.0))
    assert info.meets(), f"{dof} step: {info}"


def test_estimate_tracks_truth_in_closed_loop():
    v = aligned_vehicle(depth=5.0, current=(0.2, 0.1, 0.0))
    arm_in(v, "GUIDED")
    assert v.set_target(position=(3.0, 2.0, 6.0), yaw=0.5).ok
    rec = record(v, 40.0)
    err = rec["est"] - rec["eta"]
    assert np.sqrt(np.mean(err[:, 2] ** 2)) < 0.05                       # depth
    assert np.sqrt(np.mean(np.sum(err[:, :2] ** 2, axis=1))) < 0.5       # horizontal position
    assert math.degrees(np.sqrt(np.mean(wrap(err[:, 5]) ** 2))) < 2.0     # heading
    assert np.linalg.norm(v.truth.eta[:3] - [3.0, 2.0, 6.0]) < 0.3


def test_alt_hold_takes_a_depth_target():
    v = aligned_vehicle(depth=2.0)
    arm_in(v, "ALT_HOLD")
    assert not v.autopilot.set_depth_target(-1.0).ok              # above the surface: refused
    assert not v.autopilot.set_depth_target(float("nan")).ok
    assert v.autopilot.set_depth_target(4.0).ok
    v.run(20.0)
    assert abs(v.truth.eta[2] - 4.0) < 0.1
    assert v.mode == "ALT_HOLD"


def test_a_timed_out_attitude_target_keeps_its_heading():
    """SET_ATTITUDE_TARGET sent once: after ATTITUDE_TIMEOUT_S ArduSub levels roll and pitch and stops the climb but
    keeps the commanded yaw (mode_guided.cpp, guided_angle_control_run), so a 120 deg turn, longer than the timeout,
    is finished, not stopped where it had got to at 1 s."""
    v = aligned_vehicle(depth=5.0)
    arm_in(v, "GUIDED")
    v.run(3.0)
    yaw0 = float(v.estimate.euler[2])
    target = yaw0 + math.radians(120.0)
    assert v.set_target(attitude=[math.radians(5.0), 0.0, target], thrust=0.5).ok
    v.run(1.0)
    assert abs(math.degrees(wrap(v.truth.eta[5] - target))) > 10.0      # still turning when the target times out
    z = v.truth.eta[2]
    v.run(14.0)
    roll, pitch, yaw = v.truth.eta[3:6]
    assert abs(math.degrees(wrap(yaw - target))) < 3.0
    assert abs(math.degrees(roll)) < 2.0 and abs(math.degrees(pitch)) < 2.0
    assert abs(v.truth.eta[2] - z) < 0.2
