"""ArduPilot's JSON physics interface: our side's cost per frame, and the real ArduSub's lockstep speed on our plant.

    .venv/bin/python bench/ardupilot_json.py

1. Our cost per servo frame, in-process (no ArduSub): Plant.step_felt alone, Lockstep.serve (the datagram
   already in its buffer: header, PWM map, step, compiled reply), Lockstep.handle (the same from and to bytes),
   and the UDP server's whole turn (recvfrom_into, serve, sendto) on loopback.
2. With ../shared/tools/ardusub present: the real-time factor (ArduSub's simulated seconds per wall second)
   of ArduSub on our plant (`rov-vehicle --ardupilot-json --no-zenoh`) at --speedup 1000 with SIM_RATE_HZ
   1200 and 400, beside ArduSub on its own built-in physics (`--model vectored`) in the same run (REPEATS runs
   of each, interleaved; the best is printed last).
   ardusub binds every interface, so this part re-runs the script inside in-netns.
Figures are minima over repeats (interleaved where they compete), on the noisy shared machine; the load
average (/proc/loadavg) is printed before and after each part.
"""
from __future__ import annotations

import os
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim.ardupilot_json import JsonServer, Lockstep, motor_map, servo_packet  # noqa: E402
from sim.plant import Plant  # noqa: E402

FRAMES = 500               # frames per timed chunk; the minimum over CHUNKS chunks filters the shared machine's load
CHUNKS = 40
PWM = [1500, 1540, 1460, 1500, 1620, 1620, 1600, 1600] + [1000] * 8     # a descent with a little yaw
WINDOW_S = 60.0             # simulated seconds of ArduSub's clock measured, after BOOT_S
BOOT_S = 8.0
REPEATS = 2                 # runs of each ArduSub configuration, interleaved


def lockstep() -> Lockstep:
    plant = Plant("bluerov2_heavy", sensors=False, seafloor_depth=50.0, current=(0.2, 0.0, 0.0))
    return Lockstep(plant, motor_map(plant.vehicle), eta0=(0, 0, 5, 0, 0, 0))


def per_frame_us() -> dict[str, float]:
    ls = lockstep()
    packets = [servo_packet(k, PWM, 400) for k in range(FRAMES)]
    u, out = np.zeros(8), np.zeros(17)
    best = {"Plant.step_felt": np.inf, "Lockstep.serve": np.inf, "Lockstep.handle": np.inf,
            "server turn (UDP)": np.inf}
    server = JsonServer(ls, ("127.0.0.1", 0))
    client = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    client.bind(("127.0.0.1", 0))
    try:
        for rep in range(CHUNKS):
            t0 = time.perf_counter()
            for _ in range(FRAMES):
                ls.plant.step_felt(1 / 400, u, out)
            best["Plant.step_felt"] = min(best["Plant.step_felt"], (time.perf_counter() - t0) / FRAMES * 1e6)
            ls.reset("bench")
            ls.rx[:len(packets[0])] = packets[0]
            n, source, count_into = len(packets[0]), ("127.0.0.1", 1), struct.Struct("<I").pack_into
            t0 = time.perf_counter()
            for k in range(FRAMES):
                count_into(ls.rx, 4, k)                 # SITL's next frame count, in place
                ls.serve(n, source)
            best["Lockstep.serve"] = min(best["Lockstep.serve"], (time.perf_counter() - t0) / FRAMES * 1e6)
            ls.reset("bench")
            t0 = time.perf_counter()
            for p in packets[:FRAMES]:
                ls.handle(p, "bench")
            best["Lockstep.handle"] = min(best["Lockstep.handle"], (time.perf_counter() - t0) / FRAMES * 1e6)
            ls.reset("bench")
            spent = 0.0
            for p in packets[:FRAMES // 4]:          # SITL's turn: send, we answer, it reads (our part timed)
                client.sendto(p, server.address)
                t0 = time.perf_counter()
                server.poll(1.0)
                spent += time.perf_counter() - t0
                client.recv(512)
            best["server turn (UDP)"] = min(best["server turn (UDP)"], spent / (FRAMES // 4) * 1e6)
            ls.reset("bench")
    finally:
        client.close()
        server.close()
    return best


def tools_dir() -> Path | None:
    for c in (ROOT.parent / "shared" / "tools" / "ardusub", ROOT.parent.parent / "shared" / "tools" / "ardusub"):
        if (c / "ardusub").is_file():
            return c
    return None


def in_private_netns() -> bool:
    lines = Path("/proc/self/net/dev").read_text().splitlines()[2:]
    return [line.split(":")[0].strip() for line in lines] == ["lo"]


def load_average() -> str:
    return "load average " + " ".join(Path("/proc/loadavg").read_text().split()[:3]) + " (1, 5, 15 min)"


def cpu_s(pid: int) -> float:
    """CPU seconds (user + system) a process has used so far (/proc/PID/stat utime, stime)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _connect(mavutil, sitl: subprocess.Popen, log: Path, seconds: float = 60.0):
    """pymavlink on ArduSub's tcp:127.0.0.1:5760 once it listens (probed quietly first: pymavlink prints each
    refused try); a clear error with ArduSub's log when it exits or never listens."""
    deadline = time.monotonic() + seconds
    while True:
        if sitl.poll() is not None:
            raise RuntimeError(f"ardusub exited ({sitl.returncode}) before serving MAVLink:\n"
                               + log.read_text()[-2000:])
        try:
            socket.create_connection(("127.0.0.1", 5760), timeout=1.0).close()
            break
        except OSError:
            if time.monotonic() > deadline:
                raise RuntimeError(f"ardusub did not listen on tcp:127.0.0.1:5760 within {seconds:g} s:\n"
                                   + log.read_text()[-2000:]) from None
            time.sleep(0.1)
    return mavutil.mavlink_connection("tcp:127.0.0.1:5760", source_system=255, autoreconnect=False)


def ardusub_rtf(tools: Path, model: str, rate_hz: int, work: Path) -> tuple[float, float, float]:
    """ArduSub's simulated seconds per wall second over WINDOW_S after BOOT_S (a MAVLink reader keeps its
    link drained, as SITL needs), and the CPU microseconds per physics frame of ArduSub and of our physics
    process over that window (load-independent, unlike the wall clock on a shared machine; nan without ours)."""
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil
    parm = work / f"rate{rate_hz}.parm"
    parm.write_text((ROOT / "params" / "ardusub_json.parm").read_text() + f"\nSIM_RATE_HZ {rate_hz}\n")
    plant = None
    if model == "JSON":
        plant = subprocess.Popen([sys.executable, "-m", "sim.sitl", "--ardupilot-json", "--no-zenoh"], cwd=ROOT,
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines = []
        for line in plant.stdout:
            lines.append(line)
            if "ArduPilot JSON physics on udp" in line:
                break
        else:
            raise RuntimeError("rov-vehicle --ardupilot-json did not start:\n" + "".join(lines[-20:]))
    log = work / f"ardusub-{model}-{rate_hz}.log"
    with open(log, "w") as out:
        sitl = subprocess.Popen([str(tools / "ardusub"), "--model", "JSON:127.0.0.1" if model == "JSON" else model,
                                 "--speedup", "1000", "-I0", "-w", "--defaults",
                                 f"{tools}/defaults/sub-6dof.parm,{parm}", "--home", "33.810313,-118.393867,0,0"],
                                cwd=work, stdout=out, stderr=subprocess.STDOUT)
    link = None
    try:
        link = _connect(mavutil, sitl, log)
        t_start = w_start = None
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            m = link.recv_match(type="SYSTEM_TIME", blocking=True, timeout=1.0)
            if m is None:
                continue
            boot_s = m.time_boot_ms / 1000.0
            if t_start is None and boot_s >= BOOT_S:
                t_start, w_start = boot_s, time.monotonic()
                cpu0 = cpu_s(sitl.pid), cpu_s(plant.pid) if plant else 0.0
            elif t_start is not None and boot_s >= t_start + WINDOW_S:
                frames = (boot_s - t_start) * rate_hz
                cpu1 = cpu_s(sitl.pid), cpu_s(plant.pid) if plant else 0.0
                ours = (cpu1[1] - cpu0[1]) / frames * 1e6 if plant else float("nan")
                return (boot_s - t_start) / (time.monotonic() - w_start), (cpu1[0] - cpu0[0]) / frames * 1e6, ours
        raise TimeoutError("ArduSub's clock did not advance")
    finally:
        if link is not None:
            link.close()
        for proc in (sitl, plant):
            if proc is not None:
                proc.terminate()
                proc.wait(10)


def main() -> int:
    if "--ardusub-only" not in sys.argv:
        print(f"our side, per servo frame (BlueROV2 Heavy, 400 Hz steps, minimum over {CHUNKS} runs of {FRAMES}); "
              f"{load_average()}:")
        for name, us in per_frame_us().items():
            print(f"  {name:<20s} {us:6.1f} us")
        print(f"  ({load_average()})", flush=True)
    tools = tools_dir()
    if tools is None:
        print("no ../shared/tools/ardusub: ArduSub's lockstep speed not measured")
        return 0
    if not in_private_netns():          # ardusub binds every interface: only inside in-netns
        return subprocess.call([str(tools / "in-netns"), sys.executable, __file__, "--ardusub-only"])
    print(f"ArduSub SITL at --speedup 1000, over {WINDOW_S:g} s of its clock: real-time factor (simulated s per "
          f"wall s) and CPU per physics frame of ArduSub and of our physics process; {load_average()}", flush=True)
    configs = [(rate, model, label) for rate in (1200, 400)
               for model, label in (("JSON", "our plant (--model JSON)"), ("vectored", "its own physics (vectored)"))]
    best: dict[tuple, tuple] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(REPEATS):          # interleaved: the machine's load falls on every configuration alike
            for rate, model, label in configs:
                rtf, sitl_us, ours_us = ardusub_rtf(tools, model, rate, Path(tmp))
                print(f"  run {rep + 1}: SIM_RATE_HZ {rate:4d}  {label:<28s} {rtf:6.1f}x   ArduSub {sitl_us:5.1f} "
                      f"us/frame" + (f"   ours {ours_us:5.1f} us/frame" if ours_us == ours_us else ""), flush=True)
                old = best.get((rate, model))
                best[(rate, model)] = (rtf, sitl_us, ours_us) if old is None or rtf > old[0] else old
    print(f"best of {REPEATS} (highest real-time factor):")
    for rate, model, label in configs:
        rtf, sitl_us, ours_us = best[(rate, model)]
        print(f"  SIM_RATE_HZ {rate:4d}  {label:<28s} {rtf:6.1f}x   ArduSub {sitl_us:5.1f} us/frame"
              + (f"   ours {ours_us:5.1f} us/frame" if ours_us == ours_us else ""))
    print(f"  ({load_average()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
