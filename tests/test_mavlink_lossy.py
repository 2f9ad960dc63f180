"""30 % loss each way (100 +- 50 ms delay, 2 % duplication, seeded relays of tests/impairment.py): every
ground-station flow finishes, or fails with one clear line, and nothing is half-applied.

The vehicle is in-process (tests/mavlink_fixtures.py: rov-vehicle's own pacing loop at 1x, its endpoint on two
udpout links, each through its own relay), so what it holds is read from the vehicle itself, under its lock:
the parameters, the mode and the stored mission. Link 0 is for the gcs_tools client, link 1 for rov-gcs runs
and MAVProxy.
"""
from __future__ import annotations

import json
import re
import threading
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink.mission_protocol import UPLOAD_TIMEOUT_S, message_from_item
from gcs_tools import paramfile, waypoints
from gcs_tools.client import Vehicle
from gcs_tools.client.errors import TimedOut
from tests.gcs_helpers import Gcs, free_port
from tests.impaired_vehicle import Frames, mission, same_items
from tests.impairment import ImpairmentRelay
from tests.mavlink_fixtures import running_vehicle
from tests.mavproxy_process import MavProxy

pytestmark = pytest.mark.slow

IMPAIRMENTS = dict(loss=0.30, delay_s=0.10, jitter_s=0.05, dup=0.02)
HOME = (47.397742, 8.545594, 0.0)


class Lossy:
    def __init__(self, rv, relays, ports, client):
        self.rv, self.relays, self.ports, self.client = rv, relays, ports, client
        self.gcs = Gcs(ports[1])

    def held_mission(self) -> list:
        """The vehicle's stored mission, as waypoints."""
        with self.rv.lock:
            items = self.rv.vehicle.mission.items
        return [waypoints.from_message(message_from_item(i, 255, 190, True, -1)) for i in items]

    def clean(self):
        """A context in which link 0 loses nothing (to set up or check, not to test)."""
        relay = self.relays[0]

        class Clean:
            def __enter__(self):
                relay.loss = 0.0

            def __exit__(self, *exc):
                relay.loss = IMPAIRMENTS["loss"]
        return Clean()


@pytest.fixture(scope="module")
def lossy():
    ports = [free_port(), free_port()]
    relays = [ImpairmentRelay(p, seed=30 + i, **IMPAIRMENTS) for i, p in enumerate(ports)]
    try:
        with running_vehicle([f"udpout:127.0.0.1:{r.vehicle_port}" for r in relays], speedup=1.0, home=HOME,
                             eta=[0, 0, 2.0, 0, 0, 0]) as rv:
            with Vehicle(f"udpin:127.0.0.1:{ports[0]}", timeout=60) as v:
                yield Lossy(rv, relays, ports, v)
    finally:
        for r in relays:
            r.close()


def one_line_failure(code: int, err: str) -> None:
    """A flow that did not finish: exit 4 (timed out) or 1 (refused) and one line on stderr saying so (under
    --json, {"error", "exit_code"})."""
    assert code in (1, 4) and len(err.splitlines()) == 1, (code, err)
    error = json.loads(err)
    assert error["exit_code"] == code and error["error"].startswith("rov-gcs: "), err


def test_parameter_list_and_set_at_30_percent_loss_finish_or_fail_in_one_line(lossy):
    code, result, err = lossy.gcs.run("--timeout", "10", "param", "show", timeout=120)
    with lossy.rv.lock:
        held = dict(lossy.rv.vehicle.params.items())
    if code == 0:
        assert set(result["params"]) == set(held)
        assert all(result["params"][n] == pytest.approx(float(v), rel=1e-6, abs=1e-6)
                   for n, v in held.items() if not n.startswith("STAT_"))
    else:
        one_line_failure(code, err)
    code, result, err = lossy.gcs.run("--timeout", "10", "param", "set", "WPNAV_SPEED", "80", timeout=120)
    time.sleep(0.5)                                  # a PARAM_SET in flight lands within the relay's delay
    with lossy.rv.lock:
        now = lossy.rv.vehicle.params["WPNAV_SPEED"]
    if code == 0:
        assert result["value"] == 80.0 and now == 80.0
    else:
        one_line_failure(code, err)
        assert now in (held["WPNAV_SPEED"], 80.0)    # the old value or the new one, nothing else


def test_mavproxy_param_fetch_at_30_percent_loss_gets_the_full_list_with_the_vehicles_values(lossy, tmp_path):
    mp = MavProxy(f"udpin:127.0.0.1:{lossy.ports[1]}", tmp_path)
    try:
        mp.expect(r"online system 1", timeout=60)
        t0 = time.monotonic()
        mp.send("param fetch")
        n = int(mp.expect(r"Received (\d+) parameters", timeout=90).group(1))
        took = time.monotonic() - t0
        # MAVProxy keeps one parameter table per (sysid, compid) and fetches on its own at connect too, so the
        # "Received" line seen may belong to another table or fetch than the one `param save` writes (seen once
        # in CI: "Saved 0"). Ask the table that is saved; if it is short, fetch again, as a MAVProxy user would.
        for _ in range(2):
            mp.send("param status")
            have, count = map(int, mp.expect(r"Have (\d+)/(\d+) params").groups())
            if have == count == n:
                break
            print(f"\nMAVProxy's table holds {have}/{count} after 'Received {n}': fetching again\n" + mp.tail(40))
            mp.send("param fetch")
            n = int(mp.expect(r"Received (\d+) parameters", timeout=90).group(1))
        saved = tmp_path / "mavproxy.parm"
        mp.send(f"param save {saved}")
        assert int(mp.expect(r"Saved (\d+) parameters to " + re.escape(str(saved))).group(1)) == n, mp.tail(60)
    finally:
        mp.close()
    with lossy.rv.lock:
        held = dict(lossy.rv.vehicle.params.items())
    got = {e.name: e.value for e in paramfile.read(saved)}
    assert set(got) == set(held)
    assert all(got[n] == pytest.approx(float(np.float32(v)), rel=1e-6, abs=1e-6)
               for n, v in held.items() if not n.startswith("STAT_"))
    print(f"\nMAVProxy param fetch at 30 % loss: {n} parameters in {took:.1f} s")


def test_commands_at_30_percent_loss_are_acknowledged_after_retries_or_fail_in_one_line(lossy):
    tries = []
    for mode in ("STABILIZE", "MANUAL", "STABILIZE", "MANUAL"):
        code, result, err = lossy.gcs.run("--timeout", "10", "mode", mode, timeout=120)
        if code == 0:
            tries.append(result["tries"])
            with lossy.rv.lock:
                assert lossy.rv.vehicle.autopilot.mode.name == mode
        else:
            one_line_failure(code, err)
    assert tries, "no command finished at 30 % loss"
    print(f"\nmode changes at 30 % loss: tries {tries}")


def test_a_50_item_mission_upload_at_30_percent_loss_replaces_the_old_one_whole_or_not_at_all(lossy, tmp_path):
    with lossy.clean():
        old = mission(lossy.client.mission.home_item(), offset=0.0, n=5)
        lossy.client.mission.upload(old)
    new = mission(lossy.client.mission.home_item(), offset=20.0)
    path = tmp_path / "new.waypoints"
    waypoints.write(path, new)
    t0 = time.monotonic()
    code, result, err = lossy.gcs.run("--timeout", "10", "mission", "upload", str(path), timeout=300)
    took = time.monotonic() - t0
    if code != 0:
        time.sleep(UPLOAD_TIMEOUT_S + 1)    # an upload the vehicle still waits on ends (cancelled) meanwhile
    held = lossy.held_mission()
    if code == 0:
        assert result["items"] == 50 and same_items(held, new)
    else:
        one_line_failure(code, err)
        assert same_items(held, old) or same_items(held, new), [w.seq for w in held]
    print(f"\n50-item upload at 30 % loss: exit {code} after {took:.1f} s {err}")


def test_a_mission_download_at_30_percent_loss_is_equal_or_fails_in_one_line(lossy, tmp_path):
    held = lossy.held_mission()
    out = tmp_path / "down.waypoints"
    t0 = time.monotonic()
    code, result, err = lossy.gcs.run("--timeout", "10", "mission", "download", str(out), timeout=300)
    took = time.monotonic() - t0
    if code == 0:
        assert result["items"] == len(held) and same_items(waypoints.read(out), held)
    else:
        one_line_failure(code, err)
        assert not out.exists()
    print(f"\n{len(held)}-item download at 30 % loss: exit {code} after {took:.1f} s {err}")


class CutMidUpload:
    """A relay `drop` filter: once the vehicle asks for item `seq` of an upload, the link dies both ways."""

    def __init__(self, seq: int):
        self.seq, self.cut_at = seq, None
        self.frames = Frames()

    def __call__(self, direction: str, data: bytes) -> bool:
        if self.cut_at is None and direction == "down":
            if any(m.get_type() == "MISSION_REQUEST_INT" and m.seq >= self.seq for m in self.frames(data)):
                self.cut_at = time.monotonic()
        return self.cut_at is not None


def test_an_upload_cut_off_mid_way_leaves_the_previous_mission_intact_on_the_vehicle(lossy):
    client, relay = lossy.client, lossy.relays[0]
    with lossy.clean():
        old = mission(client.mission.home_item(), offset=-10.0, n=5)
        client.mission.upload(old)
    assert same_items(lossy.held_mission(), old)
    new = mission(client.mission.home_item(), offset=30.0)
    relay.drop = cut = CutMidUpload(20)
    failure = []
    upload = threading.Thread(target=lambda: failure.append(_upload_error(client, new)))
    upload.start()
    try:
        while upload.is_alive():                       # the vehicle holds the old mission all along
            assert same_items(lossy.held_mission(), old)
            time.sleep(0.2)
        assert cut.cut_at is not None, f"the upload ended before the cut: {failure}"
        assert isinstance(failure[0], TimedOut) and "mission upload: no answer" in str(failure[0]), failure
        print(f"\ncut at item 20 of 50: {failure[0]}")
        # the vehicle gives up UPLOAD_TIMEOUT_S after the last item it got, and still has the old mission
        time.sleep(max(0.0, cut.cut_at + UPLOAD_TIMEOUT_S + 1.0 - time.monotonic()))
        with lossy.rv.lock:
            assert lossy.rv.endpoint.missions.uploading_peer is None
        assert same_items(lossy.held_mission(), old)
    finally:
        relay.drop = None
    with lossy.clean():                                # and a ground station downloads the old one
        assert same_items(client.mission.download(), old)


def _upload_error(client, items):
    try:
        client.mission.upload(items, timeout=5)
    except TimedOut as exc:
        return exc
    return None
