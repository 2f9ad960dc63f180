"""`make demo`: start a vehicle of its own, fly the paper's helix shape with rov-gcs, record it and plot it.

    python -m gcs_tools.demo [--out demo-out] [--port P] [--zenoh ENDPOINT] [--sysid N] [--radius M] ...

The demo only ever talks to the vehicle it started: the vehicle gets free loopback ports of its own (two
MAVLink links, one for the commands and one for the recorder, and a zenoh endpoint) unless --port or
--zenoh name them, a store in OUT/store, and every rov-gcs run is told its --sysid. The vehicle is checked
before and after every step: if it exits (a port in use, a bad option) the demo stops at once with the last
line of OUT/vehicle.log and exit status 1, never flying something else.

The recorder (`rov-gcs record --tlog` on the second link) is a ground station that beats, so the
separate rov-gcs runs between it need no longer FS_GCS_TIMEOUT: the recipe the README shows.
Exit status: 0 when the figures are written, 1 when a step failed (its one-line reason on stderr).
"""
from __future__ import annotations

import argparse
import json
import os
import select
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from gcs_tools.processes import free_port, start_logged, stop

BIN = Path(sys.executable).parent


class DemoFailed(Exception):
    """A step that did not work; str() is the one-line reason."""


def check_quiet(ports: list[int], listen_s: float = 1.5) -> None:
    """DemoFailed if a udp 127.0.0.1 port of `ports` is held by another program or already receives MAVLink
    (another vehicle sending there): the demo's vehicle must be the only one its ground station hears. All the
    ports are listened to at once, for listen_s (a vehicle sends its heartbeat every second)."""
    socks = []
    try:
        for port in ports:
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(s)
            try:
                s.bind(("127.0.0.1", port))
            except OSError as e:
                raise DemoFailed(f"udp port {port} is in use by another program ({e.strerror}); choose another "
                                 f"--port or leave it out for a free one") from None
        readable, _, _ = select.select(socks, [], [], listen_s)
        if readable:
            s = readable[0]
            _, sender = s.recvfrom(65535)
            raise DemoFailed(f"udp port {s.getsockname()[1]} already receives from {sender[0]}:{sender[1]} "
                             f"(another vehicle?); choose another --port or leave it out for a free one")
    finally:
        for s in socks:
            s.close()


def _tool(name: str) -> str:
    path = BIN / name
    return str(path) if path.exists() else (shutil.which(name) or name)


class Demo:
    """The demo's processes: its vehicle, its recorder, and the rov-gcs runs between them."""

    def __init__(self, out: Path, port: int, record_port: int, zenoh: str, sysid: int, speedup: float,
                 verbose: bool = True):
        self.out, self.port, self.record_port, self.zenoh, self.sysid = out, port, record_port, zenoh, sysid
        self.speedup, self.verbose = speedup, verbose
        self.vehicle: subprocess.Popen | None = None
        self.recorder: subprocess.Popen | None = None

    def say(self, text: str) -> None:
        if self.verbose:
            print(f"demo: {text}", flush=True)

    # ----- the vehicle ----------------------------------------------------------------------------
    def start_vehicle(self) -> None:
        cmd = [_tool("rov-vehicle"), "--speedup", f"{self.speedup:g}", "--store", str(self.out / "store"),
               "--sysid", str(self.sysid), "--zenoh-listen", self.zenoh,
               "--mavlink", f"udpout:127.0.0.1:{self.port}", "--mavlink", f"udpout:127.0.0.1:{self.record_port}"]
        self.say(f"vehicle sysid {self.sysid}: MAVLink to udp 127.0.0.1:{self.port} (commands) and "
                 f":{self.record_port} (recorder), zenoh on {self.zenoh}, log {self.out / 'vehicle.log'}")
        self.vehicle = start_logged(cmd, self.out / "vehicle.log")

    def check_vehicle(self) -> None:
        """DemoFailed if the demo's own vehicle has exited (with the last line of its log)."""
        if self.vehicle is None or self.vehicle.poll() is None:
            return
        lines = (self.out / "vehicle.log").read_text(errors="replace").strip().splitlines()
        last = lines[-1] if lines else "(no output)"
        raise DemoFailed(f"the demo's vehicle exited (status {self.vehicle.returncode}): {last}")

    # ----- rov-gcs runs ----------------------------------------------------------------------------
    def gcs(self, *args: str, timeout: float = 60.0, connect_s: float = 30.0) -> dict:
        """One rov-gcs run against the demo's vehicle (its port and sysid), watched: the vehicle must live."""
        self.check_vehicle()
        cmd = [_tool("rov-gcs"), "--connect", f"udpin:127.0.0.1:{self.port}", "--sysid", str(self.sysid),
               "--timeout", f"{connect_s:g}", "--json", *args]
        self.say("rov-gcs " + " ".join(args))
        run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + timeout
        while run.poll() is None:
            if self.vehicle.poll() is not None or time.monotonic() > deadline:
                run.kill()
                run.communicate()
                self.check_vehicle()
                raise DemoFailed(f"rov-gcs {' '.join(args)}: no answer within {timeout:g} s")
            time.sleep(0.1)
        out, err = run.communicate()
        self.check_vehicle()
        if run.returncode != 0:
            raise DemoFailed(err.strip().splitlines()[-1] if err.strip() else
                             f"rov-gcs {' '.join(args)} failed ({run.returncode})")
        lines = out.strip().splitlines()
        return json.loads(lines[-1]) if lines else {}

    def start_recorder(self) -> None:
        cmd = [_tool("rov-gcs"), "--connect", f"udpin:127.0.0.1:{self.record_port}", "--sysid", str(self.sysid),
               "--timeout", "30", "--json", "record", str(self.out / "helix.npz"), "--zenoh", self.zenoh,
               "--tlog", str(self.out / "helix.tlog")]
        self.say(f"rov-gcs record {self.out / 'helix.npz'} --tlog {self.out / 'helix.tlog'} (beats while it runs)")
        self.recorder = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        tlog = self.out / "helix.tlog"
        deadline = time.monotonic() + 40.0
        while not (tlog.exists() and tlog.stat().st_size > 0):         # it heard the vehicle
            self.check_vehicle()
            if self.recorder.poll() is not None:
                raise DemoFailed("the recorder stopped: " + (self.recorder.communicate()[1].strip() or "no reason"))
            if time.monotonic() > deadline:
                raise DemoFailed("the recorder heard nothing from the vehicle within 40 s")
            time.sleep(0.2)
        time.sleep(1.0)                            # its zenoh subscription is up too

    def stop_recorder(self) -> dict:
        self.check_vehicle()
        if self.recorder.poll() is not None:
            raise DemoFailed("the recorder stopped early: " + (self.recorder.communicate()[1].strip() or "no reason"))
        self.recorder.send_signal(signal.SIGTERM)
        out, err = self.recorder.communicate(timeout=60)
        code, self.recorder = self.recorder.returncode, None
        if code != 0:
            raise DemoFailed("the recorder failed: " + (err.strip().splitlines()[-1] if err.strip() else str(code)))
        meta = json.loads(out.strip().splitlines()[-1])
        if not sum(meta["frames"].values()) or not meta.get("tlog_messages"):
            raise DemoFailed(f"the recording is empty: {sum(meta['frames'].values())} zenoh frames, "
                             f"{meta.get('tlog_messages', 0)} MAVLink messages")
        return meta

    def close(self) -> None:
        stop(self.recorder, self.vehicle)


def fly(demo: Demo, radius: float, depth_per_turn: float, turns: float, speed: float) -> dict:
    """The steps: ready, record, GUIDED, arm, dive to 2 m, the helix, disarm, stop recording, plot. The ports
    were found quiet (check_quiet) before the output directory was emptied."""
    demo.start_vehicle()
    # A first start after installing compiles the vehicle's kernels before its first heartbeat: allow minutes.
    demo.say("waiting for the vehicle (its first start after an install compiles for a minute or more)")
    demo.gcs("wait", "ready", "--timeout", "120", timeout=420, connect_s=300)
    demo.start_recorder()
    demo.gcs("mode", "GUIDED")
    demo.gcs("arm")
    demo.gcs("depth", "2")
    demo.gcs("wait", "depth", "2", "--tol", "0.1", "--timeout", "60", timeout=90)
    helix = demo.gcs("helix", "--radius", f"{radius:g}", "--depth-per-turn", f"{depth_per_turn:g}",
                     "--turns", f"{turns:g}", "--speed", f"{speed:g}")
    wait = 60 + 3 * helix["duration_s"] / demo.speedup
    demo.gcs("wait", "mission-complete", "--timeout", f"{wait:.0f}", timeout=wait + 30)
    demo.gcs("disarm")
    meta = demo.stop_recorder()
    plots = demo.out / "plots"
    demo.say(f"rov-gcs plot {demo.out / 'helix.npz'} --out {plots}")
    p = subprocess.run([_tool("rov-gcs"), "--json", "plot", str(demo.out / "helix.npz"), "--out", str(plots),
                        "--no-progress"], capture_output=True, text=True, timeout=300)
    if p.returncode != 0:
        raise DemoFailed(p.stderr.strip() or "rov-gcs plot failed")
    return {"recording": meta, "plot": json.loads(p.stdout.strip().splitlines()[-1])}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m gcs_tools.demo", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=Path("demo-out"),
                   help="output directory, emptied once the ports are found free (default demo-out)")
    p.add_argument("--port", type=int, default=0, help="udp port the vehicle sends commands' MAVLink to "
                                                       "(default 0: a free one); the recorder's is a second free one")
    p.add_argument("--zenoh", default=None, metavar="ENDPOINT", help="the vehicle's zenoh endpoint (default: a free port)")
    p.add_argument("--sysid", type=int, default=1, help="the demo vehicle's MAVLink system id (default 1)")
    p.add_argument("--speedup", type=float, default=10.0, help="simulated seconds per wall second (default 10)")
    p.add_argument("--radius", type=float, default=10.0, help="helix radius [m] (default 10)")
    p.add_argument("--depth-per-turn", type=float, default=1.2566, metavar="M",
                   help="helix descent per turn [m] (default 1.2566: the paper's 2 m/rad at a tenth of its size)")
    p.add_argument("--turns", type=float, default=1.0, help="helix turns (default 1)")
    p.add_argument("--speed", type=float, default=0.5, help="path speed [m/s] (default 0.5)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not 1 <= args.sysid <= 255:
        print(f"demo: --sysid must be 1..255, got {args.sysid}", file=sys.stderr)
        return 2
    out = args.out
    port = args.port or free_port()
    record_port = free_port()
    while record_port == port:
        record_port = free_port()
    try:
        check_quiet([port, record_port])       # before anything changes: a refusal leaves the last demo's output
    except DemoFailed as e:
        print(f"demo: {e}", file=sys.stderr)
        return 1
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    zenoh = args.zenoh or f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    demo = Demo(out, port, record_port, zenoh, args.sysid, args.speedup)
    previous = signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    try:
        result = fly(demo, args.radius, args.depth_per_turn, args.turns, args.speed)
    except DemoFailed as e:
        print(f"demo: {e}", file=sys.stderr)
        return 1
    finally:
        demo.close()
        signal.signal(signal.SIGTERM, previous)
    t = result["plot"]["tracking"]
    print(f"demo: tracking ({t['modes']} modes, {t['duration_s']:.0f} s): RMS 3-D {t['rms_3d_m']:.3f} m "
          f"(x {t['rms_x_m']:.3f}, y {t['rms_y_m']:.3f}, z {t['rms_z_m']:.3f})")
    print(f"demo: figures in {out / 'plots'}, telemetry {out / 'helix.npz'}, MAVLink {out / 'helix.tlog'}")
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
