"""The vehicle's Zenoh session: one declared publisher per telemetry topic, rate-limited on simulated time.

Embedded default (issue 5): peer mode, multicast scouting off, listening on tcp/127.0.0.1:7447, so tools
connect there and nothing else is needed. `--zenoh-listen`, `--zenoh-connect` and `--zenoh-config FILE`
(standard zenoh JSON5) map onto `listen`, `connect` and `config_file`; `--no-zenoh` onto enabled=False.

Publishing never stops the control loop: a failed put is logged with its key, time and sequence
(the first few per topic, then counted in `stats`), and the loop carries on. Bad input from the
caller (unknown topic, wrong number of values) is a programming error and raises ValueError.
"""
from __future__ import annotations

import atexit
import json
import logging
import math
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import zenoh

from .encoding import FrameWriter, encode_bundle
from .topics import BY_NAME, TOPICS, bundle_key, key, topic as lookup

log = logging.getLogger(__name__)

DEFAULT_LISTEN = ("tcp/127.0.0.1:7447",)
_LOGGED_ERRORS = 5  # per topic; later failures are only counted
_RATE_SLACK = 1e-3  # fraction of a period: samples due "at" the period boundary are not lost to rounding


class TelemetryError(OSError):
    """The telemetry session could not be set up (bad config file, endpoint in use): an OSError, like
    the socket error underneath, so a launcher's start-up error handling covers it."""


@dataclass(slots=True)
class TopicStats:
    """Per-topic counters: frames sent, frames skipped by the rate limit, failed puts."""
    sent: int = 0
    skipped: int = 0
    errors: int = 0


class _Channel:
    """One topic's publisher, encoder and rate-limit state (next_due and last time on simulated time)."""
    __slots__ = ("key", "publisher", "writer", "period", "next_due", "last_t", "seq", "stats", "direct")

    def __init__(self, key: str, publisher, writer: FrameWriter, rate_hz: float):
        self.key = key
        self.publisher = publisher
        self.writer = writer
        self.period = 1.0 / rate_hz if rate_hz > 0 else 0.0
        self.next_due = -math.inf
        self.last_t = -math.inf
        self.seq = 0
        self.stats = TopicStats()
        self.direct = True          # put on its own key (route(): False while only the bundle wants it)


def _endpoints(name: str, value) -> list[str]:
    items = [value] if isinstance(value, str) else list(value)
    if not all(isinstance(e, str) and "/" in e for e in items):
        raise ValueError(f"{name} must be zenoh endpoints like 'tcp/127.0.0.1:7447', got {value!r}")
    return items


def _get(config: zenoh.Config, path: str):
    """A config value as a Python object (zenoh returns JSON text; None when unset)."""
    return json.loads(config.get_json(path))


def build_config(listen=DEFAULT_LISTEN, connect=(), config_file: str | Path | None = None) -> zenoh.Config:
    """The session's zenoh.Config: the file (if any) as the base, the embedded defaults where it is silent.

    Without a file: peer mode, multicast scouting off, listen on `listen`, connect to `connect`.
    With a file: its own mode, scouting and endpoints are kept; what it leaves unset gets the defaults
    above, and listen/connect arguments other than the defaults override it (command line over file).
    """
    listen, connect = _endpoints("listen", listen), _endpoints("connect", connect)
    if config_file is None:
        config = zenoh.Config()
        pristine = True
    else:
        try:
            config = zenoh.Config.from_file(str(config_file))
        except Exception as e:  # zenoh raises its own ZError with the parser's message
            raise TelemetryError(f"zenoh config {config_file}: {e}") from None
        pristine = False
    default_listen = _get(zenoh.Config(), "listen/endpoints")
    if pristine or _get(config, "mode") is None:
        config.insert_json5("mode", '"peer"')
    if pristine or _get(config, "scouting/multicast/enabled") is None:
        config.insert_json5("scouting/multicast/enabled", "false")
    if pristine or tuple(listen) != DEFAULT_LISTEN or _get(config, "listen/endpoints") == default_listen:
        config.insert_json5("listen/endpoints", json.dumps(listen))
    if pristine or connect:
        config.insert_json5("connect/endpoints", json.dumps(connect))
    return config


class TelemetryPublisher:
    """Publishes the vehicle's internal signals under rov/<sysid>/<topic> (see docs/telemetry.md).

    sysid: the MAVLink system id, 1..255; it keeps several vehicles on one zenoh network apart.
    listen, connect: zenoh endpoints; config_file: a zenoh JSON5 file (see build_config).
    enabled=False opens nothing: publish() returns False, close() does nothing.
    Use as a context manager or call close(); an atexit hook closes a session left open, because an
    open zenoh session can keep the interpreter from exiting.
    """

    def __init__(self, sysid: int, listen: Sequence[str] = DEFAULT_LISTEN, connect: Sequence[str] = (),
                 config_file: str | Path | None = None, enabled: bool = True):
        if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
            raise ValueError(f"sysid must be an integer 1..255, got {sysid!r}")
        self.sysid = sysid
        self.enabled = bool(enabled)
        self._session = None
        self._channels: dict[str, _Channel] = {}
        self._bundle_pub = None
        self._bundle: list[bytes] | None = None     # frames waiting for flush() while bundling
        self.bundles_sent = 0
        self.puts = 0            # zenoh puts so far (a frame on its key or a bundle): what a subscriber costs
        if not self.enabled:
            return
        config = build_config(listen, connect, config_file)
        try:
            self._session = zenoh.open(config)
        except Exception as e:
            raise TelemetryError(f"cannot open the zenoh session (listen {list(listen)}, connect "
                                 f"{list(connect)}, config {config_file}): {e}") from None
        try:
            for t in TOPICS:
                k = key(sysid, t.name)
                pub = self._session.declare_publisher(k, congestion_control=zenoh.CongestionControl.DROP)
                self._channels[t.name] = _Channel(k, pub, FrameWriter(t), t.rate_hz)
            self._bundle_pub = self._session.declare_publisher(bundle_key(sysid),
                                                               congestion_control=zenoh.CongestionControl.DROP)
        except Exception:
            self.close()
            raise
        ref = weakref.ref(self)
        self._atexit = lambda: (p := ref()) is not None and p.close()
        atexit.register(self._atexit)

    # -- publishing (called from the control loop) ---------------------------------------------------

    def publish(self, topic: str, time_s: float, values: Sequence[float]) -> bool:
        """Send one frame of topic at simulated time_s [s] unless the topic's rate limit says not yet.

        values: flat, in the field order of docs/telemetry.md (events: (severity, text)).
        Returns True when a frame went out, False when skipped (rate limit, disabled, closed, put failed).
        """
        ch = self._channels.get(topic)
        if ch is None:
            if topic not in BY_NAME:
                lookup(topic)  # raises the ValueError that names the known topics
            return False  # disabled or closed
        if ch.period and time_s >= ch.last_t and time_s < ch.next_due - _RATE_SLACK * ch.period:
            ch.stats.skipped += 1
            return False
        if ch.writer.topic.text:
            *numbers, text = values
            payload = ch.writer.encode(time_s, ch.seq, numbers, str(text))
        else:
            payload = ch.writer.encode(time_s, ch.seq, values)
        # Keep the average rate when samples come faster than it, restart the schedule after a gap
        # or when time goes backwards (a reset of the simulation).
        due = ch.next_due + ch.period
        ch.next_due = due if ch.last_t <= time_s < due else time_s + ch.period
        ch.last_t = time_s
        if self._bundle is not None:
            self._bundle.append(payload)
            if not ch.direct:
                ch.seq = (ch.seq + 1) & 0xFFFFFFFF
                ch.stats.sent += 1
                return True
        self.puts += 1
        try:
            ch.publisher.put(payload)
        except Exception as e:
            ch.stats.errors += 1
            if ch.stats.errors <= _LOGGED_ERRORS:
                log.warning("zenoh put on %s failed (t=%.3f s, seq %d)%s: %s", ch.key, time_s, ch.seq,
                            "; further failures on this key are only counted" if ch.stats.errors == _LOGGED_ERRORS
                            else "", e)
            return False
        ch.seq = (ch.seq + 1) & 0xFFFFFFFF
        ch.stats.sent += 1
        return True

    def publish_event(self, time_s: float, severity: int, text: str) -> bool:
        """An event (MAV_SEVERITY 0..7 and its text): never rate-limited."""
        if not 0 <= int(severity) <= 7:
            raise ValueError(f"event severity must be MAV_SEVERITY 0..7, got {severity!r}")
        return self.publish("events", time_s, (int(severity), text))

    # -- the bundle (docs/telemetry.md) ----------------------------------------------------------------

    def route(self, direct, bundle: bool) -> None:
        """Where frames go from now on: on their own key for the topics in `direct` (events always), and, with
        bundle, also collected into one bundle per flush() (the vehicle asks its subscribers every 0.5 s)."""
        for name, ch in self._channels.items():
            ch.direct = name in direct or name == "events" or not bundle
        if bundle and self._bundle is None:
            self._bundle = []
        elif not bundle:
            self._bundle = None

    def flush(self) -> bool:
        """Put the frames collected since the last flush as one bundle (nothing when not bundling or empty)."""
        frames = self._bundle
        if not frames or self._bundle_pub is None:
            return False
        self._bundle = []
        self.puts += 1
        try:
            self._bundle_pub.put(encode_bundle(frames))
        except Exception as e:
            log.warning("zenoh put of a bundle of %d frames failed: %s", len(frames), e)
            return False
        self.bundles_sent += 1
        return True

    def bundle_has_subscribers(self) -> bool:
        return self._bundle_pub is not None and self._bundle_pub.matching_status.matching

    # -- inspection --------------------------------------------------------------------------------

    def key(self, topic: str) -> str:
        """The key expression of topic for this vehicle, e.g. 'rov/1/estimate'."""
        return key(self.sysid, topic)

    def has_subscribers(self, topic: str) -> bool:
        """True when some zenoh subscriber matches this topic's key (lets tools and tests wait for one)."""
        ch = self._channels.get(lookup(topic).name)
        return ch is not None and ch.publisher.matching_status.matching

    @property
    def stats(self) -> dict[str, TopicStats]:
        """Counters per topic name."""
        return {name: ch.stats for name, ch in self._channels.items()}

    @property
    def closed(self) -> bool:
        return self._session is None

    # -- lifetime ----------------------------------------------------------------------------------

    def close(self) -> None:
        """Undeclare every publisher and close the session; safe to call twice."""
        session, self._session = self._session, None
        channels, self._channels = self._channels, {}
        if session is None:
            return
        atexit.unregister(self._atexit)
        self.flush()
        bundle, self._bundle_pub = self._bundle_pub, None
        if bundle is not None:
            try:
                bundle.undeclare()
            except Exception as e:
                log.warning("undeclaring zenoh publisher %s: %s", bundle_key(self.sysid), e)
        for ch in channels.values():
            try:
                ch.publisher.undeclare()
            except Exception as e:
                log.warning("undeclaring zenoh publisher %s: %s", ch.key, e)
        try:
            session.close()
        except Exception as e:
            log.warning("closing the zenoh session of sysid %d: %s", self.sysid, e)

    def __enter__(self) -> "TelemetryPublisher":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass
