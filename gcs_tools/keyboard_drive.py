"""`rov-gcs drive --keys`: drive the vehicle from the keyboard, as QGroundControl's virtual joystick or a
gamepad does: MANUAL_CONTROL streamed at 10 Hz of wall time or more while the heartbeat goes on, keys for
the sticks, the mode and arming, and one status line.

A terminal sends no key releases, only presses (and repeats while a key is held), so a stick latches: each
press moves it one `step` (0.1 of full deflection by default) and it stays there until the opposite key,
or the stop key centres every stick. The vehicle does with the sticks what its mode says (ArduSub): MANUAL
passes them to the thrusters, STABILIZE holds attitude, ALT_HOLD also holds depth unless the heave stick
moves. Stick directions: forward +ahead, lateral +starboard, heave +down, yaw +clockwise (body FRD).

The terminal is put in cbreak mode (keys arrive one by one, unechoed; Ctrl-C still interrupts) and is
restored however the loop ends: q, Ctrl-C, SIGTERM, or an error.
"""
from __future__ import annotations

import math
import os
import select
import shutil
import signal
import sys
import termios
import threading
import time
import tty

from gcs_tools.client import BadInput, GcsError

STICK_KEYS = {                      # key -> (stick index, direction): 0 forward, 1 lateral, 2 down, 3 yaw
    "w": (0, +1), "s": (0, -1), "\x1b[A": (0, +1), "\x1b[B": (0, -1),
    "d": (1, +1), "a": (1, -1),
    "f": (2, +1), "r": (2, -1),
    "l": (3, +1), "j": (3, -1), "\x1b[C": (3, +1), "\x1b[D": (3, -1),
}
MODE_KEYS = {"1": "MANUAL", "2": "STABILIZE", "3": "ALT_HOLD"}
STOP_KEYS = (" ", "0")
ARM_KEY, DISARM_KEY, QUIT_KEY = "e", "x", "q"
HELP = ("keys: w/s or up/down forward/back, a/d left/right, r/f rise/fall, j/l or left/right yaw; "
        "space stop (sticks centred); 1 MANUAL, 2 STABILIZE, 3 ALT_HOLD; e arm, x disarm; q quit")
MIN_STREAM_HZ = 10.0                # MANUAL_CONTROL at least this often [wall Hz]
NOTE_S = 4.0                        # a note (a command's answer, an unknown key) shows this long [wall s]
STATUS_PERIOD_S = 0.2               # the status line is redrawn at most this often [wall s]


def split_keys(data: str) -> list[str]:
    """Keys from what a terminal sent: single characters, and the escape sequences of the arrow keys."""
    keys, i = [], 0
    while i < len(data):
        if data.startswith("\x1b[", i) and i + 2 < len(data):
            keys.append(data[i:i + 3])
            i += 3
        else:
            keys.append(data[i])
            i += 1
    return keys


class Sticks:
    """Four latched stick positions in [-1, 1]: forward, lateral, down, yaw."""

    def __init__(self, step: float):
        if not (math.isfinite(step) and 0 < step <= 1):
            raise BadInput(f"--step must be in (0, 1], got {step!r}")
        self.step, self.values = step, [0.0, 0.0, 0.0, 0.0]

    def press(self, key: str) -> bool:
        """Apply a stick or stop key; False if the key is neither."""
        if key in STOP_KEYS:
            self.values = [0.0, 0.0, 0.0, 0.0]
            return True
        if key not in STICK_KEYS:
            return False
        axis, sign = STICK_KEYS[key]
        self.values[axis] = round(max(-1.0, min(1.0, self.values[axis] + sign * self.step)), 6)
        return True

    def text(self) -> str:
        f, lat, d, y = self.values
        return f"fwd {f:+.1f} lat {lat:+.1f} dn {d:+.1f} yaw {y:+.1f}"


class KeyboardDrive:
    """The loop: keys in from `fd` (a terminal), MANUAL_CONTROL out, the status line to `out`."""

    def __init__(self, vehicle, step: float = 0.1, fd: int | None = None, out=None):
        self.v, self.sticks = vehicle, Sticks(step)
        self.fd = sys.stdin.fileno() if fd is None else fd
        self.out = out or sys.stdout
        self._note, self._note_t = "", 0.0
        self.keys = 0
        self.started = time.monotonic()
        self._job: threading.Thread | None = None

    @property
    def note(self) -> str:
        return self._note if time.monotonic() - self._note_t < NOTE_S else ""

    @note.setter
    def note(self, text: str) -> None:
        self._note, self._note_t = text, time.monotonic()

    def _command(self, label: str, action) -> None:
        """Arm, disarm or change mode on a thread of its own, so the sticks keep streaming meanwhile."""
        if self._job is not None and self._job.is_alive():
            self.note = "busy: the last command has not been answered yet"
            return
        self.note = f"{label}..."

        def run():
            try:
                action()
                self.note = f"{label}: done"
            except GcsError as e:
                self.note = f"{label}: {e}"
        self._job = threading.Thread(target=run, name=label, daemon=True)
        self._job.start()

    def handle(self, key: str) -> bool:
        """One key; False for quit."""
        self.keys += 1
        if key == QUIT_KEY:
            return False
        if self.sticks.press(key):
            return True
        if key in MODE_KEYS:
            self._command(f"mode {MODE_KEYS[key]}", lambda: self.v.set_mode(MODE_KEYS[key]))
        elif key == ARM_KEY:
            self._command("arm", self.v.arm)
        elif key == DISARM_KEY:
            self._command("disarm", self.v.disarm)
        else:
            self.note = f"key {key!r} does nothing (q quits)"
        return True

    def status_line(self) -> str:
        v = self.v
        parts = [v.mode, "ARMED" if v.armed else "disarmed"]
        if (p := v.latest.get("LOCAL_POSITION_NED")) is not None:
            parts.append(f"N {p.x:+.1f} E {p.y:+.1f} depth {p.z:.1f} m")
        if (a := v.latest.get("ATTITUDE")) is not None:
            parts.append(f"hdg {math.degrees(a.yaw) % 360:03.0f}")
        parts.append(self.sticks.text())
        texts = [text for t, _, text in list(v.statustexts) if t >= self.started]
        if note := self.note:
            parts.append(note)
        elif texts:
            parts.append(texts[-1])            # the vehicle's latest word since driving began
        width = shutil.get_terminal_size((100, 24)).columns
        return "  ".join(parts)[:max(20, width - 1)]

    def _draw(self) -> None:
        self.out.write("\r" + self.status_line() + "\x1b[K")
        self.out.flush()

    def run(self) -> dict:
        """Drive until q (or Ctrl-C, SIGTERM); the terminal is restored and the sticks centred however it ends."""
        saved = termios.tcgetattr(self.fd)
        previous_term = signal.signal(signal.SIGTERM, _raise_exit)
        started = self.started = time.monotonic()
        why = "q"
        self.out.write(HELP + "\n")
        try:
            tty.setcbreak(self.fd, termios.TCSANOW)
            next_send = next_draw = 0.0
            while True:
                now = time.monotonic()
                if now >= next_send:
                    self.v.targets.send_sticks(*self.sticks.values)
                    next_send = now + self.v.targets.stream_period(MIN_STREAM_HZ)
                if now >= next_draw:
                    self._draw()
                    next_draw = now + STATUS_PERIOD_S
                ready, _, _ = select.select([self.fd], [], [], max(0.0, min(next_send, next_draw) - now))
                if not ready:
                    continue
                data = os.read(self.fd, 64).decode("utf-8", errors="replace")
                if not data:
                    why = "end of input"
                    break
                if not all(self.handle(k) for k in split_keys(data)):
                    break
        except KeyboardInterrupt:
            why = "Ctrl-C"
        finally:
            termios.tcsetattr(self.fd, termios.TCSADRAIN, saved)
            signal.signal(signal.SIGTERM, previous_term)
            try:
                self.v.targets.centre_sticks()
            finally:
                self.out.write("\n")
                self.out.flush()
        return {"command": "drive --keys", "ended_by": why, "keys": self.keys,
                "wall_s": round(time.monotonic() - started, 1), "mode": self.v.mode, "armed": self.v.armed}


def _raise_exit(*_):
    raise SystemExit(143)


def require_terminal() -> None:
    """BadInput unless stdin is a terminal (checked before connecting: a script gets one line at once)."""
    try:
        ok = os.isatty(sys.stdin.fileno())
    except (AttributeError, ValueError, OSError):      # no stdin at all, or a closed one
        ok = False
    if not ok:
        raise BadInput("drive --keys needs a terminal and stdin is not one; from a script use "
                       "drive --forward F --lateral L --down D --yaw R --duration S")


def check_options(sticks_given: list[str], duration: float | None, step: float) -> None:
    """BadInput for stick values or a duration beside --keys, a step outside (0, 1], or no terminal."""
    given = [f"--{n}" for n in sticks_given] + (["--duration"] if duration is not None else [])
    if given:
        raise BadInput(f"drive --keys takes the sticks from the keyboard: leave out {' '.join(given)}")
    if not 0 < step <= 1:
        raise BadInput(f"--step must be in (0, 1], got {step:g}")
    require_terminal()


def drive(vehicle, step: float = 0.1) -> dict:
    """rov-gcs drive --keys on this process's terminal (BadInput if stdin is not one)."""
    require_terminal()
    return KeyboardDrive(vehicle, step).run()
