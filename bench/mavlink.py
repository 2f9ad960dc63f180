"""MAVLink endpoint benchmark: prints figures, asserts nothing.

- COMMAND_ACK latency (median, p99) at 1x real time: a real `rov-vehicle` process and a pymavlink GCS over
  UDP on 127.0.0.1 (in one process the GCS would wait on the vehicle thread for the GIL, up to 5 ms);
- time to download the full parameter list (PARAM_REQUEST_LIST);
- achieved against requested stream rate (ATTITUDE at 25 Hz, by time_boot_ms);
- real-time factor at --speedup max with the default streams on, and without the endpoint (after a warm-up
  run, so numba's cache loading and first imports are not charged to whichever runs first; best of 3);
- the same for a real `rov-vehicle --speedup max` process sending its default streams to a listening
  socket, with its Zenoh telemetry on (the default; nobody subscribed) and off: (D2 - D1) /
  (wall(D2) - wall(D1)) for two --duration runs, so start-up is not counted.
Goals (issue 4): ACK p99 < 5 ms, list faster than ArduSub's 0.07-0.7 s, rates within 2 %, >= 200x.

Run: .venv/bin/python bench/mavlink.py
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from gcs_helpers import start_vehicle, stop_vehicle  # noqa: E402
from mavlink_fixtures import command, fetch_params, gcs, hello, running_vehicle, wait_for  # noqa: E402

from pymavlink import mavutil  # noqa: E402

from autopilot.mavlink import MavlinkEndpoint  # noqa: E402
from sim.sitl import SimulatedVehicle  # noqa: E402

M = mavutil.mavlink


def ack_latency(n: int = 200):
    with tempfile.TemporaryDirectory() as tmp, gcs("udpin:127.0.0.1:0") as conn:
        port = conn.port.getsockname()[1]
        proc = start_vehicle(Path(tmp) / "store", port, "--no-zenoh", speedup=1.0)
        try:
            hello(conn, timeout=30.0)
            out = []
            for _ in range(n):
                t0 = time.perf_counter()
                ack = command(conn, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0)
                if ack is not None:
                    out.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            params = fetch_params(conn)
            t_params = time.perf_counter() - t0
            count = max((m.param_count for m in params.values()), default=0)
        finally:
            stop_vehicle(proc)
        return np.array(out), len(params), count, t_params


def stream_rate(hz: float = 25.0, sim_seconds: float = 60.0):
    with running_vehicle(speedup=10.0) as rv, gcs(f"udpout:127.0.0.1:{rv.port()}") as conn:
        hello(conn)
        command(conn, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 1e6 / hz)
        first = wait_for(conn, "ATTITUDE").time_boot_ms
        first = wait_for(conn, "ATTITUDE", lambda m: m.time_boot_ms > first).time_boot_ms
        n, last = 0, first
        while last - first < sim_seconds * 1000:
            m = wait_for(conn, "ATTITUDE")
            if m is None:
                break
            n, last = n + 1, m.time_boot_ms
        return n / ((last - first) / 1000.0)


def real_time_factor(sim_seconds: float = 30.0, with_endpoint: bool = True):
    v = SimulatedVehicle()
    listener = mavutil.mavlink_connection("udpin:127.0.0.1:0") if with_endpoint else None
    if with_endpoint:
        port = listener.port.getsockname()[1]
        ep = MavlinkEndpoint(v, [f"udpout:127.0.0.1:{port}"])
        v.control_hooks.append(lambda vv: ep.poll(vv.time_s))
    t0 = time.perf_counter()
    v.run(sim_seconds)
    rtf = sim_seconds / (time.perf_counter() - t0)
    if with_endpoint:
        ep.close()
        listener.close()
    return rtf


def process_real_time_factor(zenoh: bool, short: float = 5.0, long: float = 605.0) -> float:
    walls = {}
    zenoh_args = ("--zenoh-listen", "tcp/127.0.0.1:0") if zenoh else ("--no-zenoh",)
    with tempfile.TemporaryDirectory() as tmp, gcs("udpin:127.0.0.1:0") as conn:
        port = conn.port.getsockname()[1]
        for duration in (short, long):
            t0 = time.perf_counter()
            proc = start_vehicle(Path(tmp) / "store", port, *zenoh_args, "--duration", str(duration),
                                 speedup="max")
            proc.wait(300)
            walls[duration] = time.perf_counter() - t0
    return (long - short) / (walls[long] - walls[short])


def main() -> int:
    lat, n_got, n_params, t_params = ack_latency()
    print(f"COMMAND_ACK latency at 1x: median {np.median(lat) * 1e3:.2f} ms, p99 {np.percentile(lat, 99) * 1e3:.2f} ms "
          f"({len(lat)} commands, rov-vehicle process)")
    print(f"parameter list: {n_got}/{n_params} values in {t_params * 1e3:.1f} ms")
    achieved = stream_rate()
    print(f"ATTITUDE requested 25.00 Hz, achieved {achieved:.2f} Hz ({(achieved / 25.0 - 1) * 100:+.2f} %)")
    real_time_factor(sim_seconds=2.0, with_endpoint=True)           # warm-up, both ways
    real_time_factor(sim_seconds=2.0, with_endpoint=False)
    rtf_on, rtf_off = 0.0, 0.0
    for _ in range(3):
        rtf_on = max(rtf_on, real_time_factor(with_endpoint=True))
        rtf_off = max(rtf_off, real_time_factor(with_endpoint=False))
    cost_ms = (1.0 / rtf_on - 1.0 / rtf_off) * 1e3
    print(f"real-time factor at max speed (best of 3): {rtf_on:.1f}x with the endpoint and default streams, "
          f"{rtf_off:.1f}x without; the endpoint costs {cost_ms:.2f} ms per simulated second")
    for zenoh in (True, False):
        rtf_process = max(process_real_time_factor(zenoh) for _ in range(3))
        print(f"rov-vehicle --speedup max, default streams to a listening socket, Zenoh "
              f"{'on (nobody subscribed)' if zenoh else 'off'} (best of 3): {rtf_process:.1f}x")
    return 0

if __name__ == "__main__":
    sys.exit(main())
