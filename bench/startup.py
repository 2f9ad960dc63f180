"""rov-vehicle start-up: wall time from launch to the first HEARTBEAT, and how far behind real time the vehicle
runs in the seconds after it, with numba's cache warm and cold (a fresh install), with and without the warm-up.

    .venv/bin/python bench/startup.py            # four runs at --speedup 1: warm, warm --no-warmup, cold, cold --no-warmup
    .venv/bin/python bench/startup.py --warm     # the two warm runs only

    .venv/bin/python bench/startup.py --warm --jit   # the same with numba's JIT (ROV_KERNELS=jit), not compiled._aot

The vehicle runs the kernels `make install` compiled ahead of time (compiled._aot) when they are fresh; numba's
cache matters only with the JIT (--jit, or after a kernel's source changed). "Cold" points NUMBA_CACHE_DIR at an
empty directory, so every JIT kernel compiles as on a fresh checkout; "warm" uses numba's own cache beside the
sources (filled by an untimed run first). The "kernels:" line is what the vehicle's console said it ran (the bench
gives the vehicle ROV_KERNELS=jit only with --jit, whatever its own environment holds).
"CPU" is the CPU time the vehicle process had used when its first heartbeat arrived (/proc/PID/stat utime +
stime): what the wall time would be on an idle core, so the figure means something on a shared, loaded machine.
"Behind" is the largest (wall time since the first heartbeat) - (simulated time since boot, ATTITUDE time_boot_ms;
the first heartbeat leaves at boot) over the first WATCH_S simulated seconds: the vehicle should keep real time (a few
tens of ms); a kernel compiled in flight shows as the seconds it stalled the loop. The bench arms the vehicle
(forced, MANUAL) at its first heartbeat, as a pilot would, so the control law runs in that window.
Reference: ArduSub SITL answers in under 0.05 s; the goal here is under 1 s warm.
"""
from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pymavlink import mavutil

import compiled
from gcs_tools.processes import free_port, stop

ROOT = Path(__file__).resolve().parents[1]
WATCH_S = 5.0


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process so far [s] (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def kernels_of(console: str) -> str:
    """The kernels the vehicle ran, in words, from its console: sim/sitl/main.py logs "kernels: numba's JIT, ...:
    why" before its first heartbeat when it is on the JIT, nothing when on compiled._aot, and compiled/'s "numba JIT
    from here on: why" if it switched in flight."""
    jit = [line.split("kernels: ", 1)[1] for line in console.splitlines() if "kernels: numba's JIT" in line]
    switched = [line.split("numba JIT from here on: ", 1)[1] for line in console.splitlines()
                if "numba JIT from here on: " in line]
    words = jit[0] if jit else "compiled ahead of time"
    return words + (f"; then numba's JIT in flight: {switched[0]}" if switched else "")


def one_run(cache_dir: str | None, warmup: bool, jit: bool = False) -> tuple[float, float, float, str]:
    """(wall seconds to the first heartbeat, the vehicle's CPU seconds by then, seconds behind real time at
    worst in the WATCH_S after it, the kernels it ran in words)."""
    port = free_port()
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255)
    with tempfile.TemporaryDirectory() as store:
        # at 5 m the DVL sees the 50 m floor (at the surface it is at the edge of its range), so its fusion runs
        cmd = [sys.executable, "-m", "sim.sitl", "--speedup", "1", "--depth", "5", "--store", store,
               "--mavlink", f"udpout:127.0.0.1:{port}", "--zenoh-listen", f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"]
        if not warmup:
            cmd.append("--no-warmup")
        env = dict(os.environ)
        env.pop("NUMBA_CACHE_DIR", None)
        if cache_dir is not None:
            env["NUMBA_CACHE_DIR"] = cache_dir
        env.pop(compiled.MODE_ENV, None)
        if jit:
            env[compiled.MODE_ENV] = "jit"
        t0 = time.monotonic()
        console = Path(store) / "console.log"       # the vehicle's own word on its kernels (kernels_of)
        with console.open("wb") as out:
            proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=out)
        try:
            hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=900)
            if hb is None:
                raise RuntimeError("no heartbeat within 900 s")
            first = time.monotonic()
            cpu = cpu_seconds(proc.pid)
            to_heartbeat = first - t0
            gcs.target_system = hb.get_srcSystem()
            gcs.mav.heartbeat_send(6, 8, 0, 0, 0)
            gcs.mav.command_long_send(gcs.target_system, 1, mavutil.mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                      1, 21196, 0, 0, 0, 0, 0)          # arm, forced (ArduPilot's magic number)
            behind, beat, sim = 0.0, first, 0.0
            while sim < WATCH_S and time.monotonic() - first < 900:       # a stall delivers nothing: wait it out
                if time.monotonic() - beat >= 1.0:
                    gcs.mav.heartbeat_send(6, 8, 0, 0, 0)
                    beat = time.monotonic()
                m = gcs.recv_match(type="ATTITUDE", blocking=True, timeout=1.0)
                if m is not None:
                    sim = m.time_boot_ms / 1000.0
                    behind = max(behind, (time.monotonic() - first) - sim)
            return to_heartbeat, cpu, behind, kernels_of(console.read_text(errors="replace"))
        finally:
            stop(proc, grace_s=20)     # still compiling (no warm-up): it hears SIGTERM only after
            gcs.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--warm", action="store_true", help="only the warm runs")
    ap.add_argument("--cold", action="store_true", help="only the cold runs")
    ap.add_argument("--jit", action="store_true", help="the vehicle on numba's JIT (ROV_KERNELS=jit)")
    args = ap.parse_args()
    cases = ([] if args.cold else [("warm", True), ("warm", False)]) + \
        ([] if args.warm else [("cold", True), ("cold", False)])
    said = None
    if not args.cold:
        said = one_run(None, True, args.jit)[3]    # numba's own cache filled: the warm runs load from it
        print(f"kernels: {said}")
    for cache, warmup in cases:
        with tempfile.TemporaryDirectory(prefix="numba-cold-") as cold:
            to_hb, cpu, behind, kernels = one_run(None if cache == "warm" else cold, warmup, args.jit)
        if kernels != said:         # the vehicle's own console, once, and again if a run differs
            print(f"kernels: {kernels}")
            said = kernels
        print(f"startup {cache} cache, {'warm-up' if warmup else 'no warm-up'}: first heartbeat after "
              f"{to_hb:.2f} s wall ({cpu:.2f} s CPU), then at most {behind:.2f} s behind real time over its first {WATCH_S:g} s")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
