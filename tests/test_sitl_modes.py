"""The pilot-facing modes in closed loop (EKF feedback): what each holds, and what the sticks do."""
from __future__ import annotations

import math

import numpy as np

from tests.sitl_helpers import aligned_vehicle, arm_in, record, wrap


def test_stabilize_levels_and_holds_heading_while_the_pilot_drives():
    v = aligned_vehicle(depth=4.0)
    arm_in(v, "STABILIZE")
    psi0 = v.truth.eta[5]
    rec = record(v, 10.0, every_tick=lambda veh: veh.set_pilot(x=0.6))
    assert np.max(np.abs(np.degrees(rec["eta"][-250:, 3:5]))) < 3.0       # level while surging
    assert abs(math.degrees(wrap(v.truth.eta[5] - psi0))) < 3.0
    assert v.truth.nu[0] > 0.2                                              # the stick moves it forward


def test_acro_turns_at_the_commanded_rate():
    v = aligned_vehicle(depth=4.0)
    arm_in(v, "ACRO")
    rec = record(v, 8.0, every_tick=lambda veh: veh.set_pilot(r=0.5))
    rate = math.radians(0.5 * v.params["PILOT_YAW_RATE"])
    r = np.gradient(np.unwrap(rec["eta"][:, 5]), rec["t"])[-100:]
    assert abs(np.mean(r) - rate) < 0.15 * rate


def test_poshold_holds_position_against_current_and_sticks_move_it():
    v = aligned_vehicle(depth=4.0, current=(0.25, 0.1, 0.0), align_s=20.0)
    arm_in(v, "POSHOLD")
    p0 = v.estimate.position_ned.copy()
    v.run(30.0)
    assert np.linalg.norm(v.truth.eta[:2] - p0[:2]) < 0.4          # within the fixes' accuracy
    assert abs(v.truth.eta[2] - p0[2]) < 0.1
    record(v, 5.0, every_tick=lambda veh: veh.set_pilot(x=1.0))     # full forward stick for 5 s
    v.run(5.0)
    moved = v.truth.eta[:2] - p0[:2]
    heading = np.array([math.cos(v.truth.eta[5]), math.sin(v.truth.eta[5])])
    assert moved @ heading > 0.8                                     # moved forward, then stopped there
    assert np.linalg.norm(v.truth.nu[:2]) < 0.1


def test_circle_flies_its_radius():
    v = aligned_vehicle(depth=4.0, align_s=20.0)
    arm_in(v, "CIRCLE")
    centre = v.autopilot.mode.centre.copy()
    v.run(15.0)
    rec = record(v, 40.0)
    radius = v.params["CIRCLE_RADIUS"] / 100.0
    r = np.hypot(rec["eta"][:, 0] - centre[0], rec["eta"][:, 1] - centre[1])
    assert abs(np.mean(r) - radius) < 0.3 and np.std(r) < 0.3
    swept = np.unwrap(np.arctan2(rec["eta"][:, 1] - centre[1], rec["eta"][:, 0] - centre[0]))
    assert math.degrees(swept[-1] - swept[0]) > 0.8 * v.params["CIRCLE_RATE"] * 40.0    # clockwise, at rate


def test_ekf_failsafe_warns_when_the_estimate_goes_bad():
    v = aligned_vehicle(depth=3.0, param_values={"FS_EKF_ACTION": 2, "FS_EKF_THRESH": 0.8})
    arm_in(v, "STABILIZE")
    v.run(2.0)
    assert v.armed
    v.plant.sensors["mag"].inject(("bias", np.array([0.0, 0.3, 0.0])))   # a strong magnetic disturbance
    v.run(15.0)
    assert not v.armed
    assert any("EKF Failsafe" in e.text for e in v.autopilot.drain_events())


def test_pilot_input_failsafe_disarms_after_the_joystick_stops():
    v = aligned_vehicle(depth=3.0, param_values={"FS_PILOT_INPUT": 2, "FS_PILOT_TIMEOUT": 1.0})
    arm_in(v, "MANUAL")
    for _ in range(20):
        v.set_pilot(x=0.1)
        v.run(0.1)
    assert v.armed
    v.run(1.5)
    assert not v.armed
