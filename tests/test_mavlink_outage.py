"""A 100 % outage longer than FS_GCS_TIMEOUT, through a seeded impairment relay (tests/impairment.py: 10 % loss
each way, 100 +- 50 ms, 2 % duplication before and after the outage), between a real rov-vehicle and the
gcs_tools client: the GCS failsafe fires FS_GCS_TIMEOUT after the last heartbeat the vehicle heard, and the
vehicle obeys a new command once the link is back.

rov-vehicle judges GCS loss on wall time (a ground station lives in wall time); at --speedup 1 simulated and wall
seconds are one, so the failsafe's timing is read in simulated seconds from the vehicle's own console: the
"GCS lost ... last heard at t=..." line (the autopilot's last GCS heartbeat) and the failsafe action's line.
"""
from __future__ import annotations

import re
import time

import pytest

from gcs_tools.client import Vehicle
from tests.impaired_vehicle import ImpairedVehicle

pytestmark = pytest.mark.slow

TIMEOUT_S = 3.0           # FS_GCS_TIMEOUT for this test [s]


def console_time(log: str, text: str) -> float:
    m = re.search(r"t=([\d.]+) s  " + re.escape(text), log)
    assert m, f"no {text!r} in the vehicle's console:\n{log[-3000:]}"
    return float(m.group(1))


def test_a_link_outage_longer_than_fs_gcs_timeout_fires_the_failsafe_on_time_and_control_comes_back(tmp_path):
    with ImpairedVehicle(tmp_path, loss=0.10, delay_s=0.10, jitter_s=0.05, dup=0.02, extra=("--depth", "2")) as iv:
        relay = iv.relays[0]
        with Vehicle(iv.url(), timeout=300) as v:
            v.wait_ready(timeout=300)
            v.timeout = 30
            v.param.set("FS_GCS_ENABLE", 3)                 # depth hold (ALT_HOLD)
            v.param.set("FS_GCS_TIMEOUT", TIMEOUT_S)
            v.set_mode("MANUAL")
            v.arm()
            time.sleep(1.0)                                 # a few heartbeats at 2 Hz through the lossy link
            seen_t = v.latest["ATTITUDE"].time_boot_ms / 1000.0   # the vehicle's time ~100 ms ago
            relay.loss = 1.0                                 # the link dies, both ways
            time.sleep(TIMEOUT_S + 2.0)
            relay.loss = 0.10                                # ... and comes back
            v.wait_for(lambda s: s["HEARTBEAT"].custom_mode == 2, 10, "the heartbeat to show ALT_HOLD")
            log = iv.log()
            lost = re.search(r"GCS lost: no heartbeat for 3 s \(FS_GCS_TIMEOUT, wall time\), last heard at "
                             r"t=([\d.]+) s", log)
            assert lost, log[-3000:]
            last_heard = float(lost.group(1))
            fired = console_time(log, "GCS Failsafe: holding depth")
            print(f"\nlast GCS heartbeat heard t={last_heard:.2f} s, failsafe t={fired:.1f} s: "
                  f"{fired - last_heard:.2f} s for FS_GCS_TIMEOUT {TIMEOUT_S:g} s")
            # the last heartbeat heard was one sent just before the cut (2 Hz, 10 % loss: within 1.5 s of it) ...
            assert seen_t - 1.5 <= last_heard <= seen_t + 0.5
            # ... and the failsafe acted FS_GCS_TIMEOUT after it, +- 0.5 s of simulated time
            assert fired - last_heard == pytest.approx(TIMEOUT_S, abs=0.5)
            assert v.armed and v.mode == "ALT_HOLD"
            # the link is back: the failsafe clears and a new command is obeyed
            deadline = time.monotonic() + 10
            while "GCS Failsafe Cleared" not in iv.log():
                assert time.monotonic() < deadline, iv.log()[-3000:]
                time.sleep(0.2)
            depth = v.position()[2]
            v.set_mode("GUIDED")
            v.set_depth(depth + 0.5)
            v.wait_depth(depth + 0.5, tol=0.15, timeout=30)
            assert v.mode == "GUIDED"
            v.disarm()
