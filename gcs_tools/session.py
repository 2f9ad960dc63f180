"""`rov-gcs session`: one ground station that stays on the link, so separate `rov-gcs` runs do not leave the
vehicle without one.

Each `rov-gcs` run beats only while it runs. Between two runs of a script (or while a person types the next
command) nothing beats, and an armed vehicle's GCS failsafe acts once FS_GCS_TIMEOUT (5 s) passes: on a
loaded machine one run's start-up alone can take that long. ArduSub behaves the same; its users keep
QGroundControl or MAVProxy open, and tools talk through MAVProxy's `--out`. The session is that ground
station: it holds the link (default udpin:127.0.0.1:14550), beats for as long as it runs, relays every
frame between the link and the ground programs of this user (a loopback UDP port of its own, announced in
gcs_tools/client/sessions.py), and every `rov-gcs` run or `gcs_tools.client.Vehicle` on that link goes
through it by itself. Stop it with Ctrl-C, SIGTERM or `rov-gcs session --stop`; the GCS failsafe then
counts again, as when QGroundControl is closed.
"""
from __future__ import annotations

import os
import signal
import socket
import sys
import threading
import time

from gcs_tools.client import Connection, NoVehicle, sessions

CLIENT_TTL_S = 30.0          # a ground program silent this long [s, wall] gets no more frames (they beat, or
                             # send an empty datagram every 5 s: Connection._session_keepalive)


class Session:
    """Holds `url` (a pymavlink URL) and serves it on 127.0.0.1:<free port>. run() until `stop` is set."""

    def __init__(self, url: str, heartbeat_hz: float | None = None, signing_key=None, say=None):
        self.url = url
        self.say = say or (lambda text: print(text, file=sys.stderr, flush=True))
        self.link = Connection(url, heartbeat_hz=heartbeat_hz, signing_key=signing_key, use_session=False,
                               tap=self._to_clients)
        self.server = None
        self.clients: dict[tuple, float] = {}           # address -> wall time last heard
        self.heartbeats: dict[tuple, bytes] = {}        # (sysid, compid) -> its latest HEARTBEAT frame
        self._lock = threading.Lock()

    def _to_clients(self, msg) -> None:
        """Every frame from the link to every ground program heard within CLIENT_TTL_S (reader thread)."""
        frame = msg.get_msgbuf()
        now = time.monotonic()
        with self._lock:
            if msg.get_type() == "HEARTBEAT":
                self.heartbeats[(msg.get_srcSystem(), msg.get_srcComponent())] = bytes(frame)
            targets = [a for a, t in self.clients.items() if now - t < CLIENT_TTL_S]
        for address in targets:
            try:
                self.server.sendto(frame, address)
            except OSError:
                pass

    def run(self, stop: threading.Event) -> dict:
        existing = sessions.find(self.url)
        if existing is not None:
            raise NoVehicle(f"a rov-gcs session (pid {existing['pid']}) already holds {self.url}")
        self.server = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.server.bind(("127.0.0.1", 0))
        self.server.settimeout(0.2)
        try:
            self.link.open_link()                   # PortInUse if another program holds the port
        except BaseException:
            self.server.close()
            raise
        serve = f"udpout:127.0.0.1:{self.server.getsockname()[1]}"
        sessions.announce(self.url, serve)
        self.say(f"rov-gcs session: holding {self.url} and beating (pid {os.getpid()}); rov-gcs runs on it go "
                 f"through this session; Ctrl-C or `rov-gcs session --stop` ends it")
        relayed, told = 0, set()
        try:
            while not stop.is_set():
                for ident in sorted(set(self.link.heard) - told):
                    told.add(ident)
                    self.say(f"rov-gcs session: vehicle sysid {ident[0]} component {ident[1]} heard")
                if self.link.two_senders and "two" not in told:
                    told.add("two")
                    self.say(f"rov-gcs session: {self.link.two_senders}")
                try:
                    data, address = self.server.recvfrom(65535)
                except (socket.timeout, BlockingIOError, ConnectionRefusedError):
                    continue
                with self._lock:
                    new = address not in self.clients
                    self.clients[address] = time.monotonic()
                    known = list(self.heartbeats.values()) if new else []
                for frame in known:             # a new program learns the vehicles at once, not in a second
                    self.server.sendto(frame, address)
                if data:                            # empty: a listener that does not beat saying it is there
                    self.link.forward(data)
                    relayed += 1
        finally:
            sessions.withdraw(self.url)
            self.link.close()
            self.server.close()
        return {"command": "session", "url": self.url, "frames_relayed": relayed,
                "vehicles": [list(k) for k in sorted(self.link.heard)]}


def serve(url: str, heartbeat_hz=None, signing_key=None) -> dict:
    """Run a session on `url` until SIGINT or SIGTERM."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    return Session(url, heartbeat_hz, signing_key).run(stop)


def stop_session(url: str, wait_s: float = 10.0) -> dict:
    """SIGTERM the session holding `url` and wait until it has withdrawn (at most wait_s wall seconds)."""
    found = sessions.find(url)
    if found is None:
        return {"command": "session --stop", "url": url, "stopped": None, "note": "no rov-gcs session holds it"}
    os.kill(found["pid"], signal.SIGTERM)
    deadline = time.monotonic() + wait_s
    while sessions.find(url) is not None and time.monotonic() < deadline:
        time.sleep(0.1)
    if sessions.find(url) is not None:
        raise NoVehicle(f"the rov-gcs session (pid {found['pid']}) on {url} did not stop within {wait_s:g} s")
    return {"command": "session --stop", "url": url, "stopped": found["pid"]}
