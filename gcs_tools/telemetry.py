"""Ground-side decoder of the vehicle's Zenoh telemetry, written from docs/telemetry.md alone.

It deliberately does not import `autopilot`: it is the proof that the document is enough to decode the
stream (tests compare its table with the vehicle's). `decode(key, payload)` turns one zenoh sample into
`Message(topic, time_s, seq, fields)`; `subscribe(sysid, endpoint, callback)` opens a session connected
to the vehicle and calls back with each decoded message. Units and frames are those of the document:
SI, radians, NED, body FRD, simulated seconds.
"""
from __future__ import annotations

import atexit
import json
import logging
import math
import struct
import threading
import time
import weakref
from typing import Callable, NamedTuple, Sequence

import numpy as np
import zenoh

log = logging.getLogger(__name__)

VERSION = 1
MAGIC = b"ROVT"
HEADER = struct.Struct("<4sBBHdII")  # magic, version, flags, schema id, time, sequence, n_values
_QUEUE = 10_000  # frames buffered between zenoh and the callback
DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"   # where a vehicle listens by default (docs/telemetry.md)
FALLBACK_S = 3.0  # wall s of status without a bundle before a bundle subscription subscribes to every key
_JOIN_S = 30.0  # wall s close() lets the callback work through the frames already queued, then drops the rest

# The topic tables of docs/telemetry.md: key suffix -> (schema id, fields). A field is "name" (one float),
# "name*k" (k floats), "name*N" (N = number of thrusters), "name:int" or "name:bool" (one value, so typed).
_TABLES = {
    "truth": (1, "eta*6 nu*6 nu_dot*6 current_ned*3"),
    "sensors/imu": (2, "gyro*3 accel*3 dt"),
    "sensors/mag": (3, "field*3"),
    "sensors/pressure": (4, "pressure_pa temperature_c"),
    "sensors/dvl": (5, "velocity*3 altitude_m valid:bool"),
    "sensors/position": (6, "position_ned*3 std_m"),
    "sensors/battery": (7, "voltage_v current_a consumed_ah"),
    "sensors/leak": (8, "leak:bool"),
    "estimate": (9, "eta*6 nu*6 gyro_bias*3 accel_bias*3 position_std*3 velocity_std*3 attitude_std*3 "
                    "test_ratios*4 flags:int"),
    "innovations": (20, "velocity*3 position*2 height mag"),
    **{f"control/{dof}": (10 + i, "setpoint measurement error p i d ff output")
       for i, dof in enumerate(("x", "y", "z", "roll", "pitch", "yaw"))},
    "control/tau": (16, "tau_command*6 tau_delivered*6"),
    "thrusters": (17, "u*N thrust_n*N current_a*N"),
    "status": (18, "mode:int armed:bool system_status:int failsafe:int battery_voltage_v battery_current_a "
                   "battery_remaining"),
    "events": (19, "severity:int"),  # then the UTF-8 text
}
TEXT_TOPICS = frozenset({"events"})


def _parse(spec: str) -> tuple[tuple[str, str], ...]:
    """'eta*6 valid:bool' -> (('eta', '6'), ('valid', 'bool')): size or type per field."""
    out = []
    for item in spec.split():
        name, _, size = item.partition("*")
        name, _, kind = name.partition(":")
        out.append((name, size or kind or "float"))
    return tuple(out)


SCHEMAS: dict[str, tuple[int, tuple[tuple[str, str], ...]]] = {k: (sid, _parse(s)) for k, (sid, s) in _TABLES.items()}


class TelemetryDecodeError(ValueError):
    """A payload that is not a version-1 telemetry frame of the topic its key names."""


class Message(NamedTuple):
    """One decoded frame: topic (key suffix, e.g. 'sensors/imu'), time_s [s], seq, fields by name."""
    topic: str
    time_s: float
    seq: int
    fields: dict


def parse_key(key: str) -> tuple[int, str]:
    """'rov/1/control/z' -> (1, 'control/z'); TelemetryDecodeError for keys outside the scheme."""
    parts = str(key).split("/", 2)
    if len(parts) != 3 or parts[0] != "rov" or not parts[1].isdigit() or parts[2] not in SCHEMAS:
        raise TelemetryDecodeError(f"not a telemetry key: {key!r} (expected rov/<sysid>/<topic>)")
    return int(parts[1]), parts[2]


def _name(fields: dict, values: np.ndarray, layout, n_var: int) -> None:
    i = 0
    for name, how in layout:
        if how.isdigit() or how == "N":
            size = n_var if how == "N" else int(how)
            fields[name] = values[i:i + size]
            i += size
        else:
            v = float(values[i])
            fields[name] = bool(v) if how == "bool" else int(v) if how == "int" and math.isfinite(v) else v
            i += 1


def decode(key: str, payload: bytes) -> Message:
    """Decode one sample of key (e.g. 'rov/1/estimate'); vectors are read-only float64 arrays.

    Raises TelemetryDecodeError naming the problem (other version, wrong schema, short payload).
    """
    _, topic = parse_key(key)
    payload = bytes(payload)
    if len(payload) < HEADER.size:
        raise TelemetryDecodeError(f"{key}: {len(payload)} bytes, shorter than the {HEADER.size}-byte header")
    magic, version, flags, schema_id, time_s, seq, n = HEADER.unpack_from(payload)
    if magic != MAGIC:
        raise TelemetryDecodeError(f"{key}: bad magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise TelemetryDecodeError(f"{key}: telemetry version {version}, this decoder reads version {VERSION}")
    expected_id, layout = SCHEMAS[topic]
    if schema_id != expected_id:
        raise TelemetryDecodeError(f"{key}: schema id {schema_id}, the topic's is {expected_id}")
    end = HEADER.size + 8 * n
    has_text = bool(flags & 1)
    if len(payload) < end or (not has_text and len(payload) != end) or has_text != (topic in TEXT_TOPICS):
        raise TelemetryDecodeError(f"{key}: {len(payload)} bytes (flags {flags}) do not hold {n} values")
    fixed = sum(int(h) if h.isdigit() else 1 for _, h in layout if h != "N")
    n_var_fields = sum(h == "N" for _, h in layout)
    extra = n - fixed
    if extra < 0 or (extra if not n_var_fields else extra % n_var_fields):
        raise TelemetryDecodeError(f"{key}: {n} values do not fit the topic's table")
    fields: dict = {}
    _name(fields, np.frombuffer(payload, "<f8", n, HEADER.size), layout, extra // n_var_fields if n_var_fields else 0)
    if has_text:
        try:
            fields["text"] = payload[end:].decode("utf-8")
        except UnicodeDecodeError as e:
            raise TelemetryDecodeError(f"{key}: text is not UTF-8: {e}") from None
    return Message(topic, time_s, seq, fields)


BUNDLE_MAGIC = b"ROVB"
BUNDLE_VERSION = 1
BUNDLE_HEADER = struct.Struct("<4sB3xI")     # magic, version, 3 bytes 0, frame count
BY_SCHEMA_ID = {sid: topic for topic, (sid, _) in SCHEMAS.items()}


def bundle_key(sysid: int) -> str:
    """'rov-bundle/1': the key of vehicle 1's bundles (outside rov/1/**)."""
    return f"rov-bundle/{sysid}"


def split_bundle(payload: bytes) -> list[bytes]:
    """The frames of a bundle (docs/telemetry.md): each a complete frame to decode(); TelemetryDecodeError when
    the payload is not a version-1 bundle."""
    data = bytes(payload)
    if len(data) < BUNDLE_HEADER.size:
        raise TelemetryDecodeError(f"bundle of {len(data)} bytes, shorter than its {BUNDLE_HEADER.size}-byte header")
    magic, version, count = BUNDLE_HEADER.unpack_from(data)
    if magic != BUNDLE_MAGIC:
        raise TelemetryDecodeError(f"bad bundle magic {magic!r}, expected {BUNDLE_MAGIC!r}")
    if version != BUNDLE_VERSION:
        raise TelemetryDecodeError(f"bundle version {version}, this decoder reads version {BUNDLE_VERSION}")
    frames, at = [], BUNDLE_HEADER.size
    for _ in range(count):
        n = struct.unpack_from("<I", data, at)[0] if at + 4 <= len(data) else -1
        if n < 0 or at + 4 + n > len(data):
            raise TelemetryDecodeError(f"bundle truncated after {len(frames)} of {count} frames")
        frames.append(data[at + 4:at + 4 + n])
        at += 4 + n
    if at != len(data):
        raise TelemetryDecodeError(f"bundle of {count} frames has {len(data) - at} bytes left over")
    return frames


class Subscription:
    """A zenoh session subscribed to one vehicle's telemetry; close() it (or use `with`).

    Decoded messages go to callback(message); frames that fail to decode go to on_error(key, error)
    (default: a log warning) and are counted in `errors`. Both run on the subscription's own thread.
    """

    def __init__(self, sysid: int, endpoint: str | Sequence[str], callback: Callable[[Message], None],
                 topics: str = "**", mode: str = "client", on_error: Callable[[str, Exception], None] | None = None,
                 bundle: bool = False):
        if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
            raise ValueError(f"sysid must be an integer 1..255, got {sysid!r}")
        if mode not in ("client", "peer"):
            raise ValueError(f"mode must be 'client' or 'peer', got {mode!r}")
        endpoints = [endpoint] if isinstance(endpoint, str) else list(endpoint)
        if not endpoints or not all(isinstance(e, str) and "/" in e for e in endpoints):
            raise ValueError(f"endpoints must be zenoh endpoints like 'tcp/127.0.0.1:7447', got {endpoint!r}")
        if len(endpoints) > 1:
            mode = "peer"        # a zenoh client connects to one of its endpoints only; a peer to all of them
        config = zenoh.Config()
        config.insert_json5("mode", json.dumps(mode))
        config.insert_json5("scouting/multicast/enabled", "false")
        config.insert_json5("connect/endpoints", json.dumps(endpoints))
        if mode == "peer":
            config.insert_json5("listen/endpoints", "[]")
        if bundle and topics != "**":
            raise ValueError("a bundle carries every topic: no topics filter with bundle=True")
        self.sysid = sysid
        self.key_expr = f"rov/{sysid}/{topics}"
        self.received = 0
        self.errors = 0
        self.bundles = 0
        self.fell_back = False
        self._callback = callback
        self._discard = False
        self._on_error = on_error or (lambda k, e: log.warning("telemetry %s: %s", k, e))
        self._lock = threading.Lock()
        self._listeners: list = []               # (zenoh subscriber, its drain thread)
        self._probe_since = None
        try:
            self._session = zenoh.open(config)
        except Exception as e:
            raise ConnectionError(f"cannot open a zenoh {mode} session to {', '.join(endpoints)}: {e}") from None
        if bundle:
            self._listen(bundle_key(sysid), self._handle_bundle)
            self._listen(f"rov/{sysid}/status", self._handle_probe)
            self._probe = self._listeners[-1][0]
        else:
            self._listen(self.key_expr, self._handle)
        ref = weakref.ref(self)
        self._atexit = lambda: (s := ref()) is not None and s.close()
        atexit.register(self._atexit)

    def _listen(self, key_expr: str, handler) -> None:
        # A FIFO channel drained by our own daemon thread, not a zenoh callback: zenoh runs callbacks on a
        # non-daemon thread that the interpreter waits for before atexit, so a forgotten close() would hang.
        subscriber = self._session.declare_subscriber(key_expr, zenoh.handlers.FifoChannel(_QUEUE))
        thread = threading.Thread(target=self._drain, args=(subscriber, handler), name=f"telemetry {key_expr}",
                                  daemon=True)
        self._listeners.append((subscriber, thread))
        thread.start()

    def _drain(self, subscriber, handler) -> None:
        for sample in subscriber:  # ends when the subscriber is undeclared and the queue is empty
            if not self._discard:
                handler(sample)

    def _handle(self, sample) -> None:
        self._deliver(str(sample.key_expr), sample.payload.to_bytes())

    def _deliver(self, key: str, payload: bytes) -> None:
        try:
            message = decode(key, payload)
        except TelemetryDecodeError as e:
            self.errors += 1
            self._on_error(key, e)
            return
        self.received += 1
        try:
            self._callback(message)
        except Exception:
            log.exception("telemetry callback failed on %s", key)

    def _handle_bundle(self, sample) -> None:
        key = str(sample.key_expr)
        try:
            frames = split_bundle(sample.payload.to_bytes())
        except TelemetryDecodeError as e:
            self.errors += 1
            self._on_error(key, e)
            return
        self.bundles += 1
        if self.bundles == 1:              # the vehicle bundles: its status need not come on its key as well
            with self._lock:
                probe, self._probe = getattr(self, "_probe", None), None
                if probe is not None and self._session is not None:
                    probe.undeclare()
        prefix = f"rov/{self.sysid}/"
        for frame in frames:
            topic = BY_SCHEMA_ID.get(struct.unpack_from("<H", frame, 6)[0]) if len(frame) >= HEADER.size else None
            if topic is None:
                self.errors += 1
                self._on_error(key, TelemetryDecodeError(f"{key}: a bundled frame of no known topic"))
                continue
            self._deliver(prefix + topic, frame)

    def _handle_probe(self, sample) -> None:
        """The vehicle's status on its own key, while waiting for bundles: a vehicle that sends status but no
        bundle for FALLBACK_S (one that publishes only the topic keys) gets a subscriber to every key instead."""
        if self.bundles or self.fell_back:
            return
        now = time.monotonic()
        if self._probe_since is None:
            self._probe_since = now
        elif now - self._probe_since >= FALLBACK_S:
            with self._lock:
                if self._session is None or self.fell_back:
                    return
                self.fell_back = True
                log.info("rov/%d publishes no bundle: subscribing to every key", self.sysid)
                self._listen(self.key_expr, self._handle)

    def close(self) -> None:
        """Undeclare the subscribers, let the callback finish the frames already queued (up to _JOIN_S, then the
        rest are dropped), and close the session (a session left open hangs the interpreter).

        The drain threads must have ended before this returns: a daemon thread still inside zenoh's receive
        (Rust, GIL released) when the interpreter finalizes is killed as it takes the GIL back, and that
        forced unwind through Rust frames aborts the process (SIGABRT; PyO3/pyo3#4874). A loaded machine
        can hold thousands of frames in the queue at SIGINT, more than a short join lets through."""
        with getattr(self, "_lock", threading.Lock()):
            session, self._session = getattr(self, "_session", None), None
        if session is None:
            return
        atexit.unregister(self._atexit)
        try:
            for subscriber, _ in self._listeners:
                try:
                    subscriber.undeclare()
                except Exception:          # the probe, already undeclared when the first bundle came
                    pass
            others = [t for _, t in self._listeners if t is not threading.current_thread()]
            deadline = time.monotonic() + _JOIN_S
            for thread in others:
                thread.join(max(0.0, deadline - time.monotonic()))
            if any(t.is_alive() for t in others):
                self._discard = True
                for thread in others:
                    thread.join()
        finally:
            session.close()

    def __enter__(self) -> "Subscription":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def subscribe(sysid: int, endpoint: str | Sequence[str], callback: Callable[[Message], None],
              **options) -> Subscription:
    """Open a session connected to the vehicle's endpoint (e.g. 'tcp/127.0.0.1:7447', or a list: a peer
    session connected to each) and deliver its decoded telemetry to callback; options: topics (key suffix
    pattern, default '**'), mode, on_error, bundle (every topic from the vehicle's bundles, one zenoh sample
    per control tick: what costs the vehicle least; a vehicle that sends none is followed on every key)."""
    return Subscription(sysid, endpoint, callback, **options)
