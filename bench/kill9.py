"""100 `kill -9` of a real rov-vehicle at seeded random instants while a ground station writes parameter
bursts and uploads missions; at each restart the store and the stored mission must be valid and hold every
write the vehicle acknowledged before the kill.

    .venv/bin/python bench/kill9.py                  # 100 kills
    .venv/bin/python bench/kill9.py --kills 10 --seed 3

Each round: start the vehicle on the same store directory (no -w after the first), check it, then write in a
loop (a burst of PARAM_SETs to random parameters, each waiting for its PARAM_VALUE echo; then a mission upload
of 2..60 items ending in its MISSION_ACK) until a timer kills the vehicle with SIGKILL 0.2..3 s (seeded)
into the writes. A write counts as acknowledged when the client got its echo / final ACK. After the next
start:
- the store files parse: params.parm with no problem, mission.json as the mission checks accept (and the
  vehicle's log has no "corrupt" report);
- each parameter written holds its last acknowledged value, or a value sent after it whose echo the kill
  cut off (read back over MAVLink with PARAM_REQUEST_READ, and in the file);
- the stored mission (downloaded over MAVLink, and in mission.json) is the last acknowledged upload, or an
  upload whose final ACK the kill cut off: never a mix, never a part.
Prints a line per 10 kills and the totals; exit code 1 if any check failed.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from autopilot.params import files, registry  # noqa: E402
from gcs_tools.client import GcsError, M, Vehicle  # noqa: E402
from gcs_tools.waypoints import Waypoint  # noqa: E402
from tests.gcs_helpers import free_port, start_vehicle  # noqa: E402

HOME = Waypoint(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, x=47.397742, y=8.545594, z=0.0)
# parameters that only change how the (disarmed) vehicle would fly: name -> (min, max), integers in range
WRITABLE = {"CIRCLE_RADIUS": (50, 20000), "CIRCLE_RATE": (-90, 90), "PILOT_SPEED": (10, 500),
            "PILOT_SPEED_UP": (20, 500), "PILOT_SPEED_DN": (0, 500), "PILOT_YAW_RATE": (5, 180),
            "WPNAV_ACCEL": (50, 500), "WPNAV_SPEED": (20, 500)}


def mission_items(upload: int, n: int) -> list[Waypoint]:
    """n items (home first); upload number in every waypoint's east coordinate, so a mix would show."""
    return [HOME] + [Waypoint(i, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, x=float(i), y=float(upload), z=2.0)
                     for i in range(1, n)]


def signature(items) -> tuple:
    """What identifies a stored mission: each item's place (rounded as MISSION_ITEM_INT carries it)."""
    return tuple((round(float(w.x), 3), round(float(w.y), 3), round(float(w.z), 3)) for w in items[1:])


class Ledger:
    """What the vehicle acknowledged, and what was sent after it (which the kill may or may not have kept)."""

    def __init__(self):
        self.acked: dict[str, float] = {}            # name -> last echoed value
        self.pending: dict[str, set[float]] = {}     # name -> values sent since
        self.mission: tuple = ()                     # signature of the last accepted upload
        self.pending_missions: list[tuple] = []
        self.writes = self.uploads = 0

    def param_ok(self, name: str, value: float | None) -> bool:
        return value in {self.acked.get(name)} | self.pending.get(name, set())

    def mission_ok(self, sig: tuple) -> bool:
        return sig == self.mission or sig in self.pending_missions


def work(v: Vehicle, ledger: Ledger, rng: random.Random, dead: threading.Event) -> None:
    """Parameter bursts and mission uploads until the vehicle is killed (then the next call fails)."""
    while not dead.is_set():
        for _ in range(rng.randint(5, 30)):
            name = rng.choice(sorted(WRITABLE))
            value = float(rng.randint(*WRITABLE[name]))
            ledger.pending.setdefault(name, set()).add(value)      # before sending: the kill may keep it
            v.param.set(name, value)
            ledger.acked[name] = value
            ledger.pending[name] = set()
            ledger.writes += 1
        upload = ledger.uploads + 1
        items = mission_items(upload, rng.randint(2, 60))
        sig = signature(items)
        ledger.pending_missions.append(sig)
        v.mission.upload(items)
        ledger.mission, ledger.pending_missions = sig, []
        ledger.uploads += 1


def check_store(store: Path, ledger: Ledger) -> list[str]:
    """The files as the killed vehicle left them."""
    problems = []
    try:
        entries, bad = files.parse((store / "params.parm").read_bytes(), files.PARM)
    except FileNotFoundError:
        entries, bad = [], []
    if bad:
        problems.append(f"params.parm does not parse: {bad[:2]}")
    stored = {e.name: float(e.value) for e in entries}
    defaults = {d.name: float(d.default) for d in registry.collect()}
    for name in ledger.acked:
        value = stored.get(name, defaults[name])
        if not ledger.param_ok(name, value):
            problems.append(f"params.parm: {name} {value:g}, acknowledged {ledger.acked[name]:g}")
    try:
        data = json.loads((store / "mission.json").read_text())
        sig = signature([Waypoint(0, 0, 0)] + [Waypoint(r["seq"], r["frame"], r["command"], x=r["x"], y=r["y"],
                                                         z=r["z"]) for r in data["items"][1:]])
        if not ledger.mission_ok(sig):
            problems.append(f"mission.json: {len(data['items'])} items not the acknowledged mission")
    except FileNotFoundError:
        if ledger.mission:
            problems.append("mission.json missing after an acknowledged upload")
    except (ValueError, KeyError, TypeError) as e:
        problems.append(f"mission.json does not parse: {e}")
    return problems


def check_vehicle(v: Vehicle, ledger: Ledger) -> list[str]:
    """What the restarted vehicle says it holds; then its values become the ledger's baseline."""
    problems = []
    for name in sorted(ledger.acked):
        value = v.param.get(name)
        if not ledger.param_ok(name, value):
            problems.append(f"vehicle: {name} {value:g}, acknowledged {ledger.acked[name]:g}")
        ledger.acked[name], ledger.pending[name] = value, set()
    sig = signature(v.mission.download()) if ledger.mission or ledger.pending_missions else ()
    if not ledger.mission_ok(sig):
        problems.append(f"vehicle: stored mission of {len(sig) + 1} items is not the acknowledged one")
    ledger.mission, ledger.pending_missions = sig, []
    return problems


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--kills", type=int, default=100)
    p.add_argument("--seed", type=int, default=16)
    args = p.parse_args()
    rng = random.Random(args.seed)
    ledger = Ledger()
    problems: list[str] = []
    t0 = time.monotonic()
    print(f"load average {os.getloadavg()[0]:.1f}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "store"
        for kill in range(args.kills + 1):            # the last start only checks
            port = free_port()
            proc = start_vehicle(store, port, "--no-zenoh", *(["-w"] if kill == 0 else []), speedup=1)
            dead = threading.Event()
            try:
                with Vehicle(f"udpin:127.0.0.1:{port}", timeout=120) as v:
                    v.timeout = 3         # on loopback an echo takes milliseconds; after a kill, 3 s lost
                    log = (Path(tmp) / "vehicle.log").read_text()
                    found = check_vehicle(v, ledger) + [f"log: {line}" for line in log.splitlines()
                                                        if "corrupt" in line.lower()]
                    problems += [f"restart {kill}: {p}" for p in found]
                    if kill == args.kills:
                        break
                    delay = rng.uniform(0.2, 3.0)
                    timer = threading.Timer(delay, lambda: (os.kill(proc.pid, signal.SIGKILL), dead.set()))
                    timer.start()
                    try:
                        work(v, ledger, rng, dead)
                    except GcsError as e:
                        if not dead.is_set():
                            problems.append(f"round {kill}: {e} (before the kill)")
                    timer.join()
            finally:
                if proc.poll() is None:
                    proc.kill()
                proc.wait()
            problems += [f"after kill {kill + 1}: {p}" for p in check_store(store, ledger)]
            if (kill + 1) % 10 == 0:
                print(f"{kill + 1} kills, {ledger.writes} parameter writes and {ledger.uploads} mission uploads "
                      f"acknowledged, {len(problems)} problems, {time.monotonic() - t0:.0f} s wall", flush=True)
    print(f"{args.kills} kill -9s (seed {args.seed}): {ledger.writes} acknowledged parameter writes, "
          f"{ledger.uploads} acknowledged mission uploads; {len(problems)} problems")
    for line in problems[:20]:
        print("  " + line)
    print("goal (store and mission valid, every acknowledged write kept): " + ("holds" if not problems else "FAILED"))
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
