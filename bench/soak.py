"""A day at sea: a real rov-vehicle at --speedup max for HOURS of simulated time (default 24) with a ground
station attached and ArduSub's default streams on, a helix mission flown in a loop under a water current,
and a parameter written every simulated minute. Prints an hourly line and, at the end, the figures the
issue asks for and whether each goal holds:

- RSS growth of the vehicle process after the first simulated hour (goal < 5 %), from /proc/PID/status;
- no NaN in any field of any message the vehicle sent, no error, traceback or NaN in its log (its warnings,
  such as the battery running low after some hours, are counted and shown);
- every stream at its rate at the end: each default stream's rate over the last complete 10 simulated
  minutes (counted against the vehicle's own time_boot_ms), within 5 % of ArduSub's default rate;
- every write in the store: after each PARAM_VALUE echo the store file (params.parm) holds the value
  written, and after the vehicle stops the store holds the last one.

    .venv/bin/python bench/soak.py --hours 0.5                     # a short run
    .venv/bin/python bench/soak.py --wall-limit 60                 # at most an hour of wall time
    nice -n 10 .venv/bin/python bench/soak.py > soak.log 2>&1 &    # the full day (~40x real time: ~40 min)

The ground station is the project's client (gcs_tools.client.Vehicle, on pymavlink) on udpin; the vehicle
sends to it (udpout). Figures are printed, not asserted; the exit code is 1 if a goal failed.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import signal
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from autopilot.mavlink.messages import BUILDERS  # noqa: E402
from autopilot.mavlink.streams import default_intervals  # noqa: E402
from autopilot.params import files, registry  # noqa: E402
from gcs_tools.client import GcsError, M, Vehicle  # noqa: E402
from gcs_tools.waypoints import Waypoint  # noqa: E402
from tests.gcs_helpers import free_port, start_vehicle, stop_vehicle  # noqa: E402

RATE_WINDOW_S = 600.0          # the end-of-run stream rates are counted over the last 10 simulated minutes
RATE_TOLERANCE = 0.05
WRITE_PARAM = "CIRCLE_RADIUS"  # used only in CIRCLE mode: writing it does not disturb the AUTO mission [cm]
RADIUS_M, TURNS, TOP_M, BOTTOM_M, SPEED = 10.0, 2.0, 2.0, 6.0, 0.5
LOG_PROBLEMS = re.compile(r"ERROR|CRITICAL|Traceback|Exception|\bnan\b|\binf\b", re.IGNORECASE)
LOG_WARNING = re.compile(r" WARNING (.*)")      # the vehicle's own warnings (e.g. the battery running low)


class SoakStation(Vehicle):
    """The client, counting every message of the vehicle as the reader thread receives it: per-type counts
    in the current rate window, NaN fields, MAVLink sequence gaps, and the vehicle's clock (time_boot_ms)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.sim_s = 0.0
        self.window_start = None
        self.window_counts: Counter = Counter()
        self.messages = 0
        self.nan_fields: Counter = Counter()
        self.seq_gaps = 0
        self._last_seq = None

    def _from_vehicle(self, msg) -> bool:
        ours = super()._from_vehicle(msg)
        if ours:
            self._tally(msg)
        return ours

    def _tally(self, msg) -> None:
        self.messages += 1
        kind = msg.get_type()
        seq = msg.get_seq()
        if self._last_seq is not None:
            self.seq_gaps += (seq - self._last_seq - 1) % 256
        self._last_seq = seq
        boot_ms = getattr(msg, "time_boot_ms", None)
        if boot_ms is not None and kind != "TIMESYNC":
            self.sim_s = max(self.sim_s, boot_ms / 1000.0)
        if self.window_start is not None:
            self.window_counts[kind] += 1
        for name in msg._fieldnames:
            value = getattr(msg, name)
            values = value if isinstance(value, (list, tuple)) else (value,)
            if any(isinstance(v, float) and not math.isfinite(v) for v in values):
                self.nan_fields[f"{kind}.{name}"] += 1

    def next_rate_window(self) -> tuple[dict, float]:
        """Close the current rate window (its counts and span [simulated s]) and open the next one."""
        with self._cond:
            closed = (dict(self.window_counts), self.sim_s - (self.window_start or 0.0))
            self.window_counts.clear()
            self.window_start = self.sim_s
        return closed


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"no VmRSS for pid {pid}")


def stored_value(store: Path, name: str) -> float:
    """The value the store file holds for name (it keeps only values that differ from their defaults: a name
    not there holds its default)."""
    default = next(float(d.default) for d in registry.collect() if d.name == name)
    try:
        entries, _ = files.parse((store / "params.parm").read_bytes(), files.PARM)
    except FileNotFoundError:
        return default
    return next((float(e.value) for e in entries if e.name == name), default)


def helix_loop(v: Vehicle) -> list[Waypoint]:
    """home, DO_CHANGE_SPEED, a waypoint on the circle at TOP_M, then NAV_LOITER_TURNS down to BOTTOM_M;
    started again each time it completes, the waypoint brings the vehicle back up to the top."""
    return [v.mission.home_item(),
            Waypoint(1, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=SPEED, param3=-1),
            Waypoint(2, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, x=0.0, y=0.0, z=TOP_M),
            Waypoint(3, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_LOITER_TURNS, param1=TURNS, param3=RADIUS_M,
                     x=-RADIUS_M, y=0.0, z=BOTTOM_M)]


def soak(hours: float, current: str, seed: int, wall_limit_s: float) -> int:
    end_s = hours * 3600.0
    early = {"why": ""}             # SIGINT / SIGTERM or the wall limit end the run early, with the report
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _f: early.update(why=f"signal {signum}"))
    port = free_port()
    failures: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        store = Path(tmp) / "store"
        proc = start_vehicle(store, port, "--no-zenoh", "-w", "--current", current, "--seed", str(seed),
                             speedup="max")
        wall0 = time.monotonic()
        writes = bad_writes = loops = 0
        rss_first_hour = None
        last_value = None
        try:
            with SoakStation(f"udpin:127.0.0.1:{port}", timeout=300) as v:
                v.wait_ready(timeout=300)
                v.timeout = 60
                v.set_mode("GUIDED")
                v.arm()
                v.mission.upload(helix_loop(v))
                v.mission.start()
                started = True                  # a start not yet seen ACTIVE: do not start it again
                next_write, next_hour = 60.0, 3600.0
                rss_start = rss_kb(proc.pid)
                print(f"load average {os.getloadavg()[0]:.1f}; vehicle pid {proc.pid}, RSS {rss_start / 1024:.1f} MB "
                      f"at start; {hours:g} h of simulated time, current {current} m/s", flush=True)
                counts, window = {}, 0.0
                v.next_rate_window()
                while v.sim_s < end_s and not early["why"]:
                    if time.monotonic() - wall0 > wall_limit_s:
                        early["why"] = f"wall limit {wall_limit_s / 60:g} min"
                        break
                    if proc.poll() is not None:
                        failures.append(f"the vehicle exited (code {proc.returncode}) at {v.sim_s:.0f} s")
                        break
                    time.sleep(0.02)
                    state = getattr(v.latest.get("MISSION_CURRENT"), "mission_state", None)
                    if state == M.MISSION_STATE_ACTIVE:
                        started = False
                    elif state == M.MISSION_STATE_COMPLETE and not started:
                        loops += 1
                        try:
                            v.mission.start()
                            started = True
                        except GcsError as e:
                            failures.append(f"mission start at {v.sim_s:.0f} s: {e}")
                    if v.sim_s >= next_write:
                        value = 100.0 + writes % 10000          # cm; a new value each minute
                        try:
                            v.param.set(WRITE_PARAM, value)
                            last_value = value
                            if stored_value(store, WRITE_PARAM) != value:
                                bad_writes += 1
                        except GcsError as e:
                            failures.append(f"param set at {v.sim_s:.0f} s: {e}")
                        writes += 1
                        next_write += 60.0
                    if v.sim_s >= v.window_start + min(RATE_WINDOW_S, end_s / 3):
                        counts, window = v.next_rate_window()
                    if v.sim_s >= next_hour:
                        rss = rss_kb(proc.pid)
                        if rss_first_hour is None:
                            rss_first_hour = rss
                        wall = time.monotonic() - wall0
                        print(f"{v.sim_s / 3600:5.1f} h simulated, {wall / 60:6.1f} min wall "
                              f"({v.sim_s / wall:.0f}x), RSS {rss / 1024:.1f} MB, {loops} loops, {writes} writes "
                              f"({bad_writes} not in the store), {v.messages} messages, {v.seq_gaps} lost, "
                              f"NaN fields {sum(v.nan_fields.values())}, load {os.getloadavg()[0]:.1f}", flush=True)
                        next_hour += 3600.0
                rss_end = rss_kb(proc.pid) if proc.poll() is None else 0
                nan_fields = dict(v.nan_fields)
                messages, gaps, sim_end = v.messages, v.seq_gaps, v.sim_s
                v.disarm(force=True)
        finally:
            stop_vehicle(proc)
        wall = time.monotonic() - wall0
        log_lines = (Path(tmp) / "vehicle.log").read_text().splitlines()
        log_problems = [line for line in log_lines if LOG_PROBLEMS.search(line)]
        warnings = Counter(m.group(1)[:80] for m in map(LOG_WARNING.search, log_lines) if m)
        final_value = stored_value(store, WRITE_PARAM)
    cpu = os.times()              # the vehicle's is its children's: it has been waited for
    vehicle_cpu = cpu.children_user + cpu.children_system
    print(f"{sim_end / 3600:.2f} h simulated in {wall / 60:.1f} min wall ({sim_end / wall:.0f}x real time); vehicle CPU "
          f"{vehicle_cpu:.0f} s ({vehicle_cpu / sim_end * 1000:.1f} ms per simulated s), ground station CPU "
          f"{cpu.user + cpu.system:.0f} s; {messages} messages received, {gaps} lost on loopback")
    if rss_first_hour is not None:
        growth = (rss_end - rss_first_hour) / rss_first_hour
        print(f"RSS: {rss_start / 1024:.1f} MB at start, {rss_first_hour / 1024:.1f} MB after 1 h, "
              f"{rss_end / 1024:.1f} MB at the end: growth after the first hour {growth * 100:+.2f} % (goal < 5 %)")
        if growth >= 0.05:
            failures.append(f"RSS grew {growth * 100:.1f} % after the first hour")
    else:
        print(f"RSS: {rss_start / 1024:.1f} MB at start, {rss_end / 1024:.1f} MB at the end (run shorter than 1 h: "
              "no growth figure)")
    print(f"NaN or inf fields: {nan_fields or 'none'}; vehicle log: {len(log_problems)} errors/tracebacks/NaN, "
          f"{sum(warnings.values())} warnings {dict(warnings.most_common(5))}")
    failures += [f"non-finite {k} x{n}" for k, n in nan_fields.items()]
    failures += [f"log: {line}" for line in log_problems[:5]]
    rows = []
    # the default streams the vehicle builds (SCALED_PRESSURE is in ArduSub's group but has no builder here:
    # the depth sensor is SCALED_PRESSURE2, as on a BlueROV2)
    for msg_id, interval in sorted((i, s) for i, s in default_intervals().items() if i in BUILDERS):
        name = M.mavlink_map[msg_id].msgname
        expected = 1.0 / interval
        got = counts.get(name, 0) / window if window > 0 else 0.0
        ok = abs(got - expected) <= RATE_TOLERANCE * expected
        rows.append(f"{name} {got:.2f}/{expected:g}{'' if ok else ' LOW' if got < expected else ' HIGH'}")
        if not ok and window > 0:
            failures.append(f"{name} at {got:.2f} Hz, default {expected:g} Hz")
    print(f"stream rates over the last complete {window:.0f} simulated s (Hz got/default): " + ", ".join(rows)
          if window > 0 else "stream rates: no complete rate window (run too short)")
    print(f"parameter writes: {writes} (one per simulated minute), {bad_writes} missing from the store after "
          f"their echo; after the stop the store holds {WRITE_PARAM} {final_value} (last written {last_value})")
    if bad_writes:
        failures.append(f"{bad_writes} writes not in the store")
    if final_value != last_value:
        failures.append(f"store holds {final_value}, last write {last_value}")
    print(f"helix loops completed: {loops}")
    if early["why"]:
        print(f"STOPPED EARLY ({early['why']}) at {sim_end / 3600:.2f} of {hours:g} simulated hours")
    print("goals: " + ("all hold" if not failures else "FAILED: " + "; ".join(failures))
          + (" (over the hours run)" if early["why"] else ""))
    return 1 if failures else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hours", type=float, default=24.0, help="simulated hours (default 24)")
    p.add_argument("--current", default="0.2,0.1,0", help="water current N,E,D [m/s]")
    p.add_argument("--seed", type=int, default=16)
    p.add_argument("--wall-limit", type=float, default=math.inf, metavar="MIN",
                   help="stop after this many wall minutes, with the report (as SIGINT does)")
    args = p.parse_args()
    if not (math.isfinite(args.hours) and args.hours > 0):
        p.error(f"--hours must be > 0, got {args.hours}")
    return soak(args.hours, args.current, args.seed, args.wall_limit * 60.0)


if __name__ == "__main__":
    sys.exit(main())
