"""Two vehicles that use one MAVLink identity on one link: told apart by where their datagrams come from,
and by sequence numbers that one sender cannot produce.

Two vehicles started with the same sysid that send to one port look like one vehicle to a ground station:
their telemetry alternates, and a command reaches whichever the link sends to. MAVLink gives two ways to
see it (MAVLink 2 serialisation: `seq` counts every frame a component sends, modulo 256):
- addresses: datagrams of one (sysid, component) arrive from two UDP source addresses, each of which sends
  again after the other did (a vehicle that restarts gets a new address, but its old one falls silent).
  Judged per datagram, by the header of its first frame: a parser that buffers frames across datagrams
  (pymavlink's does) cannot say which address a later frame came from;
- sequence numbers: one sender uses each number once per cycle of 256. Unwrapped against the highest number
  heard so far (the head), a late (reordered) frame fills a number that was skipped, a duplicate repeats
  one with the same bytes; a number that comes back with other bytes, while the head keeps advancing in
  between, means a second counter (a restart gives one such repeat: its old counter stops). Two counters
  about half a cycle apart show instead as steps of about half a cycle, again and again (WILD_STEPS: a
  reordering 100 frames deep, a long outage or a restart gives one).
`SenderCheck.datagram` is fed every datagram with its source address (where the link has them),
`SenderCheck.frame` every parsed frame; each returns the one-line finding once, naming the fix: start one
of the two with another `--sysid`.
"""
from __future__ import annotations

from collections import deque

ADDRESS_WINDOW_S = 3.0          # two addresses count as two live senders if both sent within this [s, wall]
WILD_STEPS = range(100, 157)    # seq steps (mod 256) a single sender's loss or reordering does not make
COUNT, WINDOW_S = 5, 5.0        # this many repeats or wild steps within this window [s, wall]: two counters


class SenderCheck:
    """Watches one link for two senders using one (sysid, component). url: the link, for the message."""

    def __init__(self, url: str):
        self.url = url
        self.finding: str | None = None
        self._addresses: dict[tuple[int, int], dict] = {}      # identity -> {address: last wall time}
        self._counters: dict[tuple[int, int], _Counter] = {}

    def datagram(self, data: bytes, address, now: float, wanted=None, heard_sysids=()) -> str | None:
        """Take one datagram from `address` at wall time `now` [s]. wanted: the (sysid, component) to watch,
        None for all; heard_sysids: the vehicles' sysids heard so far, so that the fix names a free one."""
        ident = _first_identity(data)
        if self.finding is not None or ident is None or (wanted is not None and ident != wanted):
            return None
        return self._found(ident, self._by_address(ident, address, now), heard_sysids)

    def frame(self, msg, now: float, heard_sysids=()) -> str | None:
        """Take one parsed frame (a pymavlink message) received at wall time `now` [s]."""
        if self.finding is not None or msg.get_type() == "BAD_DATA":
            return None
        ident = (msg.get_srcSystem(), msg.get_srcComponent())
        return self._found(ident, self._by_sequence(ident, msg.get_seq(), hash(bytes(msg.get_msgbuf())), now),
                           heard_sysids)

    def _found(self, ident, why: str | None, heard_sysids) -> str | None:
        if why is None:
            return None
        taken = set(heard_sysids) | {ident[0]}
        free = next(s for s in range(1, 256) if s not in taken)
        self.finding = (f"two vehicles send as sysid {ident[0]} component {ident[1]} on {self.url} ({why}): "
                        f"their messages mix and a command reaches either; start one of them with --sysid {free} "
                        f"(rov-vehicle --sysid {free})")
        return self.finding

    def _by_address(self, ident, address, now: float) -> str | None:
        seen = self._addresses.setdefault(ident, {})
        before = address in seen
        live = [a for a, t in seen.items() if a != address and now - t < ADDRESS_WINDOW_S]
        seen[address] = now
        if before and live:
            return f"from {_address(live[0])} and {_address(address)}"
        return None

    def _by_sequence(self, ident, seq: int, digest: int, now: float) -> str | None:
        c = self._counters.get(ident)
        if c is None:
            self._counters[ident] = _Counter(seq, digest)
            return None
        if c.odd_frame(seq, digest):
            c.odd.append(now)
        while c.odd and now - c.odd[0] > WINDOW_S:
            c.odd.popleft()
        if len(c.odd) >= COUNT:
            return f"sequence numbers from two counters: {len(c.odd)} in {WINDOW_S:g} s"
        return None


class _Counter:
    """One identity's sequence numbers: the unwrapped head, the bytes' digest of each number lately heard."""

    def __init__(self, seq: int, digest: int):
        self.head, self.last, self.seen = seq, seq, {seq: digest}
        self.advanced = False                     # the head moved on since the last repeat counted
        self.odd: deque = deque()                 # wall times of counted repeats and wild steps

    def odd_frame(self, seq: int, digest: int) -> bool:
        """Take a frame; True if it is a repeat with other bytes (the head advanced meanwhile) or a wild step."""
        d = (seq - self.head) % 256
        number = self.head + d if d < 128 else self.head - (256 - d)
        before = self.seen.get(number)
        # A step of about half a cycle from the frame before, unless reordering explains it: a late frame
        # filling a number skipped below the head, or the frame after it going on from the head. A relay
        # with 100 +- 50 ms of jitter reorders a parameter burst that deep (CI: a false "two counters").
        late_fill = number < self.head and before is None
        goes_on = 0 < number - self.head < WILD_STEPS.start
        wild = (seq - self.last) % 256 in WILD_STEPS and not late_fill and not goes_on
        self.last = seq
        self.seen[number] = digest
        if number > self.head:
            self.head, self.advanced = number, True
            if len(self.seen) > 1024:             # keep the last cycles only
                self.seen = {n: h for n, h in self.seen.items() if n > self.head - 512}
        repeat = before is not None and before != digest and self.advanced
        if repeat:
            self.advanced = False
        return repeat or wild


def _first_identity(data: bytes) -> tuple[int, int] | None:
    """(sysid, component) from the header of the datagram's first frame (MAVLink 2: 0xFD, len, incompat,
    compat, seq, sysid, compid; MAVLink 1: 0xFE, len, seq, sysid, compid), or None if it starts with neither."""
    if len(data) >= 7 and data[0] == 0xFD:
        return data[5], data[6]
    if len(data) >= 5 and data[0] == 0xFE:
        return data[3], data[4]
    return None


def _address(address) -> str:
    return f"{address[0]}:{address[1]}" if isinstance(address, tuple) and len(address) == 2 else str(address)
