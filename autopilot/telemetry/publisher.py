"""The vehicle's Zenoh session: one declared publisher per telemetry topic, rate-limited on simulated time.

The session's configuration is session_config.py's (peer, no multicast scouting, listening on 127.0.0.1:7447 by
default); `--no-zenoh` maps onto enabled=False.

Publishing never stops the control loop: a failed put is logged with its key, time and sequence
(the first few per topic, then counted in `stats`), and the loop carries on. Bad input from the
caller (unknown topic, wrong number of values) is a programming error and raises ValueError.
"""
from __future__ import annotations

import atexit
import logging
import math
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np
import zenoh

from .block import FrameBlock
from .encoding import BUNDLE_LENGTH, FrameWriter, bundle_header
from .rate_limit import RATE_SLACK, advance_all, advanced, held
from .session_config import DEFAULT_LISTEN, TelemetryError, build_config
from .topics import BY_NAME, TOPICS, bundle_key, key, topic as lookup

log = logging.getLogger(__name__)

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
KEPT_ROWS = 64     # ticks a block keeps for the bundle before it encodes them (50 in a BUNDLE_MAX_S at 50 Hz)


@dataclass(slots=True)
class TopicStats:
    """Per-topic counters: frames sent, frames skipped by the rate limit, failed puts."""
    sent: int = 0
    skipped: int = 0
    errors: int = 0


class _Channel:
    """One topic's publisher, encoder and rate-limit state (next_due and last time on simulated time)."""
    __slots__ = ("key", "publisher", "writer", "period", "next_due", "last_t", "seq", "stats", "direct", "group",
                 "length", "prefix")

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
        self.group: _Group | None = None    # the group holding its schedule while a block's rows are kept
        self.length, self.prefix = 0, BUNDLE_LENGTH.pack(0)     # its last frame's length, packed (bundle entries)


class _Group:
    """The channels of a FrameBlock's topics while the block keeps their rows for the bundle (publish_block): their
    schedules and sequence numbers in arrays for rate_limit.advance_all, loaded from the channels at the first kept
    row and stored back when the rows are encoded (TelemetryPublisher._encode_kept). slots: where each kept row's
    entries go in the bundle."""
    __slots__ = ("block", "channels", "keep", "period", "next_due", "last_t", "seq", "slots", "loaded")

    def __init__(self, block: FrameBlock, channels: tuple[_Channel, ...]):
        self.block = block
        self.channels = channels
        self.keep = False           # only the bundle wants these topics: keep the rows (route() sets it)
        self.period = np.array([ch.period for ch in channels], np.float64)
        self.next_due = np.empty(len(channels), np.float64)
        self.last_t = np.empty(len(channels), np.float64)
        self.seq = np.empty(len(channels), np.int64)
        self.slots: list[int] = []
        self.loaded = False

    def load(self) -> None:
        for k, ch in enumerate(self.channels):
            self.next_due[k], self.last_t[k], self.seq[k] = ch.next_due, ch.last_t, ch.seq
            ch.group = self
        self.loaded = True

    def store(self) -> None:
        """The arrays back into the channels, each counted sent once per kept row."""
        rows = len(self.slots)
        for ch, next_due, last_t, seq in zip(self.channels, self.next_due.tolist(), self.last_t.tolist(),
                                             self.seq.tolist()):
            ch.next_due, ch.last_t, ch.seq, ch.group = next_due, last_t, seq, None
            ch.stats.sent += rows
        self.slots = []
        self.loaded = False


def _on_matching(name: str, matched: dict[str, bool], changes: list[int]) -> zenoh.handlers.Callback:
    """A matching listener's handler: the status it reports (whether topic `name` has subscribers now) into matched,
    and one more change counted. The status is taken from the report: asking the publisher's matching_status at once
    can still give the old one. It runs on zenoh's own thread (indirect=False: no Python thread per listener, which
    would keep the interpreter from exiting), and holds the dict and list, not the publisher, so that zenoh does not
    keep the publisher alive."""
    def on_change(status) -> None:
        matched[name] = status.matching
        changes[0] += 1
    return zenoh.handlers.Callback(on_change, indirect=False)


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
        self._groups: dict[FrameBlock, _Group] = {}  # publish_block's channels per block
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
        self._matching = [0]     # changes of any publisher's matching status so far (zenoh's listeners count them)
        self._matched: dict[str, bool] = {}     # topic name ("" the bundle) -> has subscribers, as last reported
        self._listeners = []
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
            for name, pub in (*((name, ch.publisher) for name, ch in self._channels.items()), ("", self._bundle_pub)):
                self._listeners.append(pub.declare_matching_listener(_on_matching(name, self._matched, self._matching)))
                self._matched.setdefault(name, pub.matching_status.matching)    # unless a listener has said already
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
        if ch.group is not None:
            self._encode_kept()         # its schedule is in a block's group: back into the channel first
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
            if ch.group is not None:
                self._encode_kept()
            period, last_t = ch.period, ch.last_t
            if period and last_t <= time_s < ch.next_due - RATE_SLACK * period:
                ch.stats.skipped += 1   # _skip (_held inline)
                continue
            payload = ch.writer.encode(time_s, ch.seq, values)
            due = ch.next_due + period  # _advance inline
            ch.next_due = due if last_t <= time_s < due else time_s + period
            ch.last_t = time_s
            if bundle is not None:
                size = len(payload)
                if size != ch.length:   # (a topic's frames have one length but for variable-length topics)
                    ch.length, ch.prefix = size, BUNDLE_LENGTH.pack(size)
                bundle += (ch.prefix, payload)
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
        own key and bundle); the caller has written their values into the block's row being filled.

        When only the bundle wants them (route) and every topic is due, as at every control tick beside a recorder,
        the block keeps the row (its rate limits and sequence numbers moved on by one compiled call,
        rate_limit.advance_all) and all its kept rows are encoded together when the bundle is put, each in its place
        among the bundle's frames. Else the frames are encoded now, together (FrameBlock.encode) when every topic is
        due, one by one otherwise. Returns the number of frames sent."""
        group = self._groups.get(block)
        if group is None:
            channels = [self._channels.get(name) for name in block.names]
            if None in channels:
                for name in block.names:
                    lookup(name)        # an unknown topic raises; a known one means disabled or closed
                return 0
            self._groups[block] = group = _Group(block, tuple(channels))
            group.keep = self._bundle is not None and not any(ch.direct for ch in channels)
        channels, bundle = group.channels, self._bundle
        if group.keep:
            if not group.loaded:
                group.load()
            if advance_all(time_s, group.period, group.next_due, group.last_t, group.seq, block.row_seqs):
                group.slots.append(len(bundle))
                bundle.append(b"")      # its place; _encode_kept puts the row's entries there
                self._bundle_count += len(channels)
                if block.commit(time_s):
                    self._encode_kept()
                return len(channels)
        if group.loaded:
            self._encode_kept()
        for ch in channels:             # _held without the call: is any topic held back by its rate limit?
            period = ch.period
            if period and ch.last_t <= time_s < ch.next_due - RATE_SLACK * period:
                return sum(self.publish(name, time_s, block.view(name)) for name in block.names)
        entries = block.encode(time_s, [ch.seq for ch in channels])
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

    def _encode_kept(self) -> None:
        """Every block's kept rows encoded into their places in the bundle, and their channels' schedules stored
        back (before a put, a change of route, anything else publishing those topics, or counting)."""
        bundle = self._bundle
        for group in self._groups.values():
            if group.loaded:
                pieces = group.block.encode_rows()
                if bundle is not None:
                    for at, piece in zip(group.slots, pieces):
                        bundle[at] = piece
                group.store()

    @staticmethod
    def _held(ch: _Channel, time_s: float) -> bool:
        """Whether the topic's rate limit holds back a frame at time_s (rate_limit.held). publish_many and
        publish_block test the same inline, in their loops."""
        return held(ch.period, ch.last_t, ch.next_due, time_s)

    @staticmethod
    def _skip(ch: _Channel, time_s: float) -> bool:
        """_held, counted as skipped."""
        if TelemetryPublisher._held(ch, time_s):
            ch.stats.skipped += 1
            return True
        return False

    @staticmethod
    def _advance(ch: _Channel, time_s: float) -> None:
        """A frame at time_s was encoded: the topic's schedule moves on (rate_limit.advanced)."""
        ch.next_due = advanced(ch.period, ch.last_t, ch.next_due, time_s)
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
        if ch is not None and ch.group is not None:
            self._encode_kept()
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
        fewer when bundle_min_wall_s holds them back; see flush). The vehicle asks again when zenoh says its
        subscribers changed (matching_changes)."""
        self._encode_kept()
        for name, ch in self._channels.items():
            ch.direct = name in direct or name == "events" or not bundle
        for group in self._groups.values():
            group.keep = bundle and not any(ch.direct for ch in group.channels)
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
                if gathered < period * (1.0 - RATE_SLACK) or (
                        gathered < BUNDLE_MAX_S * (1.0 - RATE_SLACK)
                        and self._clock() - self._bundle_wall < self.bundle_min_wall_s):
                    return False
        self._encode_kept()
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

    @property
    def matching_changes(self) -> int:
        """How many times some topic's (or the bundle's) subscribers came or went so far, as zenoh's matching
        listeners report it: a caller asks has_subscribers again only when this has moved."""
        return self._matching[0]

    def bundle_has_subscribers(self) -> bool:
        return self._bundle_pub is not None and self._matched[""]

    # -- inspection --------------------------------------------------------------------------------

    def key(self, topic: str) -> str:
        """The key expression of topic for this vehicle, e.g. 'rov/1/estimate'."""
        return key(self.sysid, topic)

    def has_subscribers(self, topic: str) -> bool:
        """True when some zenoh subscriber matches this topic's key, as zenoh's matching listener last said (lets
        tools and tests wait for one)."""
        name = lookup(topic).name
        return name in self._channels and self._matched[name]

    @property
    def stats(self) -> dict[str, TopicStats]:
        """Counters per topic name."""
        self._encode_kept()
        return {name: ch.stats for name, ch in self._channels.items()}

    @property
    def closed(self) -> bool:
        return self._session is None

    # -- lifetime ----------------------------------------------------------------------------------

    def close(self) -> None:
        """Undeclare every publisher and close the session; safe to call twice."""
        session, self._session = self._session, None
        if session is None:
            self._channels, self._groups = {}, {}
            return
        atexit.unregister(self._atexit)
        self.flush()                                     # (the blocks' kept rows with it)
        channels, self._channels, self._groups = self._channels, {}, {}
        listeners, self._listeners = self._listeners, []
        for listener in listeners:
            try:
                listener.undeclare()
            except Exception as e:
                log.warning("undeclaring a zenoh matching listener: %s", e)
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
