"""The link to one vehicle: the reader and heartbeat threads, the latest message of each type, waits, and
the COMMAND_LONG/COMMAND_ACK exchange every part of the client sends through.

`Connection` is the base of `Vehicle` (vehicle.py); the parameter, mission and target protocols
(params.py, missions.py, targets.py) talk through it with `_send`, `_watch` and `_timeout`.
"""
from __future__ import annotations

import errno
import math
import socket
import struct
import sys
import threading
import time
from collections import deque
from pathlib import Path

from pymavlink import mavutil

from gcs_tools.client import sessions
from gcs_tools.client.errors import BadInput, NoVehicle, PortInUse, Refused, TimedOut
from gcs_tools.client.senders import SenderCheck

M = mavutil.mavlink
DEFAULT_URL = "udpin:127.0.0.1:14550"
GCS_SYSID, GCS_COMPID = 255, M.MAV_COMP_ID_MISSIONPLANNER
MAX_HEARTBEAT_HZ = 50.0
SETTLE_DATAGRAMS, SETTLE_S = 10, 0.5    # what connect() hears after the first heartbeat before it returns
RESEND_S = 1.0        # an unanswered idempotent command is sent again after this [s, wall]
RECEIVE_BUFFER_BYTES = 4 << 20     # a UDP link's socket receive buffer [bytes]: seconds of a fast vehicle's stream
# Linux's SO_RCVBUFFORCE (asm-generic/socket.h), which Python's socket module does not name
SO_RCVBUFFORCE = getattr(socket, "SO_RCVBUFFORCE", 33 if sys.platform.startswith("linux") else None)


NET_SCHEMES = ("udpin", "udpout", "udp", "udpbcast", "tcp", "tcpin")
OTHER_SCHEMES = ("mcast", "ws", "wss", "wsserver")     # pymavlink's other prefixes, passed on as they are


def check_url(url: str) -> None:
    """BadInput unless `url` is one of pymavlink's link forms with a usable address: SCHEME:HOST:PORT for
    udpin, udpout, udp, udpbcast, tcp and tcpin (PORT 1..65535, or 0 to listen on a free one), its other prefixes, or a device or log path
    (no scheme). pymavlink itself would answer `foo:bar` with "invalid literal for int()"."""
    scheme, colon, rest = url.partition(":")
    if not colon or url.startswith(("/", ".")) or scheme in OTHER_SCHEMES:
        return
    forms = "udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or tcpin:HOST:PORT"
    if scheme not in NET_SCHEMES:
        raise BadInput(f"cannot use link {url!r}: unknown kind {scheme!r}; expected {forms}")
    host, _, port = rest.rpartition(":")
    lowest = 0 if scheme in ("udpin", "tcpin") else 1      # a listener may take a free port (0)
    if not (host and port.isdigit() and lowest <= int(port) <= 65535):
        raise BadInput(f"cannot use link {url!r}: expected {scheme}:HOST:PORT with PORT a number {lowest}..65535")


def check_port_free(url: str) -> None:
    """PortInUse if `url` is udpin:HOST:PORT and something already listens there.

    pymavlink binds udpin with SO_REUSEADDR, so a second pymavlink process binds the same port without an
    error and the kernel then delivers each datagram to only one of them (the ATTITUDE gaps seen with
    `rov-gcs record --tlog` beside `rov-gcs goto`). A bind without SO_REUSEADDR fails if anyone holds the
    port, so it tells us first."""
    scheme, _, rest = url.partition(":")
    if scheme != "udpin":
        return
    host, _, port = rest.rpartition(":")
    try:
        address = (host or "0.0.0.0", int(port))
    except ValueError:
        return                                  # pymavlink reports the bad URL
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.bind(address)
    except OSError as e:
        if e.errno == errno.EADDRINUSE:
            raise PortInUse(f"{url} is already in use by another program (a second rov-gcs, MAVProxy or QGC?): "
                            f"two listeners on one UDP port each get part of the vehicle's stream; give the "
                            f"vehicle a second link (rov-vehicle --mavlink udpout:{address[0]}:{address[1] + 1}) "
                            f"and connect there, or keep one `rov-gcs session` on it, which the others go "
                            f"through") from None
    finally:
        probe.close()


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


class SnapshotSet(set):
    """pymavlink's set of a udpin link's peers (mavudp.clients): its write() iterates the set, in our heartbeat
    thread, while its recv() adds each new sender's address, in our reader thread; iterating the live set then
    raised "Set changed size during iteration" and killed the heartbeat thread (seen with two vehicles on one
    port). Each iteration here walks a copy, taken in one step under the interpreter lock."""

    def __iter__(self):
        return iter(list(set.__iter__(self)))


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

    def __init__(self, owner: "Connection", types: tuple[str, ...]):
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


class Connection:
    """A connection to one vehicle. Open with connect() or `with`; every wait has a timeout [s, wall].

    url: pymavlink connection string (udpin:HOST:PORT, udpout:..., tcp:..., a serial device).
    heartbeat_hz: our HEARTBEAT rate in wall Hz, or None for "auto" (2 Hz of the vehicle's clock).
    signing_key: path of a MAVLink 2 signing key file, or None. sysid: the vehicle to talk to (None: the
    first autopilot heard), target_component: its component (None: the first autopilot component of that
    system heard). tlog: a path to record every received message as a .tlog, or None. beat: send our
    HEARTBEAT (False: a passive listener, which the vehicle does not count as a ground station).
    `heard` holds every autopilot (sysid, compid) whose HEARTBEAT arrived; `others()` those we do not talk to.
    use_session: if a `rov-gcs session` holds `url`, connect through it (sessions.py). tap: a callable given
    every frame received, before any filtering (the session forwards them). `two_senders` is the one-line
    finding of senders.py once two vehicles send under one identity; from then on commands raise NoVehicle.
    """

    def __init__(self, url: str = DEFAULT_URL, timeout: float = 10.0, heartbeat_hz: float | None = None,
                 signing_key: str | Path | None = None, sysid: int | None = None, tlog: str | Path | None = None,
                 target_component: int | None = None, beat: bool = True, use_session: bool = True, tap=None):

        if not (math.isfinite(timeout) and timeout > 0):
            raise BadInput(f"timeout must be > 0 s, got {timeout!r}")
        if heartbeat_hz is not None and not (math.isfinite(heartbeat_hz) and 0 < heartbeat_hz <= MAX_HEARTBEAT_HZ):
            raise BadInput(f"heartbeat rate must be in (0, {MAX_HEARTBEAT_HZ:g}] Hz, got {heartbeat_hz!r}")
        self.url, self.timeout, self.heartbeat_hz = url, float(timeout), heartbeat_hz
        for label, ident in (("sysid", sysid), ("target component", target_component)):
            if ident is not None and not (isinstance(ident, int) and 1 <= ident <= 255):
                raise BadInput(f"{label} must be a whole number in 1..255, got {ident!r}")
        self.key = load_signing_key(signing_key) if signing_key is not None else None
        self.wanted = (sysid, target_component)            # None: any
        self.target_system, self.target_component = sysid, target_component
        self._chosen = False
        self.heard: dict[tuple[int, int], float] = {}     # autopilot (sysid, compid) -> wall time first heard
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
        self._tlog = None
        self.tlog_messages = 0
        self.beat = beat
        self._chunks: dict[int, list[str]] = {}
        self.use_session, self.session, self.tap = use_session, None, tap
        self.label = url                     # the link as messages name it
        self._senders = SenderCheck(url)
        self.two_senders: str | None = None
        self._stopping = threading.Event()   # set by close(): ends the heartbeat and keep-alive threads' waits
        self._source = None                  # the source address of the latest datagram (udpin)
        self._datagrams = 0                  # datagrams read (udpin), or frames (other links)

    def open_link(self) -> None:
        """Open the link (through a `rov-gcs session` that holds it, if any) and start the reader and
        heartbeat threads, without waiting for the vehicle."""
        check_url(self.url)
        link = self.url
        self.session = sessions.find(self.url) if self.use_session else None
        if self.session is not None:
            link = self.session["serve"]
            self.label = f"{self.url} (through the rov-gcs session, pid {self.session['pid']})"
        else:
            check_port_free(self.url)
        try:
            self._conn = mavutil.mavlink_connection(link, source_system=GCS_SYSID,
                                                    source_component=GCS_COMPID, dialect="ardupilotmega")
        except Exception as e:  # pymavlink raises many kinds for a bad URL or a busy port
            raise NoVehicle(f"cannot open {self.label}: {e}") from None
        port = getattr(self._conn, "port", None)
        if isinstance(port, socket.socket) and port.type == socket.SOCK_DGRAM:
            # A vehicle at --speedup max sends ~2000 datagrams/s; Linux's default receive buffer (212992 bytes,
            # a few hundred small datagrams) overflows whenever this process waits 0.15 s for a core, and what
            # overflows is lost (the 24 h soak lost 163, one of them an ACK). SO_RCVBUFFORCE (root) passes the
            # kernel's cap (net.core.rmem_max); SO_RCVBUF is held to it.
            try:
                if SO_RCVBUFFORCE is None:
                    raise PermissionError
                port.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, RECEIVE_BUFFER_BYTES)
            except OSError:
                port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
        self._note_sources()
        if self.key is not None:
            self._conn.setup_signing(self.key, sign_outgoing=True)
        if self.tlog_path is not None:
            try:
                self._tlog = open(self.tlog_path, "wb")
            except OSError as e:
                self.close()
                raise BadInput(f"cannot write {self.tlog_path}: {e.strerror or e}") from None
        loops = [(self._read_loop, "mavlink reader")] + ([(self._beat_loop, "gcs heartbeat")] if self.beat else [])
        if self.session is not None and not self.beat:
            loops.append((self._session_keepalive, "session keep-alive"))
        for target, name in loops:
            t = threading.Thread(target=target, name=name, daemon=True)
            t.start()
            self._threads.append(t)

    def _note_sources(self) -> None:
        """On a udpin link, keep the source address of each datagram (pymavlink notes each sender's last
        time in clients_last_alive, the latest is the datagram just read) for the two-sender check."""
        conn = self._conn
        alive = getattr(conn, "clients_last_alive", None)
        if not getattr(conn, "udp_server", False) or alive is None:
            return
        conn.clients = SnapshotSet(conn.clients)          # written from two threads (SnapshotSet)
        recv = conn.recv

        def recv_noting_source(n=None):
            data = recv(n)
            if data and alive:
                self._source = max(alive, key=alive.get)
                self._datagrams += 1
                if self._chosen and self.two_senders is None:
                    self._found(self._senders.datagram(bytes(data), self._source, time.monotonic(),
                                                       (self.target_system, self.target_component),
                                                       {s for s, _ in self.heard}))
            return data
        conn.recv = recv_noting_source

    def _found(self, finding: str | None) -> None:
        if finding:
            with self._cond:
                self.two_senders = finding
                self._cond.notify_all()

    def connect(self):
        """Open the link, start beating, and wait for the vehicle's HEARTBEAT (NoVehicle after timeout)."""
        self.open_link()
        with self._cond:
            ok = self._cond.wait_for(lambda: "HEARTBEAT" in self.latest or self._closed, self.timeout)
        if not ok or self._closed:
            self.close()
            sysid, compid = self.wanted
            wanted = ("" if sysid is None else f" from sysid {sysid}") + (
                "" if compid is None else f" component {compid}")
            others = f" (heard only {_idents(self.heard)}: --sysid chooses)" if self.heard else ""
            raise NoVehicle(f"no vehicle heartbeat{wanted} on {self.label} within {self.timeout:g} s{others}")
        # Before the first command: a few datagrams more, so that two vehicles under one identity (senders.py)
        # are found before a command reaches either (at most SETTLE_S; a vehicle sends tens a second).
        with self._cond:
            first = self._datagrams
            self._cond.wait_for(lambda: self.two_senders or self._closed or self._datagrams - first >= SETTLE_DATAGRAMS,
                                SETTLE_S)
        return self

    def others(self) -> list[tuple[int, int]]:
        """Autopilots heard on the link other than the one we talk to: [(sysid, compid)], sorted."""
        with self._cond:
            return sorted(k for k in self.heard if k != (self.target_system, self.target_component))


    def close(self) -> None:
        """Stop both threads and close the link (and the tlog)."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._stopping.set()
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

    def __enter__(self):
        return self.connect()

    def __exit__(self, *exc) -> None:
        self.close()

    def _from_vehicle(self, msg) -> bool:
        """True for a message of the vehicle we talk to; the first autopilot HEARTBEAT that fits --sysid
        (and --target-component) chooses it."""
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.get_type() == "HEARTBEAT" and msg.type != M.MAV_TYPE_GCS and msg.autopilot != M.MAV_AUTOPILOT_INVALID:
            self.heard.setdefault(src, time.time())
            if not self._chosen and all(w in (None, got) for w, got in zip(self.wanted, src)):
                self.target_system, self.target_component = src
                self._chosen = True
        return self._chosen and src == (self.target_system, self.target_component)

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
            if self.tap is not None:
                self.tap(msg)
            if self._source is None:
                self._datagrams += 1
            if self.two_senders is None and self._chosen and (msg.get_srcSystem(), msg.get_srcComponent()) == (
                    self.target_system, self.target_component):            # only the vehicle we talk to
                self._found(self._senders.frame(msg, now, {s for s, _ in self.heard}))
            if self._tlog is not None:
                write_tlog_frame(self._tlog, msg)
                self.tlog_messages += 1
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
        # The wait is on _stopping, not on _cond: the reader notifies _cond for every message it takes in, so
        # a beat per wake-up was a HEARTBEAT per message received (1,400 a second from a vehicle at
        # --speedup max, which its receive budget then throttled, commands and all).
        while not self._stopping.is_set():
            self._send(lambda mav: mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0,
                                                      M.MAV_STATE_ACTIVE), check=False)
            self._stopping.wait(self.heartbeat_period())

    def _session_keepalive(self) -> None:
        """A listener that does not beat still tells the session it is there (an empty datagram every 5 s,
        which the session does not relay), or the session would stop sending it frames."""
        while not self._stopping.is_set():
            self.forward(b"")
            self._stopping.wait(5.0)

    def forward(self, data: bytes) -> None:
        """Send frames as they are (another program's, which the session relays) on the link."""
        with self._send_lock:
            if self._conn is not None:
                self._conn.write(data)

    def _send(self, fn, check: bool = True) -> None:
        """Send through pymavlink's encoder; with `check`, NoVehicle once two vehicles send under one identity
        (a command would reach either)."""
        if check and self.two_senders is not None:
            raise NoVehicle(self.two_senders)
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

    def command(self, command: int, *params: float, name: str = "", timeout: float | None = None,
                retry: bool = True, effect: tuple | None = None) -> dict:
        """COMMAND_LONG with up to seven parameters; waits for its COMMAND_ACK.

        retry: the command is idempotent (arming, a mode, a stream rate: twice is the same as once), so it is
        sent again every RESEND_S until acknowledged, with `confirmation` counting the retransmissions as
        MAVLink's command protocol asks (https://mavlink.io/en/services/command.html). retry=False (a
        reboot, a mission start: a second one would act again) sends it once and waits the timeout.
        effect: (message type, match, what) for a command sent once: a message of that type arriving after the
        send for which match(msg) is true shows the command was carried out (a mission start: MISSION_CURRENT
        ACTIVE). If it arrives and the ACK does not within RESEND_S more, the ACK was lost (a ground station
        that cannot keep up with a fast vehicle drops datagrams), and the command counts as accepted, saying so.
        Returns {'command': name, 'result': 'ACCEPTED', 'tries': n} (and 'ack': 'lost; <what> seen' then);
        Refused (with the STATUSTEXT reason) otherwise; TimedOut saying how many were sent."""
        timeout = self._timeout(timeout)
        p = [float(v) for v in params] + [0.0] * (7 - len(params))
        name = name or (M.enums["MAV_CMD"][command].name[len("MAV_CMD_"):] if command in M.enums["MAV_CMD"]
                        else str(command))
        deadline = time.monotonic() + timeout
        effect_type, shows_effect, effect_what = effect if effect is not None and not retry else (None, None, "")

        def is_ack(m) -> bool:
            return m.get_type() == "COMMAND_ACK" and m.command == command

        def answers(m) -> bool:
            return is_ack(m) or (m.get_type() == effect_type and shows_effect(m))
        with self._watch("COMMAND_ACK", "STATUSTEXT", *([effect_type] if effect_type else [])) as w:
            tries = 0
            while True:
                confirmation = min(tries, 255)
                self._send(lambda mav: mav.command_long_send(self.target_system, self.target_component,
                                                             command, confirmation, *p))
                tries += 1
                wait = RESEND_S if retry else timeout
                ack = w.get(answers, min(wait, max(0.0, deadline - time.monotonic())))
                if ack is not None and not is_ack(ack):
                    ack = w.get(is_ack, RESEND_S)
                    if ack is None:
                        return {"command": name, "result": "ACCEPTED", "tries": tries,
                                "ack": f"lost; {effect_what} seen"}
                if ack is not None:
                    break
                if time.monotonic() >= deadline:
                    sent = (f"sent {tries} times" if retry else
                            "sent once: not resent, as a second one would act again; check the vehicle's state")
                    raise TimedOut(f"{name}: no COMMAND_ACK within {timeout:g} s ({sent})")
            if ack.result in (M.MAV_RESULT_ACCEPTED, M.MAV_RESULT_IN_PROGRESS):
                return {"command": name, "result": _result_name(ack.result), "tries": tries}
            reasons = w.texts()
        raise Refused(f"{name} refused ({_result_name(ack.result)})" + (f": {'; '.join(reasons)}" if reasons else ""))


def _idents(heard) -> str:
    return ", ".join(f"sysid {s} component {c}" for s, c in sorted(heard))
