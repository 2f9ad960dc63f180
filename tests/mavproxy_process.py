"""mavproxy.py (MAVProxy 1.8.75, installed by `make install`) as a subprocess driven through stdin/stdout, for the
tests that check what a MAVProxy user sees: `send(line)` types a command, `expect(regex)` waits for its words."""
from __future__ import annotations

import queue
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

MAVPROXY = Path(sys.executable).parent / "mavproxy.py"

# A MAVProxy module the test loads to read what MAVProxy itself calls the vehicle (mpstate.vehicle_name,
# set from HEARTBEAT.type in mavproxy_link); MAVProxy prints it nowhere by itself.
PROBE_MODULE = '''
from MAVProxy.modules.lib import mp_module


class RovProbe(mp_module.MPModule):
    def __init__(self, mpstate):
        super().__init__(mpstate, "rovprobe", "what MAVProxy knows of the vehicle")
        self.add_command("rovprobe", self.cmd_probe, "print the vehicle name and type")

    def cmd_probe(self, args):
        print("rovprobe vehicle_name=%s vehicle_type=%s" % (self.mpstate.vehicle_name, self.mpstate.vehicle_type))


def init(mpstate):
    return RovProbe(mpstate)
'''


class MavProxy:
    """mavproxy.py as a subprocess: `send(line)` writes to its stdin, `expect(regex)` reads its stdout."""

    def __init__(self, master: str, workdir: Path):
        if not MAVPROXY.exists():
            pytest.fail(f"{MAVPROXY} is missing: install MAVProxy 1.8.75 (make install)")
        (workdir / "rovprobe.py").write_text(PROBE_MODULE)
        self.proc = subprocess.Popen(
            [sys.executable, str(MAVPROXY), f"--master={master}", "--source-system=255",
             f"--state-basedir={workdir}"],
            cwd=workdir, env={"PYTHONPATH": str(workdir), "PYTHONUNBUFFERED": "1", "PATH": "/usr/bin:/bin",
                 "HOME": str(workdir)},
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
        self.lines: list[str] = []
        self._new: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            self._new.put(line.rstrip("\n"))
        self._new.put(None)

    def send(self, line: str) -> None:
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout: float = 15.0) -> re.Match:
        """The first line from now on matching `pattern`; fails with MAVProxy's recent output otherwise."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self._new.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                break
            if line is None:
                pytest.fail(f"MAVProxy exited ({self.proc.poll()}) waiting for {pattern!r}:\n" + self.tail())
            self.lines.append(line)
            m = regex.search(line)
            if m:
                return m
        pytest.fail(f"MAVProxy never printed {pattern!r} in {timeout} s:\n" + self.tail())

    def tail(self, n: int = 30) -> str:
        return "\n".join(self.lines[-n:])

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self.send("exit")
                self.proc.wait(5)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(5)
