"""`rov-gcs drive --keys`, the keyboard driving mode: through a real pseudo-terminal (python's pty) against a
real rov-vehicle, watched by a separate pymavlink listener on the vehicle's second link. Pressing the mode
and arm keys changes the mode and arms; the forward key moves the vehicle ahead along its heading; the stop
key brings it to rest; q quits; the terminal's settings are the same afterwards (also after SIGTERM and
Ctrl-C); without a terminal the mode is refused in one line. The key handling itself without a terminal:
the first tests."""
from __future__ import annotations

import fcntl
import math
import os
import signal
import struct
import subprocess
import termios
import threading
import time

import pytest
from pymavlink import mavutil

from gcs_tools.keyboard_drive import Sticks, split_keys
from tests.gcs_helpers import ROV_GCS, Gcs, free_port, start_vehicle, stop_vehicle


def test_keys_latch_the_sticks_and_space_centres_them():
    sticks = Sticks(0.1)
    for key in split_keys("www" + "\x1b[A" + "a" + "ff" + "\x1b[C"):
        assert sticks.press(key)
    assert sticks.values == [0.4, -0.1, 0.2, 0.1]
    for _ in range(30):
        sticks.press("s")
    assert sticks.values[0] == -1.0                  # clamped at full deflection
    assert sticks.press(" ") and sticks.values == [0.0, 0.0, 0.0, 0.0]
    assert not sticks.press("q") and not sticks.press("e")     # not stick keys: the loop handles them


def test_drive_keys_without_a_terminal_is_one_line_and_nothing_is_sent():
    port = free_port()
    p = subprocess.run([ROV_GCS, "--connect", f"udpin:127.0.0.1:{port}", "drive", "--keys"], stdin=subprocess.DEVNULL,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    assert p.stderr.strip() == ("rov-gcs: drive --keys needs a terminal and stdin is not one; from a script use "
                                "drive --forward F --lateral L --down D --yaw R --duration S")
    p = subprocess.run([ROV_GCS, "--connect", f"udpin:127.0.0.1:{port}", "drive", "--keys", "--forward", "0.5"],
                       stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "leave out --forward" in p.stderr


class Listener:
    """A passive pymavlink ground station on the vehicle's second link: the latest of each message."""

    def __init__(self, port: int):
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
        self.latest: dict = {}
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop:
            m = self.conn.recv_match(blocking=True, timeout=0.2)
            if m is not None and m.get_srcSystem() == 1:
                self.latest[m.get_type()] = m

    def wait(self, what: str, predicate, timeout: float = 60.0):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                if predicate(self.latest):
                    return
            except KeyError:
                pass
            time.sleep(0.05)
        raise AssertionError(f"{what}: not within {timeout} s")

    def forward_of(self, start, heading: float) -> float:
        p = self.latest["LOCAL_POSITION_NED"]
        return (p.x - start[0]) * math.cos(heading) + (p.y - start[1]) * math.sin(heading)

    def speed_ahead(self, heading: float) -> float:
        p = self.latest["LOCAL_POSITION_NED"]
        return p.vx * math.cos(heading) + p.vy * math.sin(heading)

    def close(self):
        self._stop = True
        self._thread.join(2)
        self.conn.close()


class Pty:
    """A pseudo-terminal 120 columns wide; rov-gcs runs with it as stdin, stdout, stderr and controlling
    terminal (so Ctrl-C is a SIGINT, as in a terminal). What it writes is drained on a thread."""

    def __init__(self):
        self.master, self.slave = os.openpty()
        fcntl.ioctl(self.slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))
        self.before = termios.tcgetattr(self.slave)
        self.output = bytearray()
        self._thread = threading.Thread(target=self._drain, daemon=True)
        self._thread.start()

    def _drain(self):
        while True:
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            if not data:
                return
            self.output += data

    def start(self, *args: str) -> subprocess.Popen:
        slave = self.slave
        self.mark = len(self.output)

        def controlling_terminal():
            os.setsid()
            fcntl.ioctl(0, termios.TIOCSCTTY, 0)          # stdin is the pty's slave
        return subprocess.Popen([ROV_GCS, *args], stdin=slave, stdout=slave, stderr=slave,
                                preexec_fn=controlling_terminal)

    def press(self, keys: str) -> None:
        """Type keys; what the terminal shows from now on is what wait_text looks at."""
        self.mark = len(self.output)
        for k in split_keys(keys):
            os.write(self.master, k.encode())
            time.sleep(0.05)

    mark = 0

    def text(self, since: int = 0) -> str:
        return self.output[since:].decode(errors="replace")

    def wait_text(self, text: str, timeout: float = 60.0) -> None:
        """Wait for `text` in what the terminal showed since the last keys were typed."""
        deadline = time.monotonic() + timeout
        while text not in self.text(self.mark):
            assert time.monotonic() < deadline, f"no {text!r} on the terminal within {timeout} s: {self.text()[-400:]!r}"
            time.sleep(0.05)

    def restored(self) -> bool:
        return termios.tcgetattr(self.slave) == self.before

    def close(self):
        os.close(self.slave)
        os.close(self.master)
        self._thread.join(2)


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    """rov-vehicle at --speedup 10, 3 m down, on two links: rov-gcs on the first, the listener on the second."""
    port, watch_port = free_port(), free_port()
    proc = start_vehicle(tmp_path_factory.mktemp("keys") / "store", port, "--no-zenoh", "--depth", "3",
                         "--mavlink", f"udpout:127.0.0.1:{watch_port}")
    listener = Listener(watch_port)
    try:
        Gcs(port).wait_up()
        yield port, listener
    finally:
        listener.close()
        stop_vehicle(proc)


@pytest.mark.slow
def test_forward_key_drives_ahead_stop_key_stops_q_quits_and_the_terminal_is_restored(vehicle):
    port, listener = vehicle
    Gcs(port).ok("mode", "MANUAL")
    pty, proc = Pty(), None
    try:
        proc = pty.start("--connect", f"udpin:127.0.0.1:{port}", "drive", "--keys")
        pty.wait_text("q quit")                              # the help line, then the status line
        pty.wait_text("disarmed")
        assert not pty.restored()                            # cbreak: keys arrive one by one, unechoed
        pty.press("3")                                       # ALT_HOLD
        listener.wait("mode ALT_HOLD", lambda s: s["HEARTBEAT"].custom_mode == 2)
        pty.press("e")                                       # arm
        listener.wait("armed", lambda s: s["HEARTBEAT"].base_mode & 128)
        pty.wait_text("ALT_HOLD  ARMED")
        heading = listener.latest["ATTITUDE"].yaw
        p = listener.latest["LOCAL_POSITION_NED"]
        start, depth = (p.x, p.y), p.z
        pty.press("wwwww")                                   # forward stick 0.5
        pty.wait_text("fwd +0.5")
        listener.wait("1 m ahead", lambda s: listener.forward_of(start, heading) > 1.0)
        moving = listener.speed_ahead(heading)
        assert moving > 0.2
        assert abs(listener.latest["LOCAL_POSITION_NED"].z - depth) < 0.3     # ALT_HOLD held the depth
        pty.press(" ")                                       # stop: every stick centred
        pty.wait_text("fwd +0.0")
        listener.wait("at rest", lambda s: abs(listener.speed_ahead(heading)) < 0.05)
        at_rest = listener.forward_of(start, heading)
        time.sleep(1.0)                                      # 10 s of the vehicle's clock
        assert abs(listener.forward_of(start, heading) - at_rest) < 0.3
        pty.press("q")
        assert proc.wait(30) == 0
        assert pty.restored()
        assert listener.latest["HEARTBEAT"].base_mode & 128  # quitting leaves the vehicle as it was (armed)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        pty.close()
    Gcs(port).run("disarm")             # if the GCS failsafe has not disarmed it already


@pytest.mark.slow
@pytest.mark.parametrize("how", ["SIGTERM", "Ctrl-C"])
def test_the_terminal_is_restored_when_the_mode_is_interrupted(vehicle, how):
    port, listener = vehicle
    pty, proc = Pty(), None
    try:
        proc = pty.start("--connect", f"udpin:127.0.0.1:{port}", "drive", "--keys")
        pty.wait_text("disarmed")
        pty.press("ww")
        pty.wait_text("fwd +0.2")
        assert not pty.restored()
        if how == "SIGTERM":
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(30) == 143
        else:
            pty.press("\x03")
            assert proc.wait(30) == 0
        assert pty.restored()
        assert "Traceback" not in pty.text()
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
        pty.close()
