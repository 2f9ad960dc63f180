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
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import zenoh

from .block import FrameBlock
from .encoding import BUNDLE_LENGTH, FrameWriter, bundle_header
from .topics import BY_NAME, TOPICS, bundle_key, key, topic as lookup

log = logging.getLogger(__name__)

DEFAULT_LISTEN = ("tcp/127.0.0.1:7447",)
_LOGGED_ERRORS = 5  # per topic; later failures are only counted
BUNDLE_PERIOD_S = 0.1  # simulated s of frames per bundle put: 5 control ticks (docs/telemetry.md, "The bundle")
# ... and at least BUNDLE_MIN_WALL_S of wall time between two puts, unless BUNDLE_MAX_S of simulated time has gathered:
# at 1x and 10x a bundle per 0.1 s and 0.2 s of simulated time, at --speedup max (100x) one per simulated second.
# A put costs the vehicle ~40 us of thread CPU and zenoh's threads as much again, whatever its size (measured on
# 2026-12-17 with a subscriber in another process, payloads 100 B-30 kB; 15-25 us was the figure when the bundle came
# in, a900d40; docs/telemetry.md). (bench/view.py: ten puts per simulated second were a third of what a recorder
# cost the vehicle at max.)
BUNDLE_MIN_WALL_S = 0.02
BUNDLE_MAX_S = 1.0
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
    bundle_period_s: simulated seconds of frames per bundle put (flush with a time; 0 = a put per flush);
    bundle_min_wall_s: and wall seconds at least between two bundle puts (clock's), unless BUNDLE_MAX_S of simulated
    time has gathered.
    Use as a context manager or call close(); an atexit hook closes a session left open, because an
    open zenoh session can keep the interpreter from exiting.
    """

    def __init__(self, sysid: int, listen: Sequence[str] = DEFAULT_LISTEN, connect: Sequence[str] = (),
                 config_file: str | Path | None = None, enabled: bool = True, bundle_period_s: float = BUNDLE_PERIOD_S,
                 bundle_min_wall_s: float = BUNDLE_MIN_WALL_S, clock: Callable[[], float] = time.monotonic):
        if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
            raise ValueError(f"sysid must be an integer 1..255, got {sysid!r}")
        self.sysid = sysid
        self.enabled = bool(enabled)
        self._session = None
        self._channels: dict[str, _Channel] = {}
        self._groups: dict[tuple[str, ...], tuple[_Channel, ...]] = {}   # publish_block's channels per block
        self._bundle_pub = None
        self._bundle: list[bytes] | None = None     # length-prefixed frames waiting for flush() while bundling
        self._bundle_count = 0                      # frames in it
        self._bundle_t0 = math.nan                  # simulated time of the first flush() call it has waited
        self.bundle_period_s = bundle_period_s
        self.bundle_min_wall_s = bundle_min_wall_s
        self._clock = clock
        self._bundle_wall = -math.inf               # clock() at the last bundle put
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
        if self._skip(ch, time_s):
            return False
        if ch.writer.topic.text:
            *numbers, text = values
            payload = ch.writer.encode(time_s, ch.seq, numbers, str(text))
        else:
            payload = ch.writer.encode(time_s, ch.seq, values)
        self._advance(ch, time_s)
        if self._bundle is not None:
            self._bundle += (BUNDLE_LENGTH.pack(len(payload)), payload)
            self._bundle_count += 1
        return self._send(ch, time_s, payload)

    def publish_many(self, frames: Sequence[tuple[str, float, Sequence[float]]]) -> int:
        """publish(topic, time_s, values) for each of frames in order (no text topics), with its steps inlined:
        the vehicle's sensor samples since the last tick. Returns the number of frames sent."""
        channels, bundle, sent = self._channels, self._bundle, 0
        for name, time_s, values in frames:
            ch = channels.get(name)
            if ch is None:
                if name not in BY_NAME:
                    lookup(name)        # raises the ValueError that names the known topics
                continue                # disabled or closed
            if ch.period and ch.last_t <= time_s < ch.next_due - _RATE_SLACK * ch.period:
                ch.stats.skipped += 1   # _skip (_held inline)
                continue
            payload = ch.writer.encode(time_s, ch.seq, values)
            self._advance(ch, time_s)
            if bundle is not None:
                bundle += (BUNDLE_LENGTH.pack(len(payload)), payload)
                self._bundle_count += 1
                if not ch.direct:       # _send's bundle-only case
                    ch.seq = (ch.seq + 1) & 0xFFFFFFFF
                    ch.stats.sent += 1
                    sent += 1
                    continue
            sent += self._send(ch, time_s, payload)
        return sent

    def publish_block(self, block: FrameBlock, time_s: float) -> int:
        """Send the frames of block's topics at simulated time_s [s], each as publish() would (rate limit, sequence,
        own key and bundle); the caller has written their values into the block. The frames are encoded together
        (FrameBlock.encode) when every topic is due, as at every control tick; otherwise the due ones are encoded
        one by one from the block's values. Returns the number of frames sent."""
        channels = self._groups.get(block.names)
        if channels is None:
            channels = [self._channels.get(name) for name in block.names]
            if None in channels:
                for name in block.names:
                    lookup(name)        # an unknown topic raises; a known one means disabled or closed
                return 0
            self._groups[block.names] = channels = tuple(channels)
        for ch in channels:             # _held without the call: is any topic held back by its rate limit?
            period = ch.period
            if period and ch.last_t <= time_s < ch.next_due - _RATE_SLACK * period:
                return sum(self.publish(name, time_s, block.view(name)) for name in block.names)
        entries = block.encode(time_s, [ch.seq for ch in channels])
        bundle = self._bundle
        if bundle is not None:
            bundle.append(entries)
            self._bundle_count += len(channels)
        sent = 0
        for k, ch in enumerate(channels):
            period, last_t = ch.period, ch.last_t         # _advance without the call
            due = ch.next_due + period
            ch.next_due = due if last_t <= time_s < due else time_s + period
            ch.last_t = time_s
            if bundle is not None and not ch.direct:      # _send's bundle-only case, without the call
                ch.seq = (ch.seq + 1) & 0xFFFFFFFF
                ch.stats.sent += 1
                sent += 1
            else:
                sent += self._send(ch, time_s, block.frame(k))
        return sent

    @staticmethod
    def _held(ch: _Channel, time_s: float) -> bool:
        """Whether the topic's rate limit holds back a frame at time_s: before its next due time, and not earlier
        than its last frame (time going backwards is a reset, which sends at once). publish_many and
        publish_block test the same inline, in their loops."""
        return bool(ch.period) and ch.last_t <= time_s < ch.next_due - _RATE_SLACK * ch.period

    @staticmethod
    def _skip(ch: _Channel, time_s: float) -> bool:
        """_held, counted as skipped."""
        if TelemetryPublisher._held(ch, time_s):
            ch.stats.skipped += 1
            return True
        return False

    @staticmethod
    def _advance(ch: _Channel, time_s: float) -> None:
        """A frame at time_s was encoded: the topic's schedule moves on."""
        # Keep the average rate when samples come faster than it, restart the schedule after a gap
        # or when time goes backwards (a reset of the simulation).
        due = ch.next_due + ch.period
        ch.next_due = due if ch.last_t <= time_s < due else time_s + ch.period
        ch.last_t = time_s

    def _send(self, ch: _Channel, time_s: float, payload: bytes) -> bool:
        """Count an encoded frame as sent: put it on its own key when ch.direct (the bundle already has it)."""
        if self._bundle is not None and not ch.direct:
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

    def due(self, topic: str, time_s: float) -> bool:
        """Whether publish(topic, time_s, ...) would send a frame now (the rate limit; nothing counted or changed),
        so a caller can skip assembling the values of a frame that would be held back."""
        ch = self._channels.get(topic)
        return ch is not None and not self._held(ch, time_s)

    def publish_event(self, time_s: float, severity: int, text: str) -> bool:
        """An event (MAV_SEVERITY 0..7 and its text): never rate-limited."""
        if not 0 <= int(severity) <= 7:
            raise ValueError(f"event severity must be MAV_SEVERITY 0..7, got {severity!r}")
        return self.publish("events", time_s, (int(severity), text))

    # -- the bundle (docs/telemetry.md) ----------------------------------------------------------------

    def route(self, direct, bundle: bool) -> None:
        """Where frames go from now on: on their own key for the topics in `direct` (events always), and, with
        bundle, also collected into bundles that flush() puts (one per bundle_period_s of simulated time at most,
        fewer when bundle_min_wall_s holds them back; see flush). The vehicle asks its subscribers every 0.5 s."""
        for name, ch in self._channels.items():
            ch.direct = name in direct or name == "events" or not bundle
        if bundle and self._bundle is None:
            self._bundle, self._bundle_count, self._bundle_t0 = [], 0, math.nan
        elif not bundle:
            self._bundle = None

    def flush(self, time_s: float | None = None) -> bool:
        """Put the frames collected since the last put as one bundle (nothing when not bundling or empty).

        time_s: the simulated time [s] of the caller's tick; the bundle is then put only once bundle_period_s has
        passed since the last put and bundle_min_wall_s of wall time, or BUNDLE_MAX_S of simulated time (at once
        when time went backwards: a reset). None puts it now (close() does)."""
        parts = self._bundle
        if not parts or self._bundle_pub is None:
            return False
        if time_s is not None:
            t0, period = self._bundle_t0, self.bundle_period_s
            if math.isnan(t0):
                self._bundle_t0 = time_s
                if period > 0:
                    return False
            elif t0 <= time_s:                      # (time went backwards: a reset, put at once)
                gathered = time_s - t0
                if gathered < period * (1.0 - _RATE_SLACK) or (
                        gathered < BUNDLE_MAX_S * (1.0 - _RATE_SLACK)
                        and self._clock() - self._bundle_wall < self.bundle_min_wall_s):
                    return False
        count, self._bundle, self._bundle_count = self._bundle_count, [], 0
        self._bundle_t0 = math.nan if time_s is None else time_s       # the next bundle's period starts here
        self.puts += 1
        self._bundle_wall = self._clock()
        try:
            self._bundle_pub.put(b"".join((bundle_header(count), *parts)))
        except Exception as e:
            log.warning("zenoh put of a bundle of %d frames failed: %s", count, e)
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
        channels, self._channels, self._groups = self._channels, {}, {}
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
