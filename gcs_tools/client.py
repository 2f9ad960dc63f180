"""A ground station's connection to one ArduSub-compatible vehicle, on pymavlink.

    with Vehicle("udpin:127.0.0.1:14550") as v:
        v.set_mode("GUIDED"); v.arm(); v.goto(5, 0, 3); v.wait_position(5, 0, 3, tol=0.3, timeout=120)

Behaviour follows what ArduSub expects of a GCS (shared/reference/ardusub_conventions.md):
- We are system 255 (MAV_GCS_SYSID's default), component 190 (MAV_COMP_ID_MISSIONPLANNER), MAVLink 2.
- One background thread reads every message (the latest of each type is kept, and waiters get what they
  asked for); a second sends our HEARTBEAT. ArduSub counts FS_GCS_TIMEOUT in simulated time, so at
  --speedup 10 a 1 Hz heartbeat looks lost; by default ("auto") we beat at 2 Hz of the vehicle's clock,
  measured from time_boot_ms against our wall clock (at least 1 Hz, at most 50 Hz of wall time).
- Commands go as COMMAND_LONG and wait for their COMMAND_ACK; a refusal raises Refused with the ACK result
  and the STATUSTEXT reason the vehicle sent with it. Targets without an ACK (SET_POSITION_TARGET_*) are
  confirmed by the vehicle's POSITION_TARGET_LOCAL_NED, or refused by its STATUSTEXT.
- Timeouts are wall-clock seconds (the script's clock), positions metres NED from home, angles radians
  in this API (the CLI takes degrees), depth metres down.
"""
from __future__ import annotations

import fnmatch
import math
import os
import struct
import threading
import time
from collections import deque
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")      # before pymavlink loads its dialect: signing needs MAVLink 2
from pymavlink import mavutil  # noqa: E402

from gcs_tools import paramfile, waypoints  # noqa: E402
from gcs_tools.waypoints import Waypoint  # noqa: E402

M = mavutil.mavlink
DEFAULT_URL = "udpin:127.0.0.1:14550"
GCS_SYSID, GCS_COMPID = 255, M.MAV_COMP_ID_MISSIONPLANNER
# ArduSub custom_mode numbers (ArduSub/mode.h); pymavlink's table lacks 20 and 21.
MODES = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "CIRCLE": 7, "SURFACE": 9,
         "POSHOLD": 16, "MANUAL": 19, "MOTOR_DETECT": 20, "SURFTRAK": 21}
MODE_NAMES = {v: k for k, v in MODES.items()}
ARM_FORCE = 2989                  # ArduPilot: COMPONENT_ARM_DISARM param2 that forces arming
DISARM_FORCE = 21196              # ... and that forces either
PAPER_RADIUS_M = 100.0             # paper eq. 16: x = 100 cos t, y = 100 sin t
PAPER_DEPTH_PER_TURN_M = 4.0 * math.pi   # paper eq. 16: z = -2 t, 2 m per radian
HOLDABLE_SPEED_M_S = 0.5          # path speed the BlueROV2 Heavy holds with margin (tops out near 0.85 m/s)
STATE_NAMES = {getattr(M, n): n[len("MAV_STATE_"):] for n in dir(M) if n.startswith("MAV_STATE_")
               and n != "MAV_STATE_ENUM_END"}
_POS_ONLY = 0b0000_0001_1111_1000          # SET_POSITION_TARGET: use x, y, z (velocity, acceleration ignored)
_YAW_IGNORE, _YAW_RATE_IGNORE = 1 << 10, 1 << 11
_ATT_RATES_IGNORE = 0b0000_0111
MAX_HEARTBEAT_HZ = 50.0


class GcsError(Exception):
    """Anything that stops a ground-station action; str() is a one-line reason."""
    exit_code = 1


class NoVehicle(GcsError):
    exit_code = 3


class Refused(GcsError):
    exit_code = 1


class TimedOut(GcsError):
    exit_code = 4


class BadInput(GcsError):
    exit_code = 2


def load_signing_key(path: str | Path) -> bytes:
    """A 32-byte key from a file as the vehicle reads it: 32 raw bytes, 64 hex characters, or a passphrase
    line hashed with SHA-256 (MAVProxy's `signing setup PASSPHRASE`)."""
    import hashlib
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise BadInput(f"signing key {path}: {e.strerror or e}") from None
    if len(data) == 32 and any(b < 0x20 or b > 0x7E for b in data):
        return data
    try:
        text = data.decode("utf-8").strip()
    except UnicodeDecodeError:
        raise BadInput(f"signing key {path}: not 32 raw bytes, 64 hex characters or a passphrase") from None
    if not text:
        raise BadInput(f"signing key {path}: empty")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode("utf-8")).digest()


def write_tlog_frame(f, msg) -> None:
    """Append one received message to a .tlog: 8-byte big-endian arrival time [us since the epoch], then
    the frame as received (pymavlink's format, which mavlogdump reads). pymavlink's own setup_logfile is
    not used because its UDP reader bypasses it."""
    f.write(struct.pack(">Q", int(time.time() * 1e6)) + msg.get_msgbuf())


def mode_number(name: str | int) -> int:
    """ArduSub mode number from a name (any case) or number; BadInput naming the choices otherwise."""
    if isinstance(name, int) or str(name).isdigit():
        n = int(name)
        if n in MODE_NAMES:
            return n
    elif str(name).upper() in MODES:
        return MODES[str(name).upper()]
    raise BadInput(f"unknown mode {name!r} (one of {', '.join(MODES)})")


def _result_name(result: int) -> str:
    e = M.enums["MAV_RESULT"].get(result)
    return e.name[len("MAV_RESULT_"):] if e else str(result)


class Text:
    """A whole STATUSTEXT (MAVLink 2 chunks of 50 characters joined): severity (MAV_SEVERITY) and text."""
    __slots__ = ("severity", "text")

    def __init__(self, severity: int, text: str):
        self.severity, self.text = severity, text

    @staticmethod
    def get_type() -> str:
        return "STATUSTEXT"


class _Watch:
    """Messages of some types that arrived after the watch began (registered before sending)."""

    def __init__(self, owner: "Vehicle", types: tuple[str, ...]):
        self.owner, self.types, self.queue = owner, frozenset(types), deque()
        self.seen_texts: list[str] = []      # warnings or worse that arrived during the watch

    def __enter__(self):
        with self.owner._cond:
            self.owner._watches.append(self)
        return self

    def __exit__(self, *exc):
        with self.owner._cond:
            self.owner._watches.remove(self)

    def get(self, match, timeout: float):
        """The first queued message for which match(msg) is true, waiting up to timeout s; None if none."""
        deadline = time.monotonic() + timeout
        with self.owner._cond:
            while True:
                while self.queue:
                    msg = self.queue.popleft()
                    if msg.get_type() == "STATUSTEXT" and msg.severity <= M.MAV_SEVERITY_WARNING:
                        self.seen_texts.append(msg.text)
                    if match(msg):
                        return msg
                left = deadline - time.monotonic()
                if left <= 0 or self.owner._closed:
                    return None
                self.owner._cond.wait(left)

    def texts(self, settle: float = 0.3) -> list[str]:
        """STATUSTEXTs (warnings or worse) queued now or within `settle` s: the reasons of a refusal."""
        time.sleep(settle)
        with self.owner._cond:
            return self.seen_texts + [m.text for m in self.queue if m.get_type() == "STATUSTEXT"
                                      and m.severity <= M.MAV_SEVERITY_WARNING]


class Vehicle:
    """A connection to one vehicle. Open with connect() or `with`; every wait has a timeout [s, wall].

    url: pymavlink connection string (udpin:HOST:PORT, udpout:..., tcp:..., a serial device).
    heartbeat_hz: our HEARTBEAT rate in wall Hz, or None for "auto" (2 Hz of the vehicle's clock).
    signing_key: path of a MAVLink 2 signing key file, or None. sysid: the vehicle to talk to (None: the
    first autopilot heard). tlog: a path to record every received message as a .tlog, or None.
    """

    def __init__(self, url: str = DEFAULT_URL, timeout: float = 10.0, heartbeat_hz: float | None = None,
                 signing_key: str | Path | None = None, sysid: int | None = None, tlog: str | Path | None = None):
        if not (math.isfinite(timeout) and timeout > 0):
            raise BadInput(f"timeout must be > 0 s, got {timeout!r}")
        if heartbeat_hz is not None and not (math.isfinite(heartbeat_hz) and 0 < heartbeat_hz <= MAX_HEARTBEAT_HZ):
            raise BadInput(f"heartbeat rate must be in (0, {MAX_HEARTBEAT_HZ:g}] Hz, got {heartbeat_hz!r}")
        self.url, self.timeout, self.heartbeat_hz = url, float(timeout), heartbeat_hz
        self.key = load_signing_key(signing_key) if signing_key is not None else None
        self.target_system = sysid
        self.target_component = 1
        self.tlog_path = Path(tlog) if tlog is not None else None
        self.latest: dict[str, object] = {}
        self.statustexts: deque = deque(maxlen=200)
        self.speedup = None                  # vehicle seconds per wall second, measured
        self._clock = deque(maxlen=40)       # (wall, vehicle) time pairs for the speedup estimate
        self._watches: list[_Watch] = []
        self._cond = threading.Condition()
        self._send_lock = threading.Lock()
        self._closed = False
        self._conn = None
        self._threads: list[threading.Thread] = []
        self._param_types: dict[str, int] = {}
        self._tlog = None
        self._chunks: dict[int, list[str]] = {}

    # ----- connection ------------------------------------------------------------------------------
    def connect(self) -> "Vehicle":
        """Open the link, start beating, and wait for the vehicle's HEARTBEAT (NoVehicle after timeout)."""
        try:
            self._conn = mavutil.mavlink_connection(self.url, source_system=GCS_SYSID,
                                                    source_component=GCS_COMPID, dialect="ardupilotmega")
        except Exception as e:  # pymavlink raises many kinds for a bad URL or a busy port
            raise NoVehicle(f"cannot open {self.url}: {e}") from None
        if self.key is not None:
            self._conn.setup_signing(self.key, sign_outgoing=True)
        if self.tlog_path is not None:
            try:
                self._tlog = open(self.tlog_path, "wb")
            except OSError as e:
                self.close()
                raise BadInput(f"cannot write {self.tlog_path}: {e.strerror or e}") from None
        for target, name in ((self._read_loop, "mavlink reader"), (self._beat_loop, "gcs heartbeat")):
            t = threading.Thread(target=target, name=name, daemon=True)
            t.start()
            self._threads.append(t)
        with self._cond:
            ok = self._cond.wait_for(lambda: "HEARTBEAT" in self.latest or self._closed, self.timeout)
        if not ok or self._closed:
            self.close()
            raise NoVehicle(f"no vehicle heartbeat on {self.url} within {self.timeout:g} s")
        return self

    def close(self) -> None:
        """Stop both threads and close the link (and the tlog)."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        for t in self._threads:
            if t is not threading.current_thread():
                t.join(2.0)
        self._threads = []
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._tlog is not None:
            self._tlog.close()
            self._tlog = None

    def __enter__(self) -> "Vehicle":
        return self.connect()

    def __exit__(self, *exc) -> None:
        self.close()

    def _from_vehicle(self, msg) -> bool:
        if self.target_system is None:
            if msg.get_type() == "HEARTBEAT" and msg.type != M.MAV_TYPE_GCS \
                    and msg.autopilot != M.MAV_AUTOPILOT_INVALID:
                self.target_system, self.target_component = msg.get_srcSystem(), msg.get_srcComponent()
                return True
            return False
        return msg.get_srcSystem() == self.target_system and msg.get_srcComponent() == self.target_component

    def _read_loop(self) -> None:
        while not self._closed:
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.1)
            except Exception:   # a closed socket at shutdown, or a transient read error
                if self._closed:
                    return
                time.sleep(0.05)
                continue
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            now = time.monotonic()
            if self._tlog is not None:
                write_tlog_frame(self._tlog, msg)
            with self._cond:
                if not self._from_vehicle(msg):
                    continue
                kind = msg.get_type()
                if kind == "STATUSTEXT":
                    msg = self._assemble(msg)
                    if msg is None:
                        continue
                self.latest[kind] = msg
                if kind == "STATUSTEXT":
                    self.statustexts.append((now, msg.severity, msg.text))
                boot_ms = getattr(msg, "time_boot_ms", None)
                if kind == "ATTITUDE" and boot_ms is not None:
                    self._measure_speedup(now, boot_ms / 1000.0)
                for w in self._watches:
                    if kind in w.types:
                        w.queue.append(msg)
                self._cond.notify_all()

    def _assemble(self, msg) -> Text | None:
        """Join a chunked STATUSTEXT (id != 0); None until its last chunk (shorter than 50) arrives."""
        text, chunk_id = msg.text, getattr(msg, "id", 0)
        if not chunk_id:
            return Text(msg.severity, text)
        parts = self._chunks.setdefault(chunk_id, [])
        parts.append(text)
        if len(text) >= 50 and len(parts) < 8:
            return None
        del self._chunks[chunk_id]
        return Text(msg.severity, "".join(parts))

    def _measure_speedup(self, wall: float, vehicle_s: float) -> None:
        if self._clock and vehicle_s < self._clock[-1][1]:
            self._clock.clear()                       # the vehicle rebooted
        self._clock.append((wall, vehicle_s))
        (w0, v0), (w1, v1) = self._clock[0], self._clock[-1]
        if w1 - w0 > 0.2:
            self.speedup = (v1 - v0) / (w1 - w0)

    def heartbeat_period(self) -> float:
        """Wall seconds between our heartbeats: fixed, or 2 Hz of the vehicle's measured clock."""
        if self.heartbeat_hz is not None:
            return 1.0 / self.heartbeat_hz
        hz = 10.0 if self.speedup is None else 2.0 * self.speedup
        return 1.0 / min(max(hz, 1.0), MAX_HEARTBEAT_HZ)

    def _beat_loop(self) -> None:
        while not self._closed:
            self._send(lambda mav: mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0,
                                                      M.MAV_STATE_ACTIVE))
            with self._cond:
                self._cond.wait(self.heartbeat_period())

    def _send(self, fn) -> None:
        with self._send_lock:
            if self._conn is not None:
                try:
                    fn(self._conn.mav)
                except OSError:
                    pass          # udpin before the vehicle's first packet has no peer yet

    def _watch(self, *types: str) -> _Watch:
        return _Watch(self, types)

    def _timeout(self, timeout: float | None) -> float:
        t = self.timeout if timeout is None else float(timeout)
        if not (math.isfinite(t) and t > 0):
            raise BadInput(f"timeout must be > 0 s, got {timeout!r}")
        return t

    def wait_for(self, predicate, timeout: float | None = None, what: str = "condition"):
        """Wait until predicate(latest) is true (re-checked on every message); TimedOut otherwise."""
        timeout = self._timeout(timeout)
        with self._cond:
            if self._cond.wait_for(lambda: self._closed or predicate(self.latest), timeout) and not self._closed:
                return True
        raise TimedOut(f"timed out after {timeout:g} s waiting for {what}")

    # ----- state ------------------------------------------------------------------------------------
    @property
    def armed(self) -> bool:
        hb = self.latest.get("HEARTBEAT")
        return bool(hb and hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def mode(self) -> str:
        hb = self.latest.get("HEARTBEAT")
        return MODE_NAMES.get(hb.custom_mode, str(hb.custom_mode)) if hb else "UNKNOWN"

    def position(self) -> tuple[float, float, float]:
        """Estimated NED position [m] from LOCAL_POSITION_NED; TimedOut if the vehicle sends none."""
        self.wait_for(lambda s: "LOCAL_POSITION_NED" in s, what="LOCAL_POSITION_NED")
        p = self.latest["LOCAL_POSITION_NED"]
        return float(p.x), float(p.y), float(p.z)

    def status(self) -> dict:
        """The vehicle's headline state from its latest telemetry (SI units, angles in degrees)."""
        s = self.latest
        hb = s["HEARTBEAT"]
        out = {"sysid": self.target_system, "mode": self.mode, "armed": self.armed,
               "system_status": STATE_NAMES.get(hb.system_status, str(hb.system_status))}
        if (a := s.get("ATTITUDE")) is not None:
            out["time_boot_s"] = a.time_boot_ms / 1000.0
            out["attitude_deg"] = [round(math.degrees(v), 2) for v in (a.roll, a.pitch, a.yaw)]
        if (p := s.get("LOCAL_POSITION_NED")) is not None:
            out["position_ned"] = [round(v, 3) for v in (p.x, p.y, p.z)]
            out["velocity_ned"] = [round(v, 3) for v in (p.vx, p.vy, p.vz)]
            out["depth"] = round(p.z, 3)
        if (b := s.get("SYS_STATUS")) is not None:
            out["battery_v"] = round(b.voltage_battery / 1000.0, 2)
            out["battery_a"] = round(b.current_battery / 100.0, 2) if b.current_battery >= 0 else None
            out["battery_remaining"] = b.battery_remaining if b.battery_remaining >= 0 else None
        if (m := s.get("MISSION_CURRENT")) is not None:
            out["mission_seq"] = m.seq
            out["mission_state"] = getattr(m, "mission_state", 0)
        if self.speedup is not None:
            out["speedup"] = round(self.speedup, 2)
        if self.statustexts:
            out["last_text"] = self.statustexts[-1][2]
        return out

    # ----- commands ---------------------------------------------------------------------------------
    def command(self, command: int, *params: float, name: str = "", timeout: float | None = None) -> dict:
        """COMMAND_LONG with up to seven parameters; waits for its COMMAND_ACK (re-sent every 1 s).

        Returns {'command': name, 'result': 'ACCEPTED'}; Refused (with the STATUSTEXT reason) otherwise."""
        timeout = self._timeout(timeout)
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        name = name or (M.enums["MAV_CMD"][command].name[len("MAV_CMD_"):] if command in M.enums["MAV_CMD"]
                        else str(command))
        deadline = time.monotonic() + timeout
        with self._watch("COMMAND_ACK", "STATUSTEXT") as w:
            confirmation = 0
            while True:
                self._send(lambda mav: mav.command_long_send(self.target_system, self.target_component,
                                                             command, confirmation, *p))
                ack = w.get(lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
                            min(1.0, max(0.0, deadline - time.monotonic())))
                if ack is not None:
                    break
                if time.monotonic() >= deadline:
                    raise TimedOut(f"{name}: no COMMAND_ACK within {timeout:g} s")
                confirmation = min(confirmation + 1, 255)
            if ack.result in (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_IN_PROGRESS):
                return {"command": name, "result": _result_name(ack.result)}
            reasons = w.texts()
        raise Refused(f"{name} refused ({_result_name(ack.result)})" + (f": {'; '.join(reasons)}" if reasons else ""))

    def arm(self, force: bool = False, timeout: float | None = None) -> dict:
        """Arm (COMPONENT_ARM_DISARM 1), then wait for the heartbeat to show it."""
        r = self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1, ARM_FORCE if force else 0, name="arm", timeout=timeout)
        self.wait_for(lambda s: self.armed, timeout, "the heartbeat to show armed")
        return r

    def disarm(self, force: bool = False, timeout: float | None = None) -> dict:
        r = self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0, DISARM_FORCE if force else 0, name="disarm",
                         timeout=timeout)
        self.wait_for(lambda s: not self.armed, timeout, "the heartbeat to show disarmed")
        return r

    def set_mode(self, name: str | int, timeout: float | None = None) -> dict:
        """DO_SET_MODE with CUSTOM_MODE_ENABLED (what pymavlink's set_mode sends), then wait for the heartbeat."""
        number = mode_number(name)
        r = self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, number,
                         name=f"mode {MODE_NAMES[number]}", timeout=timeout)
        self.wait_for(lambda s: s["HEARTBEAT"].custom_mode == number, timeout, f"mode {MODE_NAMES[number]}")
        return dict(r, mode=MODE_NAMES[number])

    # ----- targets ------------------------------------------------------------------------------------
    def _confirm_target(self, send, matches, what: str, refusal: str, timeout: float | None) -> None:
        """Send a target (re-sent every 0.5 s) until POSITION_TARGET_LOCAL_NED shows it, or the vehicle
        says `refusal ...` in a STATUSTEXT (Refused), or timeout (TimedOut)."""
        timeout = self._timeout(timeout)
        deadline = time.monotonic() + timeout
        with self._watch("POSITION_TARGET_LOCAL_NED", "STATUSTEXT") as w:
            while time.monotonic() < deadline:
                self._send(send)
                got = w.get(lambda m: (m.get_type() == "STATUSTEXT" and m.text.startswith(refusal))
                            or (m.get_type() == "POSITION_TARGET_LOCAL_NED" and matches(m)),
                            min(0.5, max(0.0, deadline - time.monotonic())))
                if got is not None and got.get_type() == "STATUSTEXT":
                    raise Refused(f"{what} refused: {got.text.split(': ', 1)[-1]}")
                if got is not None:
                    return
        raise TimedOut(f"{what}: the vehicle did not confirm the target within {timeout:g} s")

    def goto(self, north: float, east: float, down: float, yaw: float | None = None,
             timeout: float | None = None) -> dict:
        """GUIDED position target [m NED from home], optional yaw [rad]; returns once the vehicle holds it
        as its target (use wait_position to wait for arrival)."""
        target = [float(north), float(east), float(down)]
        if not all(math.isfinite(v) for v in target) or (yaw is not None and not math.isfinite(yaw)):
            raise BadInput(f"goto needs finite numbers, got {north}, {east}, {down}, yaw {yaw}")
        mask = _POS_ONLY | _YAW_RATE_IGNORE | (_YAW_IGNORE if yaw is None else 0)

        def send(mav):
            mav.set_position_target_local_ned_send(0, self.target_system, self.target_component,
                                                   M.MAV_FRAME_LOCAL_NED, mask, *target, 0, 0, 0, 0, 0, 0,
                                                   0.0 if yaw is None else float(yaw), 0)

        def matches(m):
            return all(abs(a - b) < 1e-3 * max(1.0, abs(b)) for a, b in zip((m.x, m.y, m.z), target))
        self._confirm_target(send, matches, "goto", "position target refused", timeout)
        return {"command": "goto", "target_ned": target, "yaw": yaw}

    def set_depth(self, depth: float, timeout: float | None = None) -> dict:
        """Depth target [m, down]. In GUIDED: a position target at the current target's north, east (the
        current position if none). Otherwise ArduSub's depth-hold target: SET_POSITION_TARGET_GLOBAL_INT
        with only z (alt = -depth), as Blue Robotics documents for ALT_HOLD."""
        depth = float(depth)
        if not math.isfinite(depth):
            raise BadInput(f"depth must be a finite number, got {depth!r}")
        if self.mode == "GUIDED":
            t = self.latest.get("POSITION_TARGET_LOCAL_NED")
            north, east = (t.x, t.y) if t is not None and not t.type_mask & 0b11 else self.position()[:2]
            r = self.goto(north, east, depth, timeout=timeout)
            return dict(r, command="depth", depth=depth)
        mask = 0b0000_1101_1111_1011 | _YAW_IGNORE | _YAW_RATE_IGNORE    # everything but z ignored

        def send(mav):
            mav.set_position_target_global_int_send(0, self.target_system, self.target_component,
                                                    M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask, 0, 0, -depth,
                                                    0, 0, 0, 0, 0, 0, 0, 0)
        self._confirm_target(send, lambda m: abs(m.z - depth) < 1e-3 * max(1.0, depth), "depth",
                             "position target refused", timeout)
        return {"command": "depth", "depth": depth}

    def attitude(self, roll: float, pitch: float, yaw: float, thrust: float = 0.5, duration: float = 3.0,
                 timeout: float | None = None) -> dict:
        """GUIDED attitude target [rad], thrust in [0, 1] (0.5 holds depth), streamed for `duration`
        seconds of the vehicle's clock (ArduSub drops an attitude target after 1 s without a new one).
        Returns the attitude reached [rad]."""
        angles = [float(roll), float(pitch), float(yaw)]
        if not all(math.isfinite(v) for v in angles) or not 0.0 <= thrust <= 1.0:
            raise BadInput("attitude needs finite angles and thrust in [0, 1]")
        if not (math.isfinite(duration) and duration > 0):
            raise BadInput(f"duration must be > 0 s, got {duration!r}")
        cr, sr = math.cos(angles[0] / 2), math.sin(angles[0] / 2)
        cp, sp = math.cos(angles[1] / 2), math.sin(angles[1] / 2)
        cy, sy = math.cos(angles[2] / 2), math.sin(angles[2] / 2)
        q = [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,     # zyx Euler -> [w, x, y, z]
             cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]
        self.wait_for(lambda s: "ATTITUDE" in s, timeout, "ATTITUDE")
        t_end = self.latest["ATTITUDE"].time_boot_ms / 1000.0 + duration
        wall_limit = time.monotonic() + self._timeout(timeout) + duration * 2.0
        with self._watch("STATUSTEXT", "ATTITUDE") as w:
            while self.latest["ATTITUDE"].time_boot_ms / 1000.0 < t_end:
                if time.monotonic() > wall_limit:
                    raise TimedOut("attitude: the vehicle clock did not advance")
                self._send(lambda mav: mav.set_attitude_target_send(0, self.target_system, self.target_component,
                                                                    _ATT_RATES_IGNORE, q, 0, 0, 0, thrust))
                got = w.get(lambda m: m.get_type() == "STATUSTEXT" and m.text.startswith("attitude target refused"),
                            self._stream_period())
                if got is not None:
                    raise Refused(f"attitude refused: {got.text.split(': ', 1)[-1]}")
        a = self.latest["ATTITUDE"]
        return {"command": "attitude", "target": angles, "reached": [a.roll, a.pitch, a.yaw]}

    def _stream_period(self) -> float:
        """Wall seconds between streamed targets: 5 per second of the vehicle's clock, at most 50 Hz."""
        speedup = self.speedup or 1.0
        return 1.0 / min(max(5.0 * speedup, 5.0), MAX_HEARTBEAT_HZ)

    # ----- missions ----------------------------------------------------------------------------------------
    def _mission_refusal(self, w: _Watch, what: str, result: int) -> Refused:
        e = M.enums["MAV_MISSION_RESULT"].get(result)
        reasons = w.texts()
        return Refused(f"{what} refused ({e.name[len('MAV_MISSION_'):] if e else result})"
                       + (f": {'; '.join(reasons)}" if reasons else ""))

    def mission_upload(self, items: list[Waypoint], timeout: float | None = None) -> dict:
        """Upload items (item 0 is home) with the MISSION_ITEM_INT protocol; Refused with the vehicle's reason."""
        timeout = self._timeout(timeout)
        if not items:
            raise BadInput("a mission needs at least item 0 (home)")
        items = waypoints.renumbered(items)
        fields = [w.to_message_fields() for w in items]
        with self._watch("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "STATUSTEXT") as w:
            self._send(lambda mav: mav.mission_count_send(self.target_system, self.target_component, len(items),
                                                          M.MAV_MISSION_TYPE_MISSION))
            while True:
                msg = w.get(lambda m: m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"),
                            timeout)
                if msg is None:
                    raise TimedOut(f"mission upload: no answer from the vehicle within {timeout:g} s")
                if msg.get_type() == "MISSION_ACK":
                    if msg.type == M.MAV_MISSION_ACCEPTED:
                        return {"command": "mission upload", "items": len(items)}
                    raise self._mission_refusal(w, "mission upload", msg.type)
                if not 0 <= msg.seq < len(items):
                    raise Refused(f"mission upload: the vehicle asked for item {msg.seq} of {len(items)}")
                f = fields[msg.seq]
                self._send(lambda mav: mav.mission_item_int_send(
                    self.target_system, self.target_component, f["seq"], f["frame"], f["command"], f["current"],
                    f["autocontinue"], f["param1"], f["param2"], f["param3"], f["param4"], f["x"], f["y"], f["z"],
                    M.MAV_MISSION_TYPE_MISSION))

    def mission_download(self, timeout: float | None = None) -> list[Waypoint]:
        """The vehicle's stored mission (item 0 home first), each item asked for up to 3 times."""
        timeout = self._timeout(timeout)
        with self._watch("MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ACK") as w:
            count = None
            for _ in range(3):
                self._send(lambda mav: mav.mission_request_list_send(self.target_system, self.target_component,
                                                                     M.MAV_MISSION_TYPE_MISSION))
                msg = w.get(lambda m: m.get_type() == "MISSION_COUNT", timeout / 3)
                if msg is not None:
                    count = msg.count
                    break
            if count is None:
                raise TimedOut(f"mission download: no MISSION_COUNT within {timeout:g} s")
            items = []
            for seq in range(count):
                for _ in range(3):
                    self._send(lambda mav: mav.mission_request_int_send(self.target_system, self.target_component,
                                                                        seq, M.MAV_MISSION_TYPE_MISSION))
                    msg = w.get(lambda m: m.get_type() == "MISSION_ITEM_INT" and m.seq == seq, timeout / 3)
                    if msg is not None:
                        items.append(waypoints.from_message(msg))
                        break
                else:
                    raise TimedOut(f"mission download: item {seq} not received")
            self._send(lambda mav: mav.mission_ack_send(self.target_system, self.target_component,
                                                        M.MAV_MISSION_ACCEPTED, M.MAV_MISSION_TYPE_MISSION))
        return items

    def mission_clear(self, timeout: float | None = None) -> dict:
        timeout = self._timeout(timeout)
        with self._watch("MISSION_ACK", "STATUSTEXT") as w:
            self._send(lambda mav: mav.mission_clear_all_send(self.target_system, self.target_component,
                                                              M.MAV_MISSION_TYPE_MISSION))
            msg = w.get(lambda m: m.get_type() == "MISSION_ACK", timeout)
            if msg is None:
                raise TimedOut(f"mission clear: no MISSION_ACK within {timeout:g} s")
            if msg.type != M.MAV_MISSION_ACCEPTED:
                raise self._mission_refusal(w, "mission clear", msg.type)
        return {"command": "mission clear"}

    def mission_start(self, timeout: float | None = None) -> dict:
        """MISSION_START (armed only; the vehicle switches to AUTO from item 1)."""
        return self.command(M.MAV_CMD_MISSION_START, 0, 0, name="mission start", timeout=timeout)

    def home_item(self) -> Waypoint:
        """Item 0 for an upload: home from HOME_POSITION (GLOBAL frame, degrees, altitude m)."""
        self.wait_for(lambda s: "HOME_POSITION" in s, what="HOME_POSITION")
        h = self.latest["HOME_POSITION"]
        return Waypoint(0, M.MAV_FRAME_GLOBAL, M.MAV_CMD_NAV_WAYPOINT, x=h.latitude / 1e7, y=h.longitude / 1e7,
                        z=h.altitude / 1000.0)

    def helix(self, centre: tuple[float, float] | None = None, radius: float = PAPER_RADIUS_M,
              depth_per_turn: float = PAPER_DEPTH_PER_TURN_M, turns: float = 1.0,
              speed: float = HOLDABLE_SPEED_M_S, clockwise: bool = True, start: bool = True,
              timeout: float | None = None) -> dict:
        """Upload a helix mission (DO_CHANGE_SPEED, then NAV_LOITER_TURNS in LOCAL_NED) and start it.

        Defaults: the paper's eq. 16 geometry (100 m radius, 2 m of depth per radian, descending) at a path
        speed the vehicle can hold. centre (north, east) [m]: default one radius south of the vehicle, so it
        starts on the circle at the paper's t = 0 point (x = R, y = 0 from the centre). The vehicle must be
        armed to start (MISSION_START refuses otherwise)."""
        for label, v in (("radius", radius), ("turns", turns), ("speed", speed)):
            if not (math.isfinite(v) and v > 0):
                raise BadInput(f"helix {label} must be > 0, got {v!r}")
        if not math.isfinite(depth_per_turn):
            raise BadInput(f"helix depth per turn must be finite, got {depth_per_turn!r}")
        n, e, d = self.position()
        cn, ce = (n - radius, e) if centre is None else (float(centre[0]), float(centre[1]))
        end_depth = d + depth_per_turn * turns
        if end_depth < 0:
            raise BadInput(f"the helix would end {-end_depth:.2f} m above the surface")
        items = [self.home_item(),
                 Waypoint(1, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=speed, param3=-1),
                 Waypoint(2, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_LOITER_TURNS, param1=turns,
                          param3=radius if clockwise else -radius, x=cn, y=ce, z=end_depth)]
        self.mission_upload(items, timeout)
        length = turns * math.hypot(2 * math.pi * radius, depth_per_turn)
        out = {"command": "helix", "centre_ne": [cn, ce], "radius": radius, "depth_per_turn": depth_per_turn,
               "turns": turns, "speed": speed, "start_depth": d, "end_depth": end_depth,
               "path_length_m": length, "duration_s": length / speed}
        if start:
            self.mission_start(timeout)
        return out

    # ----- parameters ----------------------------------------------------------------------------------
    @staticmethod
    def _pname(msg) -> str:
        pid = msg.param_id
        return (pid.decode("ascii", "replace") if isinstance(pid, bytes) else str(pid)).split("\x00")[0]

    def param_get(self, name: str, timeout: float | None = None) -> float:
        """A parameter's value (PARAM_REQUEST_READ by name, asked up to 3 times); BadInput if unknown."""
        name = name.upper()
        timeout = self._timeout(timeout)
        with self._watch("PARAM_VALUE") as w:
            for _ in range(3):
                self._send(lambda mav: mav.param_request_read_send(self.target_system, self.target_component,
                                                                   name.encode("ascii"), -1))
                msg = w.get(lambda m: self._pname(m) == name, min(1.0, timeout / 3))
                if msg is not None:
                    self._param_types[name] = msg.param_type
                    return float(msg.param_value)
        raise BadInput(f"unknown parameter {name} (the vehicle did not answer)")

    def param_set(self, name: str, value: float, timeout: float | None = None) -> dict:
        """PARAM_SET, waiting for the PARAM_VALUE echo; Refused if the echo holds another value (with the
        vehicle's reason), BadInput for a name the vehicle does not answer (ArduPilot's way of saying unknown)."""
        name = name.upper()
        value = float(value)
        if not math.isfinite(value):
            raise BadInput(f"{name}: value must be finite, got {value!r}")
        timeout = self._timeout(timeout)
        if name not in self._param_types:
            self.param_get(name, timeout)
        ptype = self._param_types[name]
        with self._watch("PARAM_VALUE", "STATUSTEXT") as w:
            for _ in range(3):
                self._send(lambda mav: mav.param_set_send(self.target_system, self.target_component,
                                                          name.encode("ascii"), value, ptype))
                msg = w.get(lambda m: m.get_type() == "PARAM_VALUE" and self._pname(m) == name, min(1.0, timeout / 3))
                if msg is None:
                    continue
                if paramfile.same_value(msg.param_value, value):
                    return {"command": "param set", "name": name, "value": float(msg.param_value)}
                reasons = w.texts()
                raise Refused(f"param set {name} {value:g} refused (still {msg.param_value:g})"
                              + (f": {'; '.join(reasons)}" if reasons else ""))
        raise TimedOut(f"param set {name}: no PARAM_VALUE echo within {timeout:g} s")

    def param_fetch(self, timeout: float | None = None) -> dict[str, tuple[float, int]]:
        """Every parameter {name: (value, MAV_PARAM_TYPE)}: PARAM_REQUEST_LIST, then gaps asked by index."""
        timeout = self._timeout(timeout)
        deadline = time.monotonic() + timeout
        by_index: dict[int, tuple[str, float, int]] = {}
        count = None
        with self._watch("PARAM_VALUE") as w:
            self._send(lambda mav: mav.param_request_list_send(self.target_system, self.target_component))
            while count is None or len(by_index) < count:
                msg = w.get(lambda m: True, min(0.5, max(0.0, deadline - time.monotonic())))
                if msg is not None:
                    if msg.param_index < 0xFFFF and msg.param_count > 0:
                        count = msg.param_count
                        by_index[msg.param_index] = (self._pname(msg), float(msg.param_value), msg.param_type)
                    continue
                if time.monotonic() >= deadline:
                    have = len(by_index)
                    raise TimedOut(f"param list: {have} of {count or '?'} parameters within {timeout:g} s")
                for i in sorted(set(range(count or 0)) - set(by_index))[:32]:    # ask for what went missing
                    self._send(lambda mav, i=i: mav.param_request_read_send(self.target_system,
                                                                            self.target_component, b"", i))
        values = {n: (v, t) for n, v, t in by_index.values()}
        self._param_types.update({n: t for n, (_, t) in values.items()})
        return values

    def param_show(self, pattern: str = "*", timeout: float | None = None) -> dict[str, float]:
        """{name: value} of the parameters matching a shell pattern (case-insensitive)."""
        values = self.param_fetch(timeout)
        return {n: v for n, (v, _) in sorted(values.items()) if fnmatch.fnmatch(n, pattern.upper())}

    def param_save(self, path: str | Path, timeout: float | None = None) -> dict:
        """Write every parameter to a .parm/.param/.params file (format by extension)."""
        paramfile.file_format(path)
        values = self.param_fetch(timeout)
        paramfile.write(path, values, sysid=self.target_system or 1)
        return {"command": "param save", "file": str(path), "count": len(values)}

    def param_load(self, path: str | Path, timeout: float | None = None) -> dict:
        """Set every parameter of a file that differs from the vehicle's, then read them all back and
        verify. Refused listing every name that could not be set (unknown, refused, or not verified)."""
        entries = paramfile.read(path)
        current = {n: v for n, (v, _) in self.param_fetch(timeout).items()}
        failed, changed = [], []
        for e in entries:
            if e.name not in current:
                failed.append(f"{e.name}: unknown parameter")
                continue
            if paramfile.same_value(current[e.name], e.value):
                continue
            try:
                self.param_set(e.name, e.value, timeout)
                changed.append(e.name)
            except GcsError as err:
                failed.append(str(err))
        after = {n: v for n, (v, _) in self.param_fetch(timeout).items()}
        wrong = [e.name for e in entries if e.name in after and not paramfile.same_value(after[e.name], e.value)
                 and not any(f.startswith(("param set " + e.name + " ", e.name + ":")) for f in failed)]
        failed += [f"{n}: reads back {after[n]:g} after loading" for n in wrong]
        result = {"command": "param load", "file": str(path), "entries": len(entries), "changed": changed,
                  "failed": failed}
        if failed:
            raise Refused(f"param load {path}: {len(failed)} of {len(entries)} failed: " + "; ".join(failed))
        return result

    def param_diff(self, path: str | Path, timeout: float | None = None) -> dict:
        """Differences between a parameter file and the vehicle (see paramfile.diff)."""
        entries = paramfile.read(path)
        vehicle = {n: v for n, (v, _) in self.param_fetch(timeout).items()}
        return paramfile.diff({e.name: e.value for e in entries}, vehicle)

    # ----- waits for scripts -----------------------------------------------------------------------------
    def _wait_value(self, kind: str, value_of, done, timeout: float | None, what: str):
        timeout = self._timeout(timeout)
        try:
            self.wait_for(lambda s: kind in s and done(value_of(s[kind])), timeout, what)
        except TimedOut:
            last = self.latest.get(kind)
            raise TimedOut(f"timed out after {timeout:g} s waiting for {what}"
                           + (f" (last: {_fmt(value_of(last))})" if last is not None else "")) from None
        return value_of(self.latest[kind])

    def wait_depth(self, depth: float, tol: float = 0.1, timeout: float | None = None) -> dict:
        """Wait until the estimated depth (LOCAL_POSITION_NED z) is within tol [m] of depth."""
        z = self._wait_value("LOCAL_POSITION_NED", lambda m: m.z, lambda z: abs(z - depth) <= tol, timeout,
                             f"depth {depth:g} +- {tol:g} m")
        return {"wait": "depth", "depth": z}

    def wait_position(self, north: float, east: float, down: float, tol: float = 0.5,
                      timeout: float | None = None) -> dict:
        """Wait until the estimated position is within tol [m] (3-D distance) of (north, east, down)."""
        goal = (north, east, down)
        p = self._wait_value("LOCAL_POSITION_NED", lambda m: (m.x, m.y, m.z),
                             lambda p: math.dist(p, goal) <= tol, timeout,
                             f"position {north:g} {east:g} {down:g} +- {tol:g} m")
        return {"wait": "position", "position_ned": list(p)}

    def wait_mode(self, name: str, timeout: float | None = None) -> dict:
        number = mode_number(name)
        self._wait_value("HEARTBEAT", lambda m: MODE_NAMES.get(m.custom_mode, m.custom_mode),
                         lambda mode: mode == MODE_NAMES[number], timeout, f"mode {MODE_NAMES[number]}")
        return {"wait": "mode", "mode": MODE_NAMES[number]}

    def wait_armed(self, armed: bool = True, timeout: float | None = None) -> dict:
        self._wait_value("HEARTBEAT", lambda m: bool(m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED),
                         lambda a: a == armed, timeout, "armed" if armed else "disarmed")
        return {"wait": "armed" if armed else "disarmed"}

    def wait_ready(self, timeout: float | None = None) -> dict:
        """Wait until the vehicle has booted (HEARTBEAT system_status past BOOT: sensors and EKF aligned)."""
        self._wait_value("HEARTBEAT", lambda m: STATE_NAMES.get(m.system_status, str(m.system_status)),
                         lambda s: s not in ("UNINIT", "BOOT", "CALIBRATING"), timeout, "the vehicle to be ready")
        return {"wait": "ready", "system_status": STATE_NAMES.get(self.latest["HEARTBEAT"].system_status)}

    def wait_mission_complete(self, timeout: float | None = None) -> dict:
        """Wait until MISSION_CURRENT reports MISSION_STATE_COMPLETE (ArduPilot sends "Mission complete" then)."""
        self._wait_value("MISSION_CURRENT", lambda m: (m.seq, getattr(m, "mission_state", 0)),
                         lambda s: s[1] == M.MISSION_STATE_COMPLETE, timeout, "mission complete")
        return {"wait": "mission-complete"}


def _fmt(v) -> str:
    if isinstance(v, tuple):
        return ", ".join(_fmt(x) for x in v)
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def connect(url: str = DEFAULT_URL, **options) -> Vehicle:
    """Vehicle(url, **options).connect(): the API's one-liner."""
    return Vehicle(url, **options).connect()
