"""Each failsafe fires with its configured action within its timeout; refused modes say why."""
from __future__ import annotations

import pytest

from tests.sitl_helpers import aligned_vehicle, arm_in


def texts(v):
    return [e.text for e in v.autopilot.drain_events()]


@pytest.mark.parametrize("enable,expect_mode,expect_armed", [
    (1, "STABILIZE", True), (2, "STABILIZE", False), (3, "ALT_HOLD", True), (4, "SURFACE", True)])
def test_gcs_loss(enable, expect_mode, expect_armed):
    v = aligned_vehicle(param_values={"FS_GCS_ENABLE": enable, "FS_GCS_TIMEOUT": 3.0})
    arm_in(v, "STABILIZE")
    for _ in range(5):                 # a GCS beating at 1 Hz
        v.gcs_heartbeat()
        v.run(1.0)
    assert not v.autopilot.failsafes.active["gcs"]
    v.gcs_heartbeat()
    v.run(2.9)                         # silence, just under the timeout
    assert not v.autopilot.failsafes.active["gcs"]
    v.run(0.3)
    assert v.autopilot.failsafes.active["gcs"]
    assert any("GCS Failsafe" in t for t in texts(v))
    assert v.mode == expect_mode and v.armed == expect_armed
    v.gcs_heartbeat()
    v.run(0.1)
    assert not v.autopilot.failsafes.active["gcs"]


def test_a_gcs_failsafe_in_its_own_mode_is_still_said():
    """FS_GCS_ENABLE 3 (ALT_HOLD) while in ALT_HOLD: nothing changes, but the loss is reported, as ArduSub does."""
    v = aligned_vehicle(param_values={"FS_GCS_ENABLE": 3, "FS_GCS_TIMEOUT": 2.0})
    arm_in(v, "ALT_HOLD")
    v.gcs_heartbeat()
    v.run(1.0)
    texts(v)
    v.run(2.0)
    assert v.autopilot.failsafes.active["gcs"] and v.mode == "ALT_HOLD" and v.armed
    assert any("GCS Failsafe" in t for t in texts(v))


def test_gcs_failsafe_needs_a_gcs_first():
    v = aligned_vehicle(param_values={"FS_GCS_ENABLE": 2, "FS_GCS_TIMEOUT": 1.0})
    arm_in(v, "STABILIZE")
    v.run(5.0)
    assert v.armed and not v.autopilot.failsafes.active["gcs"]


def test_leak_surfaces():
    v = aligned_vehicle(depth=3.0, param_values={"FS_LEAK_ENABLE": 2})
    arm_in(v, "ALT_HOLD")
    v.plant.leaking = True
    v.run(2.5)
    assert v.mode == "SURFACE"
    assert any("Leak" in t for t in texts(v))
    v.run(40.0)
    assert v.truth.eta[2] < 0.3
    assert v.mode == "ALT_HOLD" and v.armed        # surfaced: ArduSub hands over to depth hold at the surface


def test_depth_sensor_loss_falls_back_to_manual():
    v = aligned_vehicle(depth=3.0)
    arm_in(v, "ALT_HOLD")
    v.plant.sensors["pressure"].inject("stop")
    v.run(2.0)
    assert v.mode == "MANUAL"
    assert any("Depth sensor" in t for t in texts(v))
    r = v.set_mode("ALT_HOLD")
    assert not r.ok and "depth" in r.reason


def test_position_modes_refused_without_position():
    v = aligned_vehicle(depth=3.0)
    v.plant.sensors["position"].inject("stop")
    v.plant.sensors["dvl"].inject("stop")
    v.run(60.0)
    for mode in ("POSHOLD", "GUIDED", "AUTO", "CIRCLE"):
        r = v.set_mode(mode)
        assert not r.ok and r.reason, mode
    assert v.set_mode("ALT_HOLD").ok


def test_low_battery_warns_then_acts():
    v = aligned_vehicle(param_values={"BATT_LOW_VOLT": 30.0, "BATT_FS_LOW_ACT": 2})
    r = v.arm()
    assert not r.ok and "battery" in r.reason.lower()
    assert v.arm(force=True).ok
    v.run(10.5)
    assert not v.armed
    assert any("Battery failsafe" in t for t in texts(v))


def test_unknown_mode_refused():
    v = aligned_vehicle()
    r = v.set_mode("WARP")
    assert not r.ok and "Unknown mode" in r.reason
    assert v.mode == "MANUAL"


def test_gcs_failsafe_disarms_when_its_mode_cannot_be_entered():
    """ArduSub's failsafe_gcs_check: depth hold without a depth sensor is impossible, so it disarms."""
    v = aligned_vehicle(param_values={"FS_GCS_ENABLE": 3, "FS_GCS_TIMEOUT": 2.0})
    arm_in(v, "STABILIZE")
    v.gcs_heartbeat()
    v.plant.sensors["pressure"].inject("stop")
    v.run(3.0)
    assert not v.armed and v.mode == "STABILIZE"
    assert any("ALT_HOLD unavailable" in t for t in texts(v))
