"""Ground-station flows through seeded impairment relays (tests/impairment.py): 10 % loss each way, 100 +- 50 ms
delay (so reordering) and 2 % duplication, between a real rov-vehicle (--speedup 1, wiped store) and real
clients. The vehicle has two links, each through its own relay: link 0 carries the gcs_tools client for the
whole module (a ground station that beats throughout, as QGC would), link 1 the separate processes: MAVProxy
and rov-gcs runs. What the vehicle holds is read on the vehicle's side (its store file, its console), never
taken from the client that crossed the lossy link.
"""
from __future__ import annotations

import json
import re
import subprocess
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from gcs_tools import paramfile, waypoints
from gcs_tools.client import Vehicle
from sim.sitl import SimulatedVehicle
from tests.gcs_helpers import ROV_GCS, Gcs
from tests.impaired_vehicle import Frames, ImpairedVehicle, mission, same_items
from tests.mavproxy_process import MavProxy

pytestmark = pytest.mark.slow

IMPAIRMENTS = dict(loss=0.10, delay_s=0.10, jitter_s=0.05, dup=0.02)


class Link:
    def __init__(self, iv: ImpairedVehicle, client: Vehicle, defaults: dict):
        self.iv, self.client, self.defaults = iv, client, defaults
        self.gcs = Gcs(iv.gcs_ports[1])

    def stored(self) -> dict[str, float]:
        """What the vehicle holds: the defaults, overlaid with its store file (which lists what differs)."""
        values = dict(self.defaults)
        path = self.iv.store / "params.parm"
        if path.exists():
            values.update({e.name: e.value for e in paramfile.read(path)})
        return values


@pytest.fixture(scope="module")
def link(tmp_path_factory):
    defaults = dict(SimulatedVehicle().params.items())
    with ImpairedVehicle(tmp_path_factory.mktemp("vehicle"), links=2, **IMPAIRMENTS) as iv:
        with Vehicle(iv.url(0), timeout=300) as v:
            v.wait_ready(timeout=300)
            v.timeout = 60
            yield Link(iv, v, defaults)


def wrong_values(got: dict[str, float], expected: dict[str, float]) -> dict:
    """The names whose value is not the expected one as a float32 carries it (STAT_ counters excepted), within
    the 6 decimals MAVProxy's `param save` writes."""
    out = {}
    for name, value in got.items():
        want = float(np.float32(expected[name]))
        if not name.startswith("STAT_") and abs(value - want) > max(1e-6, 1e-6 * abs(want)):
            out[name] = (value, want)
    return out


def test_the_full_parameter_list_arrives_complete_and_correct_through_loss_delay_and_duplication(link):
    got = link.client.param.fetch()
    expected = link.stored()
    assert set(got) == set(expected)
    assert not wrong_values({n: v for n, (v, _type) in got.items()}, expected)
    # The fetch really crossed a lossy link (duplicates are seeded too, but how many datagrams a fetch takes depends
    # on how the vehicle batches its frames, so a short fetch may meet none).
    assert link.iv.relays[0].counts["dropped"] > 0


def test_a_parameter_set_through_loss_is_echoed_and_the_store_holds_it(link):
    link.client.param.set("PSC_VELZ_IMAX", 1.5)
    assert link.stored()["PSC_VELZ_IMAX"] == pytest.approx(1.5)
    assert link.client.param.get("PSC_VELZ_IMAX") == pytest.approx(1.5)


def test_mavproxy_param_fetch_gets_the_full_list_with_the_vehicles_values(link, tmp_path):
    mp = MavProxy(link.iv.url(1), tmp_path)
    try:
        mp.expect(r"online system 1", timeout=60)
        mp.send("param fetch")
        n = int(mp.expect(r"Received (\d+) parameters", timeout=60).group(1))
        saved = tmp_path / "mavproxy.parm"
        mp.send(f"param save {saved}")
        assert int(mp.expect(r"Saved (\d+) parameters to " + re.escape(str(saved))).group(1)) == n
    finally:
        mp.close()
    got = {e.name: e.value for e in paramfile.read(saved)}
    expected = link.stored()
    assert n == len(expected) and set(got) == set(expected)
    assert not wrong_values(got, expected)


def test_rov_gcs_param_show_gets_the_full_list_with_the_vehicles_values(link):
    got = link.gcs.ok("--timeout", "30", "param", "show")["params"]
    expected = link.stored()
    assert set(got) == set(expected)
    assert not wrong_values(got, expected)


class FirstCommandLost:
    """A relay `drop` filter: loses the first COMMAND_LONG of one command on its way up and records the
    `confirmation` field of every one that reaches the relay."""

    def __init__(self, command: int):
        self.command, self.lost, self.confirmations = command, False, []
        self.frames = Frames()

    def __call__(self, direction: str, data: bytes) -> bool:
        if direction != "up":
            return False
        for msg in self.frames(data):
            if msg.get_type() == "COMMAND_LONG" and msg.command == self.command:
                self.confirmations.append(msg.confirmation)
                if not self.lost:
                    self.lost = True
                    return True
        return False


def test_rov_gcs_resends_an_unacknowledged_command_with_the_confirmation_counted_and_says_how_many_tries(link):
    relay = link.iv.relays[1]
    relay.drop = lost = FirstCommandLost(mavlink.MAV_CMD_DO_SET_MODE)
    try:
        result = link.gcs.ok("mode", "STABILIZE")
    finally:
        relay.drop = None
    assert result["result"] == "ACCEPTED" and result["tries"] >= 2
    assert lost.confirmations == list(range(result["tries"]))   # 0 first, then each resend counted
    link.client.wait_mode("STABILIZE", timeout=10)
    # arm and disarm are acknowledged through the lossy link; the text output names the tries
    for command in ("arm", "disarm"):
        p = subprocess.run([ROV_GCS, "--connect", link.iv.url(1), "--timeout", "15", command],
                           capture_output=True, text=True, timeout=90)
        assert p.returncode == 0, p.stderr
        assert re.fullmatch(rf"command={command}  result=ACCEPTED  tries=\d+", p.stdout.strip()), p.stdout
    link.client.wait_armed(False, timeout=10)           # link 0 hears it too (1 Hz HEARTBEAT, 10 % lost)


def test_a_50_item_mission_uploaded_by_the_client_downloads_equal_with_rov_gcs(link, tmp_path):
    items = mission(link.client.mission.home_item(), offset=0.0)
    assert link.client.mission.upload(items)["items"] == 50
    out = tmp_path / "down.waypoints"
    assert link.gcs.ok("--timeout", "30", "mission", "download", str(out), timeout=180)["items"] == 50
    assert same_items(waypoints.read(out), items)


def test_a_50_item_mission_uploaded_by_rov_gcs_downloads_equal_with_the_client(link, tmp_path):
    items = mission(link.client.mission.home_item(), offset=10.0)
    path = tmp_path / "up.waypoints"
    waypoints.write(path, items)
    assert link.gcs.ok("--timeout", "30", "mission", "upload", str(path), timeout=180)["items"] == 50
    assert same_items(link.client.mission.download(), items)


def test_a_parameter_set_arriving_twice_is_applied_and_acknowledged_once_and_survives_a_power_cycle(link):
    iv, relay = link.iv, link.iv.relays[1]
    duplicated = relay.counts["duplicated"]
    relay.dup = 1.0          # every datagram that is not lost arrives twice: the PARAM_SET the vehicle echoed too
    try:
        p = subprocess.run([ROV_GCS, "--connect", iv.url(1), "--timeout", "30", "--json", "param", "set",
                            "WPNAV_SPEED", "75"], capture_output=True, text=True, timeout=120)
        time.sleep(1.0)      # the second copies land within the relay's 150 ms
    finally:
        relay.dup = IMPAIRMENTS["dup"]
    assert p.returncode == 0, p.stderr
    assert relay.counts["duplicated"] > duplicated
    lines = p.stdout.strip().splitlines()
    assert len(lines) == 1, p.stdout                                   # one result
    result = json.loads(lines[0])
    assert (result["command"], result["name"], result["value"]) == ("param set", "WPNAV_SPEED", 75.0)
    changes = [line for line in iv.log().splitlines() if "param WPNAV_SPEED = " in line]
    assert len(changes) == 1 and changes[0].endswith("param WPNAV_SPEED = 75"), changes   # one change
    assert link.stored()["WPNAV_SPEED"] == 75.0                        # in the store file
    # a power cycle: the process stops and starts again on the same store
    before_ms = link.client.latest["ATTITUDE"].time_boot_ms
    iv.restart()
    link.client.wait_for(lambda s: s["ATTITUDE"].time_boot_ms < before_ms, 120, "the vehicle to boot again")
    assert link.client.param.get("WPNAV_SPEED") == 75.0
