"""How much a link parses per wall second: a flooding peer gets a bounded share, a quiet ground station all it asks.

Parsing and answering one frame costs the vehicle ~75 us of CPU (pymavlink's parser is pure Python, and the
answers to hostile requests are real work: parameter lists, FTP, missions). At 10,000 datagrams per second that
is three quarters of a core, taken from the simulation however fast it runs. The kernel's socket buffer cannot
tell a flood from a ground station, and a flat cap per link would starve a ground station sharing the link
with the flood. So the budget is kept per *source* (an UDP address or a TCP connection), in frames per wall
second, `rate` = MAV_RX_PEER_MAX (0: no cap), with three kinds of bucket:

- each source has its own bucket, refilled at `rate` up to `rate` (one second of burst). A source whose bucket
  is at least half full has *standing*: its frames are parsed and paid from its own bucket. A ground station
  is request/response traffic (HEARTBEAT at 1 Hz, commands, a parameter or mission item per answer, joystick
  at 50 Hz): far below `rate`, so its bucket stays full and it is served whatever else the link carries.
- a source without standing (new, or one that spent half a second of its budget) is paid from the link's
  *shared* bucket, also `rate` frames per second. Every datagram it sends is charged to its own bucket, parsed
  or not, so a source that keeps sending faster than `rate` never regains standing, and all such sources
  together (one flooder or ten thousand spoofed ports) get `rate` frames per second of parsing.
- the frames of sources with standing are also paid from the link's *standing* bucket, STANDING_SHARE x
  `rate` per second (16 ground stations with 50 Hz joysticks fit): a flood spread over many quiet-looking
  spoofed ports is bounded too (once that bucket is empty such a source is paid from the shared one). So a
  link parses at most (1 + STANDING_SHARE) x `rate` frames per wall second whatever arrives.

Answers cost too: a PARAM_REQUEST_LIST asks for every parameter, an FTP burst for a file. What is sent to a
source without standing beyond one frame per request is paid from the shared bucket as well (`pay_reply`,
`charge_replies`; a parameter list to such a source waits while the shared bucket is empty), so a flood's
share bounds the work of its answers as well as of its parsing.

A datagram that is not admitted is read and dropped unparsed (a recvfrom and a few float operations), counted
in `LinkStats.throttled`; a TCP peer that is not admitted is not read (TCP's flow control slows the sender).
Token levels are floats in frames; the clock is wall time (time.monotonic), because CPU is spent in wall time.
"""
from __future__ import annotations

import time

DEBT_MAX = 64.0       # frames a bucket may owe (one admitted datagram may carry up to a poll's budget)
STANDING_SHARE = 2.0  # frames per second all sources with standing on one link may have parsed, in `rate`s
REFUSED, OWN, SHARED = 0, 1, 2     # admit(): not parsed; paid by the source (standing); by the shared bucket


class SourceBucket:
    """One source's bucket: `tokens` [frames] at wall time `at` [s]. New sources start empty (no standing)."""

    __slots__ = ("tokens", "at")

    def __init__(self, now: float):
        self.tokens = 0.0
        self.at = now


class ReceiveBudget:
    """The per-source and shared buckets of one link (see the module docstring). `rate` [frames/s], 0 = off."""

    def __init__(self, rate: float = 0.0, clock=time.monotonic):
        self.clock = clock
        self.rate = float(rate)
        self.shared = float(rate)
        self.standing = STANDING_SHARE * self.rate
        self._shared_at = self._standing_at = clock()

    def set_rate(self, rate: float) -> None:
        """A new rate [frames/s]; turned on (from 0), the link's buckets start full."""
        rate = float(rate)
        if rate != self.rate:
            if not self.rate:
                self.shared, self.standing = rate, STANDING_SHARE * rate
                self._shared_at = self._standing_at = self.clock()
            self.rate = rate
            self.shared = min(self.shared, rate)
            self.standing = min(self.standing, STANDING_SHARE * rate)

    def _refill_shared(self, now: float) -> None:
        self.shared = min(self.rate, self.shared + self.rate * (now - self._shared_at))
        self._shared_at = now

    def _refill_standing(self, now: float) -> None:
        top = STANDING_SHARE * self.rate
        self.standing = min(top, self.standing + top * (now - self._standing_at))
        self._standing_at = now

    def has_standing(self, bucket: SourceBucket, now: float) -> bool:
        """Whether a source is quiet: its own bucket, refilled to wall time now [s], at least half full."""
        return not self.rate or bucket.tokens + self.rate * (now - bucket.at) >= 0.5 * self.rate

    def admit(self, bucket: SourceBucket, charge_refused: bool = True, now: float | None = None) -> int:
        """Whether the source's next datagram (or TCP read) is parsed and who pays: OWN (standing), SHARED,
        or REFUSED (0, false). A refused datagram is charged one frame to the source (charge_refused; a TCP
        read put off costs nothing and brings nothing new). Always OWN when the cap is off. now: the wall
        time [s] if the caller has it (one clock read per batch of datagrams: this runs for every one)."""
        rate = self.rate
        if not rate:
            return OWN
        if now is None:
            now = self.clock()
        tokens = bucket.tokens = min(rate, bucket.tokens + rate * (now - bucket.at))
        bucket.at = now
        if tokens >= 0.5 * rate:
            self._refill_standing(now)
            if self.standing >= 1.0:
                return OWN
        if now != self._shared_at:
            self._refill_shared(now)
        if self.shared >= 1.0:
            return SHARED
        if charge_refused:
            bucket.tokens = max(tokens - 1.0, -DEBT_MAX)
        return REFUSED

    def charge(self, bucket: SourceBucket, frames: int, paid_by: int) -> None:
        """Pay for `frames` (at least 1) parsed after admit() said `paid_by`: the source's own bucket always,
        and the standing (OWN) or the shared bucket (SHARED)."""
        if not self.rate:
            return
        cost = float(max(1, frames))
        if paid_by == OWN:
            self.standing = max(self.standing - cost, -DEBT_MAX)
        else:
            self.shared = max(self.shared - cost, -DEBT_MAX)
        bucket.tokens = max(bucket.tokens - cost, -DEBT_MAX)

    def pay_reply(self, bucket: SourceBucket) -> bool:
        """Whether one more frame may be sent now to a source in answer to an earlier request (a parameter list
        streaming): always to one with standing, else paid from the shared bucket if it has a frame left."""
        if not self.rate:
            return True
        now = self.clock()
        if self.has_standing(bucket, now):
            return True
        self._refill_shared(now)
        if self.shared < 1.0:
            return False
        self.shared -= 1.0
        return True

    def charge_replies(self, bucket: SourceBucket, frames: int) -> None:
        """Charge `frames` sent in answer to one request of a source without standing to the shared bucket."""
        if self.rate and frames > 0 and not self.has_standing(bucket, self.clock()):
            self.shared = max(self.shared - frames, -DEBT_MAX)
