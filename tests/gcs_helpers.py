"""Shared set-ups for the rov-gcs tests: free loopback ports, a real rov-vehicle subprocess, running rov-gcs."""
from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
from pathlib import Path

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
