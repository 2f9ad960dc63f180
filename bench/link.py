"""Ground-station flows over an impaired link: parameter download and a 50-item mission upload and download
through tests/impairment.py (seeded loopback relay) at 0, 10 and 30 % loss each way, 100 +- 50 ms delay and
2 % duplication, between a real rov-vehicle (--speedup 1, wiped store) and the gcs_tools client.

    .venv/bin/python bench/link.py                 # the three loss rates
    .venv/bin/python bench/link.py --loss 0.1      # one

Prints wall seconds per flow, or the client's clear timeout message when a flow did not finish.
Not done yet (issue 16): the same through MAVProxy, and the vehicle's CPU under a hostile 10,000 datagrams/s.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_tools.client import Vehicle  # noqa: E402
from gcs_tools.client.errors import GcsError  # noqa: E402
from gcs_tools.waypoints import Waypoint  # noqa: E402
from tests.gcs_helpers import free_port, start_vehicle, stop_vehicle  # noqa: E402
from tests.impairment import ImpairmentRelay  # noqa: E402

LOCAL_NED, NAV_WAYPOINT = 1, 16


def timed(what: str, fn) -> str:
    t0 = time.perf_counter()
    try:
        fn()
    except GcsError as exc:
        return f"{what}: failed after {time.perf_counter() - t0:.1f} s ({exc})"
    return f"{what} {time.perf_counter() - t0:.1f} s"


def run(loss: float, timeout: float) -> str:
    gcs_port = free_port()
    relay = ImpairmentRelay(gcs_port, loss=loss, delay_s=0.10, jitter_s=0.05, dup=0.02, seed=16)
    with tempfile.TemporaryDirectory() as tmp:
        proc = start_vehicle(Path(tmp) / "store", relay.vehicle_port, "--no-zenoh", "-w", speedup=1)
        try:
            with Vehicle(f"udpin:127.0.0.1:{gcs_port}", timeout=300) as v:
                v.wait_ready(timeout=300)
                v.timeout = timeout
                items = [v.mission.home_item()] + [Waypoint(seq=i, frame=LOCAL_NED, command=NAV_WAYPOINT,
                                                            x=float(i), y=0.0, z=2.0) for i in range(1, 50)]
                got: dict = {}
                figures = [timed("params", lambda: got.update(params=v.param.fetch())),
                           timed("mission up", lambda: v.mission.upload(items)),
                           timed("mission down", lambda: got.update(mission=v.mission.download()))]
                same = len(got.get("mission", [])) == len(items)
                return (f"loss {loss * 100:4.0f} %: " + ", ".join(figures)
                        + f"; {len(got.get('params', {}))} parameters, mission {'equal length' if same else 'DIFFERS'}"
                        + f"; relay {relay.counts}")
        finally:
            stop_vehicle(proc)
            relay.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loss", type=float, action="append", help="loss each way, 0..1 (repeatable)")
    parser.add_argument("--timeout", type=float, default=60.0, help="client timeout per flow [s]")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f}")
    for loss in args.loss or [0.0, 0.1, 0.3]:
        print(run(loss, args.timeout), flush=True)


if __name__ == "__main__":
    main()
