"""What watching and recording cost: `rov-gcs view` on every topic of a vehicle at --speedup 10, and
`rov-gcs record --mcap` beside a vehicle at --speedup max, each a separate process on loopback.

Prints, for the view: CPU seconds of the view process (and of its Rerun viewer child) per simulated second,
frames received and lost per topic; for the recorder: frames lost, and the vehicle's own CPU per simulated
second (and its real-time factor) at --speedup max alone, then with the recorder attached (interleaved A/B), and
with --neighbour beside a process that only burns a core (subscribed to nothing): on a 2-core VM any busy neighbour
slows the vehicle's own CPU by sharing the machine, which is not what publishing costs it (that part is counted
exactly by bench/telemetry_instructions.py).

    .venv/bin/python bench/view.py [--seconds 20] [--sim 300] [--rounds 2] [--no-view] [--neighbour]
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from gcs_tools import processes

BIN = Path(sys.executable).parent


def free_port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def vehicle(tmp: Path, zenoh: str, speedup: str, duration: float | None = None) -> subprocess.Popen:
    extra = ["--duration", str(duration)] if duration else []
    return subprocess.Popen([str(BIN / "rov-vehicle"), "--speedup", speedup, "--store", str(tmp / f"store{time.time()}"),
                             "--zenoh-listen", zenoh, "--mavlink", f"udpout:127.0.0.1:{free_port(socket.SOCK_DGRAM)}",
                             *extra], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def wait_listening(port: int, timeout: float = 120) -> None:
    if not processes.wait_listening(port, timeout):
        raise RuntimeError(f"nothing listens on {port}")


def cpu_s(pid: int) -> float:
    """User + system CPU of a process and its children so far (from /proc, clock ticks)."""
    total = 0.0
    for p in [pid] + children(pid):
        try:
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, IndexError):
            pass
    return total


def children(pid: int) -> list[int]:
    try:
        kids = [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []
    return kids + [g for k in kids for g in children(k)]


def bench_view_cpu(tmp: Path, seconds: float) -> dict:
    """The same run, sampling the view's CPU (its own process and the Rerun viewer child) from /proc."""
    zport = free_port()
    zenoh = f"tcp/127.0.0.1:{zport}"
    v = vehicle(tmp, zenoh, "10")
    wait_listening(zport)
    view = subprocess.Popen([str(BIN / "rov-gcs"), "--json", "view", "--web", "--zenoh", zenoh, "--grpc-port",
                             str(free_port()), "--web-port", str(free_port()), "--duration", str(seconds)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(min(8.0, seconds / 3))                 # after start-up (imports, the viewer child)
    c0, t0 = cpu_s(view.pid), time.monotonic()
    time.sleep(seconds / 2)
    c1, t1 = cpu_s(view.pid), time.monotonic()
    out, _ = view.communicate(timeout=seconds + 180)
    v.send_signal(signal.SIGINT)
    v.wait(30)
    result = json.loads(out.strip().splitlines()[-1])["vehicles"]["1"]
    sim_rate = result["frames"].get("truth", 0) / 50.0 / seconds       # truth is 50 Hz of simulated time
    return {"cpu_s": c1 - c0, "wall_s": t1 - t0, "lost": result["lost"], "frames": sum(result["frames"].values()),
            "sim_rate": sim_rate, "topics": len(result["frames"])}


def vehicle_cost(tmp: Path, beside: str, sim_s: float) -> tuple[float, float, dict]:
    """(real-time factor, vehicle CPU ms per simulated second, the recorder's frames and losses) of a vehicle at
    --speedup max over sim_s simulated seconds, beside nothing ("alone": only the probe's status topic subscribed),
    `rov-gcs record --mcap` subscribed to every topic ("recorder"), or a process burning a core ("neighbour"). The
    CPU is the vehicle process's own (user + system, from /proc) between the probe's first and last status frame:
    fairer than wall time on a shared machine."""
    zport = free_port()
    zenoh = f"tcp/127.0.0.1:{zport}"
    v = vehicle(tmp, zenoh, "max", duration=None)
    wait_listening(zport)
    rec = burner = None
    if beside == "neighbour":
        burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    if beside == "recorder":
        rec = subprocess.Popen([str(BIN / "rov-gcs"), "--json", "record", "--mcap", str(tmp / "bench.mcap"), "--zenoh",
                                zenoh], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        while "recording to" not in rec.stderr.readline():
            pass
    probe = subprocess.Popen([sys.executable, "-c", PROBE, zenoh, str(sim_s)], stdout=subprocess.PIPE, text=True)
    probe.stdout.readline()                         # the first status frame
    c0 = cpu_s(v.pid)
    span_s, rtf = (float(x) for x in probe.stdout.readline().split())
    c1 = cpu_s(v.pid)
    probe.wait(60)
    if burner is not None:
        burner.kill()
        burner.wait()
    lost = {}
    if rec is not None:
        rec.send_signal(signal.SIGINT)
        out, _ = rec.communicate(timeout=120)
        meta = json.loads(out.strip().splitlines()[-1])
        lost = {"frames": sum(meta["frames"].values()), "lost": meta["lost"], "code": rec.returncode}
    v.send_signal(signal.SIGINT)
    v.wait(30)
    return rtf, (c1 - c0) / span_s * 1000.0, lost


# The vehicle's real-time factor seen from outside: simulated seconds of its status topic per wall second. Prints
# a line at the first frame, then "<simulated span> <real-time factor>".
PROBE = """
import sys, time, threading
from gcs_tools import telemetry
zenoh, span = sys.argv[1], float(sys.argv[2])
first, done = [], threading.Event()
def on(m):
    now = time.monotonic()
    if not first:
        first.append((now, m.time_s)); print("first", flush=True)
    elif m.time_s - first[0][1] >= span and not done.is_set():
        first.append((now, m.time_s)); done.set()
s = telemetry.subscribe(1, zenoh, on, topics="status")
done.wait(900)
(w0, t0), (w1, t1) = first[0], first[1]
print(t1 - t0, (t1 - t0) / (w1 - w0), flush=True)
s.close()
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="wall seconds of the view run")
    ap.add_argument("--sim", type=float, default=300.0, help="simulated seconds per real-time-factor probe")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--no-view", action="store_true", help="only the recorder's cost to the vehicle")
    ap.add_argument("--neighbour", action="store_true",
                    help="each round also beside a process that burns a core and subscribes to nothing")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        view = None if args.no_view else bench_view_cpu(tmp, args.seconds)
        if view is not None:
            print(f"rov-gcs view at --speedup 10 ({view['topics']} topics, {view['frames']} frames, the vehicle ran "
                  f"at {view['sim_rate']:.1f}x): {view['cpu_s'] / (view['wall_s'] * view['sim_rate']) * 1000:.0f} ms "
                  f"CPU per simulated second (view process and its Rerun viewer, {view['cpu_s']:.1f} s CPU over "
                  f"{view['wall_s']:.1f} s wall); lost frames: {view['lost'] or 'none'}")
        alone, together, neighbour, losses = [], [], [], []
        for _ in range(args.rounds):
            alone.append(vehicle_cost(tmp, "alone", args.sim))
            *cost, lost = vehicle_cost(tmp, "recorder", args.sim)
            together.append(cost)
            losses.append(lost)
            if args.neighbour:
                neighbour.append(vehicle_cost(tmp, "neighbour", args.sim))
        load = Path("/proc/loadavg").read_text().split()[0]

        def runs(xs, k, unit):
            return ", ".join(f"{x[k]:.0f}{unit}" for x in xs)
        print(f"rov-vehicle --speedup max, vehicle CPU per simulated second: alone {min(a[1] for a in alone):.1f} ms "
              f"(runs {runs(alone, 1, ' ms')}), with rov-gcs record --mcap {min(t[1] for t in together):.1f} ms "
              f"(runs {runs(together, 1, ' ms')}); real-time factor alone {runs(alone, 0, 'x')}, with the recorder "
              f"{runs(together, 0, 'x')} (load average {load} at the end)")
        if neighbour:
            print(f"beside a process burning a core (no subscriber): {min(n[1] for n in neighbour):.1f} ms (runs "
                  f"{runs(neighbour, 1, ' ms')}), real-time factor {runs(neighbour, 0, 'x')}")
        runs_text = ", ".join(f"{x['frames']} frames, lost {x['lost'] or 'none'}, exit {x['code']}" for x in losses)
        print(f"rov-gcs record --mcap at --speedup max: {runs_text}")


if __name__ == "__main__":
    main()
