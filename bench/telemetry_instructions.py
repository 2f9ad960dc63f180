"""What a recorder costs the vehicle in instructions: a deterministic count, where CPU time on a shared 2-core VM
scatters by +-20 % from one run to the next.

Runs the vehicle in process (SimulatedVehicle with its Zenoh telemetry attached, seeded, hovering at 5 m) under
valgrind's callgrind, once alone (nobody subscribed) and once with a real `rov-gcs record --mcap` subscribed in
another process (which valgrind does not count), each for a short and a long simulated span; the difference of the
two spans' instruction counts, divided by the difference of the spans, is the vehicle's instructions per simulated
second, start-up and the recorder's own work excluded. The vehicle's thread (plant, autopilot, and the telemetry's
filling, encoding and puts) is counted apart from the process's other threads (zenoh's, OpenBLAS's), whose work
depends on wall time: the thread's count repeats to ~1 %, the whole process's to ~5 %. Under valgrind the vehicle
runs ~30x slower, so the wall-time rule of the bundle (BUNDLE_MIN_WALL_S) would put ten bundles per simulated second
where --speedup max puts one: the bench sets it to infinity, which puts one per BUNDLE_MAX_S of simulated time, as
at --speedup max.

    .venv/bin/python bench/telemetry_instructions.py [--short 5] [--long 25]

Needs valgrind (Debian's `valgrind`). Prints instructions per simulated second alone and with the recorder, the
vehicle's thread and the other threads, and the recorder's share; ~2.5 min on 2 cores.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def flight(mode: str, seconds: float) -> None:
    """The measured process: a vehicle flying `seconds` of simulated time after a 2 s warm-up."""
    from sim.sitl.telemetry import attach_telemetry
    from sim.sitl.vehicle import SimulatedVehicle
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    v = SimulatedVehicle(store=None, eta=[0, 0, 5.0, 0, 0, 0], seed=3)
    close = attach_telemetry(v, listen=(endpoint,))
    tele = next(h.__self__ for h in v.control_hooks)
    tele.pub.bundle_min_wall_s = float("inf")          # one put per BUNDLE_MAX_S, as at --speedup max
    recorder = None
    with tempfile.TemporaryDirectory() as tmp:
        if mode == "recorder":
            recorder = subprocess.Popen([str(Path(sys.executable).parent / "rov-gcs"), "record", "--mcap",
                                         f"{tmp}/bench.mcap", "--zenoh", endpoint],
                                        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            while "recording to" not in recorder.stderr.readline():
                if recorder.poll() is not None:
                    raise SystemExit("rov-gcs record did not start")
            deadline = time.monotonic() + 60
            while not tele.pub.bundle_has_subscribers():
                if time.monotonic() > deadline:
                    raise SystemExit("the recorder never subscribed")
                time.sleep(0.05)
        v.run(2.0)
        v.run(seconds)
        close()
        if recorder is not None:
            recorder.terminate()
            recorder.wait(60)


def instructions(mode: str, seconds: float) -> tuple[int, int]:
    """Instructions of a whole flight process: (the vehicle's thread, the other threads), callgrind's summary per
    thread (python -P: bench/zenoh.py beside this file must not stand in for the zenoh package)."""
    env = dict(os.environ, PYTHONHASHSEED="0")
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run(["valgrind", "--tool=callgrind", "--separate-threads=yes",
                              f"--callgrind-out-file={tmp}/callgrind.%p", sys.executable, "-P", __file__, "--flight",
                              mode, str(seconds)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=1800)
        if out.returncode != 0:
            raise SystemExit(f"valgrind run failed ({out.returncode}):\n{out.stderr[-2000:]}")
        threads = {}
        for path in Path(tmp).glob("callgrind.*"):
            found = re.search(r"^summary: (\d+)", path.read_text(errors="replace"), re.M)
            if found:
                threads[path.name] = int(found.group(1))
    main_thread = [n for n in threads if n.endswith("-01")]
    if len(main_thread) != 1:
        raise SystemExit(f"callgrind wrote no file for the vehicle's thread: {sorted(threads)}")
    vehicle = threads.pop(main_thread[0])
    return vehicle, sum(threads.values())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--short", type=float, default=5.0, help="simulated seconds of the short flight")
    ap.add_argument("--long", type=float, default=25.0, help="simulated seconds of the long flight")
    ap.add_argument("--flight", nargs=2, metavar=("MODE", "SECONDS"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.flight:
        flight(args.flight[0], float(args.flight[1]))
        return
    if shutil.which("valgrind") is None:
        print("bench/telemetry_instructions.py: skipped, it needs valgrind (apt install valgrind)")
        return
    if not args.long > args.short > 0:
        raise SystemExit("--long must be longer than --short, both positive")
    span = args.long - args.short
    thread, others = {}, {}
    for mode in ("alone", "recorder"):
        (t1, o1), (t0, o0) = instructions(mode, args.long), instructions(mode, args.short)
        thread[mode], others[mode] = (t1 - t0) / span, (o1 - o0) / span
    extra = thread["recorder"] - thread["alone"]
    print(f"vehicle instructions per simulated second (callgrind, {args.long:g} s - {args.short:g} s flights): the "
          f"vehicle's thread alone {thread['alone'] / 1e6:.2f} M, with rov-gcs record --mcap "
          f"{thread['recorder'] / 1e6:.2f} M: the recorder costs it {extra / 1e6:.2f} M "
          f"({100 * extra / thread['alone']:+.1f} %); the other threads (zenoh's) {others['alone'] / 1e6:.2f} M alone, "
          f"{others['recorder'] / 1e6:.2f} M with the recorder")


if __name__ == "__main__":
    main()
