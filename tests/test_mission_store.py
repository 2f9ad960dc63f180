"""The persistent mission (autopilot/mission/storage.py): kept across restarts and reboots, written before it
is accepted, all or nothing; a corrupt file is moved aside and reported; -w wipes it. bench/kill9.py kills a
real vehicle 100 times during uploads and checks the same at each restart."""
import json
import math

import pytest

from autopilot.geo import GeoOrigin
from autopilot.mission import MavCmd, MavFrame, Mission, MissionError, MissionItem
from autopilot.mission.storage import MISSION_FILE, MissionStore
from sim.sitl import SimulatedVehicle

HOME = MissionItem(0, MavFrame.GLOBAL, MavCmd.NAV_WAYPOINT, x=473977420, y=85455940, z=0.0)
ORIGIN = GeoOrigin(47.397742, 8.545594, 0.0)


def items(n: int, east: float = 0.0) -> tuple:
    return (HOME,) + tuple(MissionItem.waypoint_ned(i, float(i), east, 2.0) for i in range(1, n))


def test_an_accepted_mission_survives_a_restart_bit_for_bit(tmp_path):
    mission = items(5) + (MissionItem(5, MavFrame.LOCAL_NED, MavCmd.NAV_WAYPOINT, param1=0.1, param4=math.nan,
                                      x=1 / 3, y=-2e-9, z=3.25),)
    Mission(ORIGIN, MissionStore(tmp_path)).set_items(mission)
    again = Mission(ORIGIN, MissionStore(tmp_path))
    assert len(again) == 6 and again.current == 1
    assert again.items[:5] == mission[:5]
    last = again.items[5]
    assert (last.x, last.y, last.param1) == (1 / 3, -2e-9, 0.1) and math.isnan(last.param4)


def test_a_refused_mission_leaves_the_stored_one(tmp_path):
    m = Mission(ORIGIN, MissionStore(tmp_path))
    m.set_items(items(3))
    before = (tmp_path / MISSION_FILE).read_bytes()
    bad = items(3)[:2] + (MissionItem.waypoint_ned(2, 0.0, 0.0, -5.0),)       # above the surface
    with pytest.raises(MissionError):
        m.set_items(bad)
    assert (tmp_path / MISSION_FILE).read_bytes() == before
    assert Mission(ORIGIN, MissionStore(tmp_path)).items == items(3)


def test_clear_is_stored(tmp_path):
    m = Mission(ORIGIN, MissionStore(tmp_path))
    m.set_items(items(3))
    m.clear()
    assert len(Mission(ORIGIN, MissionStore(tmp_path))) == 0


def test_a_store_that_refuses_the_write_changes_nothing(tmp_path):
    m = Mission(ORIGIN, MissionStore(tmp_path))
    m.set_items(items(3))
    (tmp_path / MISSION_FILE).unlink()
    (tmp_path / MISSION_FILE).mkdir()          # os.replace onto a directory fails: the disk said no
    with pytest.raises(MissionError, match="mission store write failed.*mission unchanged"):
        m.set_items(items(4))
    assert m.items == items(3)
    with pytest.raises(MissionError):
        m.clear()
    assert m.items == items(3)
    assert not list(tmp_path.glob(f"{MISSION_FILE}.tmp-*"))           # no litter either


@pytest.mark.parametrize("content", [b"{\"format\": \"rov-sitl mission 1\", \"items\": [{\"seq\": 0", b"\xff\xfe",
                                     b"[]", json.dumps({"format": "other", "items": []}).encode(),
                                     json.dumps({"format": "rov-sitl mission 1", "items": [{"seq": 0}]}).encode()])
def test_a_corrupt_file_is_moved_aside_and_reported(tmp_path, content):
    (tmp_path / MISSION_FILE).write_bytes(content)
    store = MissionStore(tmp_path)
    m = Mission(ORIGIN, store)
    assert len(m) == 0
    assert store.messages == ["Mission store corrupt, no mission"]
    assert not (tmp_path / MISSION_FILE).exists()
    assert [p.read_bytes() for p in tmp_path.glob(f"{MISSION_FILE}.corrupt-*")] == [content]


def test_a_stored_mission_the_checks_refuse_is_moved_aside(tmp_path):
    MissionStore(tmp_path).save(items(2)[:1] + (MissionItem.waypoint_ned(1, 0.0, 0.0, -3.0),))
    store = MissionStore(tmp_path)
    assert len(Mission(ORIGIN, store)) == 0 and store.messages == ["Stored mission refused by the checks, no mission"]


def test_a_temp_file_left_by_a_killed_writer_is_removed_and_the_old_mission_kept(tmp_path):
    MissionStore(tmp_path).save(items(3))
    (tmp_path / f"{MISSION_FILE}.tmp-abc").write_text('{"format": "rov-sitl mission 1", "items": [')
    assert Mission(ORIGIN, MissionStore(tmp_path)).items == items(3)
    assert not list(tmp_path.glob(f"{MISSION_FILE}.tmp-*"))


def test_the_vehicle_keeps_its_mission_across_a_reboot_and_a_restart_and_wipe_clears_it(tmp_path):
    store = tmp_path / "store"
    v = SimulatedVehicle(store=store, home=(47.397742, 8.545594, 0.0))
    v.autopilot.mission.set_items(items(4))
    v.reboot()
    assert v.autopilot.mission.items == items(4)
    v.params.close()
    v = SimulatedVehicle(store=store, home=(47.397742, 8.545594, 0.0))
    assert v.autopilot.mission.items == items(4)
    v.params.close()
    v = SimulatedVehicle(store=store, home=(47.397742, 8.545594, 0.0), wipe=True)
    assert len(v.autopilot.mission) == 0 and not (store / MISSION_FILE).exists()
    v.params.close()
