"""Parameters through the vehicle: a set survives a reboot and a new process; a bad file changes nothing."""
from __future__ import annotations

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
    assert SimulatedVehicle(vehicle="seed_5thruster").params["FRAME_CONFIG"] == 7
    with pytest.raises(ValueError, match="thrusters"):
        SimulatedVehicle(vehicle="bluerov2", param_values={"FRAME_CONFIG": 2})
