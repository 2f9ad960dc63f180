"""The link benchmark of issue 16, printing figures (nothing asserted; goals are said to hold or not):

1. Ground-station flows over an impaired link: parameter download and a 50-item mission upload (and, for
   the client, download) through tests/impairment.py (seeded loopback relay) at 0, 10 and 30 % loss each
   way, 100 +- 50 ms delay and 2 % duplication, between a real rov-vehicle (--speedup 1, wiped store) and
   (a) the project's client (gcs_tools.client), (b) a real MAVProxy (mavproxy.py on stdin/stdout: `param
   fetch`, which MAVProxy does over MAVFTP, then `wp load` of a QGC WPL file; the upload is timed until the
   vehicle's store holds the 50 items).
2. A hostile peer: vehicle CPU seconds per simulated second, and simulated seconds per wall second, while a
   peer on a second link (udpin) sends 10,000 datagrams per second (random bytes, mutated frames, valid
   frames with hostile contents and out-of-order protocol steps: tests/test_mavlink_fuzz.py's generator),
   at --speedup 1 (goal: keeps real time) and at --speedup max (goal: at least half its undisturbed rate).

    .venv/bin/python bench/link.py                          # everything (about 10 min)
    .venv/bin/python bench/link.py --loss 0.3 --only client # one flow set
    .venv/bin/python bench/link.py --only hostile

Flows print wall seconds, or the clear timeout message when a flow did not finish.
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from gcs_tools.client import Vehicle  # noqa: E402
from gcs_tools.client.errors import GcsError  # noqa: E402
from gcs_tools.waypoints import Waypoint  # noqa: E402
from tests.gcs_helpers import free_port, start_vehicle, stop_vehicle  # noqa: E402
from tests.impairment import ImpairmentRelay  # noqa: E402
from tests.test_mavlink_clients import MavProxy  # noqa: E402
from tests.test_mavlink_receive_budget import Flood, flood_pool  # noqa: E402

LOCAL_NED, NAV_WAYPOINT = 1, 16
N_ITEMS = 50
HOME_LAT, HOME_LON = 47.397742, 8.545594         # rov-vehicle's default home
FLOOD_HZ = 10_000                                # hostile datagrams per wall second
ATTITUDE_ID = 30
Failed = pytest.fail.Exception                   # what MavProxy.expect raises (it is the tests' driver)


def timed(what: str, fn) -> str:
    t0 = time.perf_counter()
    try:
        fn()
    except (GcsError, Failed) as exc:
        first = str(exc).splitlines()[0]
        return f"{what}: failed after {time.perf_counter() - t0:.1f} s ({first})"
    return f"{what} {time.perf_counter() - t0:.1f} s"


def relay_for(loss: float) -> tuple[int, ImpairmentRelay]:
    gcs_port = free_port()
    return gcs_port, ImpairmentRelay(gcs_port, loss=loss, delay_s=0.10, jitter_s=0.05, dup=0.02, seed=16)


def client_flows(loss: float, timeout: float) -> str:
    gcs_port, relay = relay_for(loss)
    with tempfile.TemporaryDirectory() as tmp:
        proc = start_vehicle(Path(tmp) / "store", relay.vehicle_port, "--no-zenoh", "-w", speedup=1)
        try:
            with Vehicle(f"udpin:127.0.0.1:{gcs_port}", timeout=300) as v:
                v.wait_ready(timeout=300)
                v.timeout = timeout
                items = [v.mission.home_item()] + [Waypoint(seq=i, frame=LOCAL_NED, command=NAV_WAYPOINT,
                                                            x=float(i), y=0.0, z=2.0) for i in range(1, N_ITEMS)]
                got: dict = {}
                figures = [timed("params", lambda: got.update(params=v.param.fetch())),
                           timed("mission up", lambda: v.mission.upload(items)),
                           timed("mission down", lambda: got.update(mission=v.mission.download()))]
                same = len(got.get("mission", [])) == len(items)
                return (f"client   loss {loss * 100:3.0f} %: " + ", ".join(figures)
                        + f"; {len(got.get('params', {}))} parameters, mission {'equal length' if same else 'DIFFERS'}"
                        + f"; relay {relay.counts}")
        finally:
            stop_vehicle(proc)
            relay.close()


def write_wpl(path: Path) -> None:
    """QGC WPL 110: home, then N_ITEMS - 1 NAV_WAYPOINTs 2 m deep (GLOBAL_RELATIVE_ALT), 1 m apart northwards."""
    rows = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{HOME_LAT:.8f}\t{HOME_LON:.8f}\t0.000000\t1"]
    rows += [f"{i}\t0\t3\t16\t0\t0\t0\t0\t{HOME_LAT + i * 9e-6:.8f}\t{HOME_LON:.8f}\t-2.000000\t1"
             for i in range(1, N_ITEMS)]
    path.write_text("\n".join(rows) + "\n")


def stored_items(store: Path) -> int:
    try:
        return len(json.loads((store / "mission.json").read_text())["items"])
    except (FileNotFoundError, ValueError, KeyError):
        return 0


def mavproxy_flows(loss: float, timeout: float) -> str:
    """MAVProxy's `param fetch` (after the fetch it makes by itself on connecting) and `wp load`."""
    gcs_port, relay = relay_for(loss)
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "store"
        proc = start_vehicle(store, relay.vehicle_port, "--no-zenoh", "-w", speedup=1)
        mp = MavProxy(f"udpin:127.0.0.1:{gcs_port}", Path(tmp))
        got: dict = {}
        try:
            mp.expect(r"online system 1", timeout=300)
            first = timed("connect fetch", lambda: mp.expect(r"Received \d+ parameters", timeout=timeout))

            def fetch():
                mp.send("param fetch")
                m = mp.expect(r"Received (\d+) parameters( \(ftp\))?", timeout=timeout)
                got["params"], got["how"] = int(m.group(1)), " over MAVFTP" if m.group(2) else ""

            def upload():
                wpl = Path(tmp) / "mission.txt"
                write_wpl(wpl)
                mp.send(f"wp load {wpl}")
                deadline = time.monotonic() + timeout
                while stored_items(store) != N_ITEMS:
                    if time.monotonic() > deadline:
                        while not mp._new.empty():           # what MAVProxy printed since the last expect
                            mp.lines.append(mp._new.get_nowait() or "")
                        said = [line for line in mp.lines if "waypoint" in line.lower() or "mission" in line.lower()]
                        console = [line.split(" INFO ")[-1] for line in
                                   (Path(tmp) / "vehicle.log").read_text().splitlines() if "ission" in line]
                        raise Failed(f"the vehicle did not store {N_ITEMS} items within {timeout:g} s; MAVProxy's "
                                     f"last word on it: {said[-1].strip() if said else 'none'!r}; the vehicle's "
                                     f"console: {console[-3:]}")
                    time.sleep(0.02)
            figures = [first, timed("params", fetch), timed("mission up", upload)]
            return (f"MAVProxy loss {loss * 100:3.0f} %: " + ", ".join(figures)
                    + f"; {got.get('params', 0)} parameters{got.get('how', '')}; relay {relay.counts}")
        finally:
            mp.close()
            stop_vehicle(proc)
            relay.close()


# ---- the hostile peer --------------------------------------------------------------------------------------
class SimClock:
    """Reads the vehicle's ATTITUDE time_boot_ms from the raw MAVLink 2 frames of a udpout link (no full
    parse: at --speedup max the link carries thousands of messages per wall second)."""

    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.2)
        self.port = self.sock.getsockname()[1]
        self.sim_s = 0.0
        self._boot_s = self._before_boot = 0.0
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop:
            try:
                data = self.sock.recv(65535)
            except OSError:
                continue
            pos = 0
            while pos + 12 <= len(data) and data[pos] == 0xFD:
                length, incompat = data[pos + 1], data[pos + 2]
                if data[pos + 7] | data[pos + 8] << 8 | data[pos + 9] << 16 == ATTITUDE_ID:
                    payload = data[pos + 10:pos + 10 + length].ljust(4, b"\0")
                    boot_s = int.from_bytes(payload[:4], "little") / 1000.0
                    if boot_s < self._boot_s - 1.0:          # a hostile reboot command: time goes on
                        self._before_boot += self._boot_s
                    self._boot_s = boot_s
                    self.sim_s = self._before_boot + boot_s
                pos += 12 + length + (13 if incompat & 1 else 0)

    def close(self) -> None:
        self._stop = True
        self._thread.join(2)
        self.sock.close()


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")     # utime + stime


def hostile_run(speedup: str, hostile: bool, window_s: float, pool: list[bytes]) -> dict:
    """Simulated s per wall s, vehicle CPU s per simulated s, and the flood's achieved rate, over window_s."""
    clock = SimClock()
    hostile_port = free_port()
    flood = Flood(("127.0.0.1", hostile_port), hz=FLOOD_HZ, pool=pool) if hostile else None
    with tempfile.TemporaryDirectory() as tmp:
        proc = start_vehicle(Path(tmp) / "store", clock.port, "--no-zenoh", "-w",
                             "--mavlink", f"udpin:127.0.0.1:{hostile_port}", speedup=speedup)
        try:
            deadline = time.monotonic() + 300
            while clock.sim_s < 2.0:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError("the vehicle did not start streaming")
                time.sleep(0.1)
            if flood is not None:
                flood.start()
            time.sleep(3.0)                                          # settle
            w0, s0, c0 = time.monotonic(), clock.sim_s, cpu_s(proc.pid)
            time.sleep(window_s)
            w1, s1, c1 = time.monotonic(), clock.sim_s, cpu_s(proc.pid)
        finally:
            if flood is not None:
                flood.stop()
            stop_vehicle(proc)
            clock.close()
    return {"rate": (s1 - s0) / (w1 - w0), "cpu_per_sim_s": (c1 - c0) / (s1 - s0), "flood_hz": flood.rate if flood else 0.0}


def hostile_figures(window_s: float) -> list[str]:
    pool = flood_pool(20_000)
    lines, rates, core = [], {}, {}
    for speedup in ("1", "max"):
        for hostile in (False, True):
            r = hostile_run(speedup, hostile, window_s, pool)
            rates[speedup, hostile] = r["rate"]
            core[speedup, hostile] = r["rate"] * r["cpu_per_sim_s"]      # CPU s per wall s: the share it got
            what = f"hostile peer at {r['flood_hz']:.0f} datagrams/s" if hostile else "undisturbed"
            lines.append(f"--speedup {speedup:3s} {what:>38}: {r['rate']:6.2f} simulated s per wall s, vehicle CPU "
                         f"{r['cpu_per_sim_s'] * 1000:6.1f} ms per simulated s, {core[speedup, hostile] * 100:4.0f} % "
                         f"of a core (load {os.getloadavg()[0]:.1f})")
        flood_s = (core[speedup, True] - core[speedup, False] * rates[speedup, True] / rates[speedup, False])
        lines.append(f"--speedup {speedup}: the flood cost the vehicle {flood_s * 1000:.0f} ms of CPU per wall s "
                     f"({flood_s / FLOOD_HZ * 1e6:.1f} us per datagram)")
    real_time = rates["1", True] >= 0.99
    half = rates["max", True] >= 0.5 * rates["max", False]
    lines.append(f"goal at --speedup 1 (keeps real time, >= 0.99): {'holds' if real_time else 'FAILS'}; "
                 f"goal at --speedup max (>= half of {rates['max', False]:.1f}x): "
                 f"{'holds' if half else 'FAILS'} ({rates['max', True] / rates['max', False] * 100:.0f} %)")
    # On a busy machine the rates say how much CPU the vehicle was given; the flood's own CPU does not depend on it.
    lines.append(f"estimate (not measured): on a free core the flood's {flood_s * 1000:.0f} ms of CPU per wall s would "
                 f"leave the vehicle {max(0.0, 1.0 - flood_s) * 100:.0f} % of its --speedup max rate "
                 f"(vehicle got {core['max', False] * 100:.0f} % of a core undisturbed, load {os.getloadavg()[0]:.1f})")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--loss", type=float, action="append", help="loss each way, 0..1 (repeatable)")
    parser.add_argument("--timeout", type=float, default=120.0, help="timeout per flow [s]")
    parser.add_argument("--only", choices=("client", "mavproxy", "hostile"), action="append",
                        help="run only these parts (repeatable; default all)")
    parser.add_argument("--window", type=float, default=20.0, help="hostile-peer measuring window [wall s]")
    args = parser.parse_args()
    parts = args.only or ["client", "mavproxy", "hostile"]
    print(f"load average {os.getloadavg()[0]:.1f}", flush=True)
    for loss in args.loss or [0.0, 0.1, 0.3]:
        if "client" in parts:
            print(client_flows(loss, args.timeout), flush=True)
        if "mavproxy" in parts:
            print(mavproxy_flows(loss, args.timeout), flush=True)
    if "hostile" in parts:
        for line in hostile_figures(args.window):
            print(line, flush=True)


if __name__ == "__main__":
    main()
