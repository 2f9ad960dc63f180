"""Shared set-ups for the rov-gcs tests: free loopback ports, a real rov-vehicle subprocess, running rov-gcs."""
from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from gcs_tools.client import Vehicle

from gcs_tools.processes import free_port, start_logged, stop  # noqa: F401 (free_port: the tests import it from here)

VENV_BIN = Path(sys.executable).parent
ROV_VEHICLE = str(VENV_BIN / "rov-vehicle")
ROV_GCS = str(VENV_BIN / "rov-gcs")


def start_vehicle(store: Path, port: int, *extra: str, speedup: float = 10) -> subprocess.Popen:
    """rov-vehicle sending MAVLink to udp 127.0.0.1:port, its log in store/../vehicle.log; stop_vehicle stops it."""
    return start_logged([ROV_VEHICLE, "--mavlink", f"udpout:127.0.0.1:{port}", "--speedup", str(speedup),
                         "--store", str(store), *extra], Path(store).parent / "vehicle.log")


def stop_vehicle(proc: subprocess.Popen) -> None:
    """SIGTERM, then SIGKILL after 10 s (gcs_tools.processes.stop)."""
    stop(proc)


class Gcs:
    """Runs `rov-gcs --connect udpin:127.0.0.1:PORT --json ...` and returns (exit code, result, stderr)."""

    def __init__(self, port: int):
        self.url = f"udpin:127.0.0.1:{port}"

    def run(self, *args: str, timeout: float = 90, json_out: bool = True) -> tuple[int, dict | None, str]:
        cmd = [ROV_GCS, "--connect", self.url, "--timeout", "15"] + (["--json"] if json_out else []) + list(args)
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        result = json.loads(p.stdout.strip().splitlines()[-1]) if json_out and p.returncode == 0 and p.stdout.strip() else None
        return p.returncode, result, p.stderr.strip()

    def wait_up(self, seconds: float = 300) -> dict:
        """Wait for a just-started vehicle's first heartbeat and readiness (a first start compiles; a loaded
        machine takes minutes), then the usual 15 s per run applies."""
        return self.ok("--timeout", f"{seconds:g}", "wait", "ready", "--timeout", f"{seconds:g}", timeout=2 * seconds + 30)

    def ok(self, *args: str, timeout: float = 90) -> dict:
        code, result, err = self.run(*args, timeout=timeout)
        assert code == 0, f"rov-gcs {' '.join(args)} failed ({code}): {err}"
        return result


class Lines:
    """Collects a pipe's lines on a thread."""

    def __init__(self, stream):
        self.lines: list[str] = []
        self._thread = threading.Thread(target=lambda: [self.lines.append(line) for line in stream], daemon=True)
        self._thread.start()

    def wait_for(self, text: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for line in self.lines:
                if text in line:
                    return line
            time.sleep(0.1)
        raise AssertionError(f"no {text!r} within {timeout} s; got {self.lines}")


class RecordedFlight:
    """A rov-vehicle at --speedup 10 (depth 1 m, its store in `tmp`) on a command link and a second link, with
    `rov-gcs record OUT --zenoh EP --tlog TLOG` on the second link, as the README's recipe has it:

        with RecordedFlight(tmp, tmp / "flight.mcap", tmp / "flight.tlog") as f:
            f.v.set_mode("GUIDED") ...        # gcs_tools.client.Vehicle on the command link
            meta = f.stop_recorder()          # the recorder's --json summary, after SIGINT and exit 0

    On entry the recorder is subscribed ("recording to"); on exit whatever still runs is stopped."""

    def __init__(self, tmp: Path, out: Path, tlog_path: Path, connect_timeout: float = 20):
        self.tmp, self.out, self.tlog = Path(tmp), Path(out), Path(tlog_path)
        self.cmd_port, self.tlog_port = free_port(), free_port()
        self.zenoh = f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
        self.connect_timeout = connect_timeout
        self.vehicle = self.recorder = self.v = None

    def __enter__(self) -> "RecordedFlight":
        self.vehicle = start_vehicle(self.tmp / "store", self.cmd_port, "--mavlink",
                                     f"udpout:127.0.0.1:{self.tlog_port}", "--zenoh-listen", self.zenoh,
                                     "--depth", "1")
        try:
            self.v = Vehicle(f"udpin:127.0.0.1:{self.cmd_port}", timeout=self.connect_timeout).connect()
            self.recorder = subprocess.Popen([ROV_GCS, "--connect", f"udpin:127.0.0.1:{self.tlog_port}", "--json",
                                              "record", str(self.out), "--zenoh", self.zenoh, "--tlog",
                                              str(self.tlog)],
                                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            self.err = Lines(self.recorder.stderr)
            self.err.wait_for("recording to", 120)   # its session is up (it prints that once subscribed)
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def stop_recorder(self, timeout: float = 60) -> dict:
        """Close the command link, SIGINT the recorder, assert it exits 0; its last stdout line (JSON)."""
        self._close_link()
        self.recorder.send_signal(signal.SIGINT)
        self.recorder.wait(timeout)
        self.err._thread.join(5)
        out = self.recorder.stdout.read()
        assert self.recorder.returncode == 0, self.err.lines
        return json.loads(out.strip().splitlines()[-1])

    def _close_link(self) -> None:
        if self.v is not None:
            v, self.v = self.v, None
            v.close()

    def __exit__(self, *exc) -> None:
        try:
            self._close_link()
        finally:
            if self.recorder is not None and self.recorder.poll() is None:
                self.recorder.kill()
                self.recorder.wait()
            stop_vehicle(self.vehicle)
