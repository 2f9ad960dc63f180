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
import weakref
from typing import Callable, NamedTuple, Sequence

import numpy as np
import zenoh

log = logging.getLogger(__name__)

VERSION = 1
MAGIC = b"ROVT"
HEADER = struct.Struct("<4sBBHdII")  # magic, version, flags, schema id, time, sequence, n_values
_QUEUE = 10_000  # frames buffered between zenoh and the callback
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


class Subscription:
    """A zenoh session subscribed to one vehicle's telemetry; close() it (or use `with`).

    Decoded messages go to callback(message); frames that fail to decode go to on_error(key, error)
    (default: a log warning) and are counted in `errors`. Both run on the subscription's own thread.
    """

    def __init__(self, sysid: int, endpoint: str | Sequence[str], callback: Callable[[Message], None],
                 topics: str = "**", mode: str = "client", on_error: Callable[[str, Exception], None] | None = None):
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
        self.key_expr = f"rov/{sysid}/{topics}"
        self.received = 0
        self.errors = 0
        self._callback = callback
        self._discard = False
        self._on_error = on_error or (lambda k, e: log.warning("telemetry %s: %s", k, e))
        try:
            self._session = zenoh.open(config)
        except Exception as e:
            raise ConnectionError(f"cannot open a zenoh {mode} session to {', '.join(endpoints)}: {e}") from None
        # A FIFO channel drained by our own daemon thread, not a zenoh callback: zenoh runs callbacks on a
        # non-daemon thread that the interpreter waits for before atexit, so a forgotten close() would hang.
        self._subscriber = self._session.declare_subscriber(self.key_expr, zenoh.handlers.FifoChannel(_QUEUE))
        self._thread = threading.Thread(target=self._drain, name=f"telemetry {self.key_expr}", daemon=True)
        self._thread.start()
        ref = weakref.ref(self)
        self._atexit = lambda: (s := ref()) is not None and s.close()
        atexit.register(self._atexit)

    def _drain(self) -> None:
        for sample in self._subscriber:  # ends when the subscriber is undeclared and the queue is empty
            if not self._discard:
                self._handle(sample)

    def _handle(self, sample) -> None:
        key = str(sample.key_expr)
        try:
            message = decode(key, sample.payload.to_bytes())
        except TelemetryDecodeError as e:
            self.errors += 1
            self._on_error(key, e)
            return
        self.received += 1
        try:
            self._callback(message)
        except Exception:
            log.exception("telemetry callback failed on %s", key)

    def close(self) -> None:
        """Undeclare the subscriber, let the callback finish the frames already queued (up to _JOIN_S, then the
        rest are dropped), and close the session (a session left open hangs the interpreter).

        The drain thread must have ended before this returns: a daemon thread still inside zenoh's receive
        (Rust, GIL released) when the interpreter finalizes is killed as it takes the GIL back, and that
        forced unwind through Rust frames aborts the process (SIGABRT; PyO3/pyo3#4874). A loaded machine
        can hold thousands of frames in the queue at SIGINT, more than a short join lets through."""
        session, self._session = getattr(self, "_session", None), None
        if session is None:
            return
        atexit.unregister(self._atexit)
        try:
            self._subscriber.undeclare()
            if threading.current_thread() is not self._thread:
                self._thread.join(_JOIN_S)
                if self._thread.is_alive():
                    self._discard = True
                    self._thread.join()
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
    pattern, default '**'), mode, on_error."""
    return Subscription(sysid, endpoint, callback, **options)
