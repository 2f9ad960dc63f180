"""rov-vehicle's console and start-up as a newcomer meets them: how to connect, one line per event, and a start
that cannot happen (a store, a port or a zenoh endpoint in use; a start out of the water) refused in one line
naming the option that fixes it, with no traceback."""
from __future__ import annotations

import logging
import socket
import subprocess
import sys

import pytest

from sim.sitl import SimulatedVehicle
from sim.sitl.console import Console, client_hints, connect_lines
from tests.gcs_helpers import free_port
from tests.sitl_helpers import aligned_vehicle


def rov_vehicle(tmp_path, *args, timeout=120):
    cmd = [sys.executable, "-m", "sim.sitl", "--speedup", "max", "--duration", "0.2", "--no-warmup", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=tmp_path,
                          env={"HOME": str(tmp_path), "PATH": "/usr/bin:/bin"})


def assert_one_line_refusal(proc, *words):
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("rov-vehicle: ")
    for w in words:
        assert w in lines[0], lines[0]
    assert "Traceback" not in proc.stderr + proc.stdout and "Exception ignored" not in proc.stderr


@pytest.mark.slow
def test_a_second_vehicle_on_the_same_store_says_which_option_fixes_it(tmp_path):
    store = tmp_path / "store"
    holder = subprocess.Popen([sys.executable, "-m", "sim.sitl", "--no-zenoh", "--no-warmup", "--store", str(store),
                               "--mavlink", f"udpout:127.0.0.1:{free_port()}"],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        for line in holder.stdout:              # its start-up lines: the store is locked by now
            if "running at" in line:
                break
        second = rov_vehicle(tmp_path, "--no-zenoh", "--store", str(store),
                             "--mavlink", f"udpout:127.0.0.1:{free_port()}")
        assert_one_line_refusal(second, str(store), "in use", "--instance 1", "--store")
    finally:
        holder.terminate()
        holder.wait(20)


@pytest.mark.slow
def test_a_zenoh_endpoint_in_use_is_named_with_its_fixes(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        endpoint = f"tcp/127.0.0.1:{taken.getsockname()[1]}"
        proc = rov_vehicle(tmp_path, "--zenoh-listen", endpoint, "--mavlink", f"udpout:127.0.0.1:{free_port()}")
    assert_one_line_refusal(proc, endpoint, "in use", "--zenoh-listen", "--no-zenoh", "--instance")


@pytest.mark.slow
def test_a_mavlink_port_in_use_is_named_with_its_fixes(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        url = f"udpin:127.0.0.1:{taken.getsockname()[1]}"
        proc = rov_vehicle(tmp_path, "--no-zenoh", "--mavlink", url)
    assert_one_line_refusal(proc, url, "in use", "--mavlink", "--instance")


@pytest.mark.slow
@pytest.mark.parametrize("args,words", [
    (["--depth", "-5"], ["--depth -5", "above the surface"]),
    (["--seafloor", "-1"], ["--seafloor -1", "above the surface"]),
    (["--seafloor", "10", "--depth", "20"], ["--seafloor 10", "--depth 20"]),
])
def test_a_start_out_of_the_water_is_refused_in_one_line(tmp_path, args, words):
    assert_one_line_refusal(rov_vehicle(tmp_path, "--no-zenoh", *args), *words)


@pytest.mark.slow
def test_a_signing_key_that_cannot_be_read_is_named_in_one_line(tmp_path):
    missing = tmp_path / "no-such.key"
    assert_one_line_refusal(rov_vehicle(tmp_path, "--no-zenoh", "--signing-key", str(missing)),
                            f"--signing-key {missing}: cannot read: No such file or directory")
    assert not (tmp_path / ".local").exists()          # before anything started: no store was made


@pytest.mark.slow
def test_instance_n_offsets_sysid_ports_and_store_as_ardupilot_sitl(tmp_path):
    proc = rov_vehicle(tmp_path, "--instance", "2", "--no-zenoh")
    assert proc.returncode == 0, proc.stderr
    assert "udpout:127.0.0.1:14570 (sysid 3)" in proc.stderr
    assert "rov-gcs --connect udpin:127.0.0.1:14570" in proc.stderr
    assert (tmp_path / ".local/share/rov-sitl/sysid-3/params.parm").exists()


@pytest.mark.slow
def test_wipe_is_announced_and_starts_on_defaults(tmp_path):
    store = tmp_path / "store"
    store.mkdir()
    (store / "params.parm").write_text("FS_GCS_TIMEOUT 60\nSTAT_BOOTCNT 7\n")
    proc = rov_vehicle(tmp_path, "--no-zenoh", "-w", "--store", str(store), "--mavlink",
                       f"udpout:127.0.0.1:{free_port()}")
    assert proc.returncode == 0, proc.stderr
    assert "Param store wiped: defaults" in proc.stderr
    assert "FS_GCS_TIMEOUT" not in (store / "params.parm").read_text()
    assert "STAT_BOOTCNT     1" in (store / "params.parm").read_text()


def test_connect_hints_for_each_kind_of_link():
    assert client_hints("udpout:127.0.0.1:14550")[:2] == ("udpin:127.0.0.1:14550",) * 2
    assert "by default" in client_hints("udpout:127.0.0.1:14550")[2]
    assert client_hints("udpin:0.0.0.0:14600")[1] == "udpout:0.0.0.0:14600"
    assert client_hints("tcpin:127.0.0.1:5760")[1] == "tcp:127.0.0.1:5760"
    lines = connect_lines(["udpout:127.0.0.1:14560"], 2, ["tcp/127.0.0.1:7448"])
    assert "mavproxy.py --master udpin:127.0.0.1:14560" in lines[0] and "port 14560" in lines[0]
    assert "rov/2/**" in lines[1] and "tcp/127.0.0.1:7448" in lines[1]


def test_the_console_prints_one_line_per_event(caplog, tmp_path):
    caplog.set_level(logging.INFO, logger="rov-vehicle")
    parm = tmp_path / "gains.parm"
    parm.write_text("PSC_POSZ_P 2.5\nSTAT_BOOTCNT 9\n")
    v = SimulatedVehicle(store=None, eta=[0, 0, 2.0, 0, 0, 0], params=parm)
    Console(v).attach()
    v.arm()                                     # refused: the EKF is not aligned yet
    v.run(5.0)
    v.params["FS_GCS_TIMEOUT"] = 0.5
    v.gcs_heartbeat()
    v.set_mode("ALT_HOLD")
    v.arm()
    v.run(1.0)                                  # the GCS goes quiet: lost, and the failsafe disarms
    lines = [r.getMessage() for r in caplog.records]
    text = "\n".join(lines)
    expected = ["loaded", "1 changed (PSC_POSZ_P); read-only skipped: STAT_BOOTCNT", "PreArm: EKF attitude",
                "param FS_GCS_TIMEOUT = 0.5", "GCS connected (sysid 255)", "mode ALT_HOLD", "Arming motors",
                "GCS lost: no heartbeat for 0.5 s", "GCS Failsafe: disarming", "Disarming motors"]
    for words in expected:
        assert sum(words in line for line in lines) == 1, (words, text)
    order = [next(i for i, line in enumerate(lines) if w in line) for w in expected]
    assert order == sorted(order), text


def test_the_console_announces_a_mission_start_and_its_completion(caplog):
    from autopilot.mission import MissionItem
    caplog.set_level(logging.INFO, logger="rov-vehicle")
    v = aligned_vehicle(depth=2.0)
    Console(v).attach()
    v.mission.set_items([MissionItem.waypoint_ned(0, 0.0, 0.0, 0.0),
                         MissionItem.waypoint_ned(1, 1.0, 0.0, 2.0, radius_m=0.5)])
    v.set_mode("GUIDED")
    v.arm()
    assert v.autopilot.mission_start()
    v.run(60.0, until=lambda veh: veh.autopilot.runner.complete)
    v.run(0.1)
    text = "\n".join(r.getMessage() for r in caplog.records)
    assert "mode AUTO: mission started, 1 items" in text and "Mission complete" in text


@pytest.mark.slow
def test_a_bad_parameter_file_is_one_line_with_every_problem(tmp_path):
    bad = tmp_path / "bad.parm"
    bad.write_text("FS_GCS_TIMEOUT 500\nNO_SUCH_PARAM 1\n")
    proc = rov_vehicle(tmp_path, "--no-zenoh", "--params", str(bad), "--store", str(tmp_path / "s"))
    assert_one_line_refusal(proc, "line 1", "FS_GCS_TIMEOUT", "line 2", "NO_SUCH_PARAM", "nothing applied")
