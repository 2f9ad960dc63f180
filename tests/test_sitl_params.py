"""Parameters through the vehicle: a set survives a reboot and a new process; a bad file changes nothing."""
from __future__ import annotations

import numpy as np
import pytest

from sim.sitl import SimulatedVehicle


def test_set_survives_reboot_and_restart(tmp_path):
    store = tmp_path / "store"
    v = SimulatedVehicle(store=store)
    v.params["FS_GCS_TIMEOUT"] = 4.0
    v.params["PILOT_SPEED"] = 35.0
    boots = v.params["STAT_BOOTCNT"]
    v.reboot()
    assert v.params["FS_GCS_TIMEOUT"] == 4.0 and v.params["STAT_BOOTCNT"] == boots + 1
    assert v.autopilot.params is v.params
    v2 = SimulatedVehicle(store=store)        # a new process on the same store
    assert v2.params["FS_GCS_TIMEOUT"] == 4.0 and v2.params["PILOT_SPEED"] == 35.0


def test_bad_values_refused_and_nothing_changes(tmp_path):
    v = SimulatedVehicle(store=tmp_path / "s")
    before = dict(v.params.items())
    for name, value in (("FS_GCS_TIMEOUT", float("nan")), ("FS_GCS_TIMEOUT", float("inf")),
                        ("FS_GCS_ENABLE", 9), ("NO_SUCH_PARAM", 1.0)):
        with pytest.raises(ValueError):
            v.params[name] = value
    assert dict(v.params.items()) == before


def test_bad_param_file_refused_with_line_numbers(tmp_path):
    bad = tmp_path / "bad.parm"
    bad.write_text("FS_GCS_TIMEOUT 4\nNO_SUCH_PARAM 1\nFS_GCS_ENABLE 99\n")
    with pytest.raises(ValueError) as err:
        SimulatedVehicle(store=tmp_path / "s", params=bad)
    assert "line 2" in str(err.value) and "line 3" in str(err.value)
    v = SimulatedVehicle(store=tmp_path / "s")
    assert v.params["FS_GCS_TIMEOUT"] == v.params.definition("FS_GCS_TIMEOUT").default   # nothing applied


def test_frame_follows_vehicle_unless_stored(tmp_path):
    assert SimulatedVehicle(vehicle="bluerov2").params["FRAME_CONFIG"] == 1
    assert SimulatedVehicle(vehicle="paper_5thruster").params["FRAME_CONFIG"] == 7
    with pytest.raises(ValueError, match="thrusters"):
        SimulatedVehicle(vehicle="bluerov2", param_values={"FRAME_CONFIG": 2})


@pytest.mark.parametrize("with_sample_hook", [False, True])
def test_run_is_step_by_step_bit_for_bit(with_sample_hook):
    """run() takes the steps between ticks in few plant calls; the commands, state, estimate and (with a sample
    hook, which then sees each sample right after its step) the samples are those of step() one plant step at
    a time: the speed-up must not change a bit."""
    # a loop rate off the IMU's 50 Hz: ticks then fall between sensor samples, where run() must stop too
    a, b = (SimulatedVehicle(seed=2, current=(0.2, 0.1, 0.0), eta=[0, 0, 4, 0, 0, 0],
                             param_values={"SCHED_LOOP_RATE": 100}) for _ in range(2))
    seen = {id(a): [], id(b): []}
    if with_sample_hook:
        for v in (a, b):
            v.sample_hooks.append(lambda veh, m: seen[id(veh)].append((repr(m), veh.t)))

    def step_to(t_end):
        while b.t < t_end - 1e-9:
            b.step()
    a.run(3.0)                      # the EKF aligns
    step_to(3.0)
    for v in (a, b):
        assert v.set_mode("GUIDED").ok and v.arm().ok
        assert v.set_target(position=(2.0, 1.0, 5.0), yaw=0.4).ok
    a.run(3.0)
    step_to(6.0)
    assert a.t == b.t
    assert np.array_equal(a.plant.state_vector, b.plant.state_vector)
    assert np.array_equal(a._u, b._u)
    assert np.array_equal(np.asarray(a.estimate.eta), np.asarray(b.estimate.eta))
    assert a.plant.battery.consumed_ah == b.plant.battery.consumed_ah
    assert seen[id(a)] == seen[id(b)] and (len(seen[id(a)]) > 500) == with_sample_hook


def test_control_hooks_run_at_each_tick_before_the_plant_moves_and_change_nothing():
    a, b = (SimulatedVehicle(seed=3, eta=[0, 0, 3, 0, 0, 0]) for _ in range(2))
    seen = []
    a.control_hooks.append(lambda veh: seen.append((veh.time_s, veh.autopilot.last_command.t)))
    for v in (a, b):
        v.run(3.0)
        assert v.set_mode("ALT_HOLD").ok and v.arm().ok
        v.run(2.0)
    assert len(seen) == 250                                   # 5 s at SCHED_LOOP_RATE 50
    assert all(abs(t_plant - t_cmd) < 1e-9 for t_plant, t_cmd in seen)    # at the tick, the plant not yet moved
    assert np.array_equal(a.plant.state_vector, b.plant.state_vector)


def test_a_reboot_from_a_control_hook_restarts_the_tick_schedule_at_the_boot_instant():
    v = SimulatedVehicle()
    v.run(1.0)
    rebooted, ticks = [], []

    def reboot_once(veh):
        if not rebooted:
            rebooted.append(veh.t)
            veh.reboot()
    v.control_hooks.append(reboot_once)
    v.control_hooks.append(lambda veh: ticks.append((veh.time_s, veh.autopilot.last_command.t)))
    v.run(0.1)
    assert len(rebooted) == 1 and v.boot_t == rebooted[0]
    # the new autopilot ran its first tick at time_s 0 and every 20 ms after, as a fresh boot does
    assert [round(t, 9) for t, _ in ticks] == [0.0, 0.02, 0.04, 0.06, 0.08]
    assert [round(c, 9) for _, c in ticks] == [0.0, 0.02, 0.04, 0.06, 0.08]
