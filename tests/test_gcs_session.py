"""`rov-gcs session`: a ground station that stays on the link, so that separate rov-gcs runs, with gaps between
them longer than FS_GCS_TIMEOUT (a loaded machine's start-up), do not trip the vehicle's GCS failsafe; the
other runs go through it by themselves. Stopped, the failsafe counts again (the control). A stale
announcement (its process gone) is ignored.

A real rov-vehicle (wall-time GCS failsafe, FS_GCS_ENABLE 2 disarms) and real rov-gcs processes on loopback."""
from __future__ import annotations

import json
import subprocess
import time

import pytest

from gcs_tools.client import sessions
from tests.gcs_helpers import ROV_GCS, Gcs, Lines, free_port, start_vehicle, stop_vehicle

pytestmark = pytest.mark.slow

GAP_S = 5.0                  # wall seconds between two runs: a slow start-up, longer than FS_GCS_TIMEOUT
TIMEOUT_S = "2"              # FS_GCS_TIMEOUT for these tests [s]


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    port = free_port()
    proc = start_vehicle(tmp_path_factory.mktemp("session") / "store", port, "--no-zenoh", speedup=2)
    try:
        gcs = Gcs(port)
        gcs.wait_up()
        gcs.ok("param", "set", "FS_GCS_ENABLE", "2")          # disarm on GCS loss
        gcs.ok("param", "set", "FS_GCS_TIMEOUT", TIMEOUT_S)
        yield gcs
    finally:
        stop_vehicle(proc)


def test_a_stale_announcement_is_ignored(vehicle):
    gone = subprocess.Popen(["true"])
    gone.wait()
    sessions.announce(vehicle.url, "udpout:127.0.0.1:9")       # as a session killed with SIGKILL leaves it
    path = sessions.path(vehicle.url)
    text = json.loads(path.read_text())
    path.write_text(json.dumps(dict(text, pid=gone.pid)))
    status = vehicle.ok("status")
    assert "session_pid" not in status                          # straight to the vehicle
    assert not path.exists()


def test_a_session_keeps_the_vehicle_armed_between_runs_and_its_end_lets_the_failsafe_act(vehicle):
    session = subprocess.Popen([ROV_GCS, "--connect", vehicle.url, "--json", "session"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        Lines(session.stderr).wait_for("rov-gcs session: holding", 120)
        status = vehicle.ok("status")
        assert status["session_pid"] == session.pid             # this run went through the session
        code, _, err = vehicle.run("arm")
        assert code == 0, err
        assert "no rov-gcs session holds" not in err
        for _ in range(2):
            time.sleep(GAP_S)                                   # no rov-gcs run: only the session beats
            assert vehicle.ok("status")["armed"] is True
        stopped = vehicle.ok("session", "--stop")
        assert stopped["stopped"] == session.pid
        assert session.wait(30) == 0
        assert json.loads(session.stdout.read())["frames_relayed"] > 0
    finally:
        if session.poll() is None:
            session.kill()
            session.wait()
    assert not sessions.path(vehicle.url).exists()
    time.sleep(GAP_S)                                           # nothing beats now
    status = vehicle.ok("status")
    assert "session_pid" not in status
    assert status["armed"] is False, "without the session the GCS failsafe should have disarmed the vehicle"
    # without a session, arming says what keeps the failsafe off between runs
    code, _, err = vehicle.run("arm")
    assert code == 0 and "no rov-gcs session holds this link" in err and "`rov-gcs session`" in err
    vehicle.ok("disarm")


def test_a_second_session_on_the_link_is_refused_in_one_line(vehicle):
    session = subprocess.Popen([ROV_GCS, "--connect", vehicle.url, "session"], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
    try:
        Lines(session.stderr).wait_for("rov-gcs session: holding", 120)
        code, _, err = vehicle.run("session", json_out=False)
        assert code == 3 and err == f"rov-gcs: a rov-gcs session (pid {session.pid}) already holds {vehicle.url}"
    finally:
        session.terminate()
        session.wait(30)
    assert vehicle.ok("session", "--stop")["stopped"] is None
