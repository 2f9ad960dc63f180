"""The local processes the ground tools start (a vehicle, a recorder, a viewer) and the loopback ports they get.

    port = free_port()                                 # udp; free_port(socket.SOCK_STREAM) for tcp
    proc = start_logged([...], out / "vehicle.log")    # stdout and stderr into the log file
    stop(proc, recorder)                               # SIGTERM to all, then SIGKILL what is left after grace_s
    wait_listening(port, timeout_s)                    # until a tcp server accepts on 127.0.0.1:port

One home for these, because the demo (gcs_tools/demo.py), the viewer (gcs_tools/view/cli.py), the tests and
the bench scripts all start and stop such processes.
"""
from __future__ import annotations

import socket
import subprocess
import time
from pathlib import Path


def free_port(kind: int = socket.SOCK_DGRAM) -> int:
    """A loopback port nobody holds now (the kernel's choice): SOCK_DGRAM for udp, SOCK_STREAM for tcp."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def listening(port: int) -> bool:
    """Whether something accepts TCP connections on 127.0.0.1:port now."""
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def wait_listening(port: int, timeout_s: float, poll_s: float = 0.2,
                   proc: subprocess.Popen | None = None) -> bool:
    """Until something accepts TCP connections on 127.0.0.1:port (True), timeout_s [s] passes or proc exits
    (False)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            return False
        if listening(port):
            return True
        time.sleep(poll_s)
    return False


def start_logged(cmd: list[str], log_path: Path, **popen) -> subprocess.Popen:
    """Popen(cmd) with its stdout and stderr written to log_path (created or emptied); stop() ends it."""
    with open(log_path, "w") as log:
        return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, **popen)


def stop(*procs: subprocess.Popen | None, grace_s: float = 10.0) -> None:
    """Ask each running process to end (SIGTERM, all at once, so they stop side by side), wait up to grace_s
    for all of them, then SIGKILL and reap whatever is still running. None and finished processes are skipped;
    every process is reaped (no zombie) when this returns."""
    live = [p for p in procs if p is not None and p.poll() is None]
    for p in live:
        p.terminate()
    deadline = time.monotonic() + grace_s
    for p in live:
        try:
            p.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
    for p in procs:             # reap the ones that had already finished too
        if p is not None:
            p.wait()
