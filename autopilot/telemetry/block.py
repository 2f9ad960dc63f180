"""The fast twin of FrameWriter for the 50 Hz topics of control ticks: their frames in one preallocated buffer, a row
of values per tick.

A recorder makes the vehicle send every topic of every tick (the bundle, docs/telemetry.md). Building ~11 frames one
by one (a tuple of Python floats per topic, a struct pack per frame, a length prefix each) cost the vehicle ~100 us
per tick. A FrameBlock holds the bundle entries of a tick's topics (uint32 length, then the frame exactly as
FrameWriter.encode makes it) in a buffer whose headers never change, and the caller writes a tick's values into one
aligned float64 row (`values`, with `view` into it). encode() writes each frame's time and sequence number, places
the row's values (one compiled call, place_rows) and returns a copy of the bytes. While only the bundle wants the
topics, the publisher keeps the rows instead (commit, up to `capacity`: about a second of ticks) and encodes them all
in one call when it puts the bundle (encode_rows), which takes the encode (~5 us a tick) off the control tick.
tests/test_telemetry_block.py holds both equal, byte for byte, to FrameWriter.encode with encoding.encode_bundle's
length prefixes.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from compiled import njit

from .encoding import BUNDLE_LENGTH, HEADER, HEADER_SIZE, MAGIC, VERSION
from .topics import Topic

_STAMP_AT = 8                      # their offset in the header (encoding.HEADER)


@njit(cache=True)
def place_rows(raw, stamps, row_bytes, times, seqs, values, value_at) -> None:
    """raw (uint8) <- for each row r of values (float64, rows x values) at r * row_bytes (int64) further on: at each
    stamps[k] (int64) the little-endian float64 times[r] and uint32 seqs[r, k] (int64), and each value i of values[r]
    at byte value_at[i] (int64): struct.pack_into("<dI") and a scatter of the values, compiled.

    Every frame entry is 4 + 24 + 8 n bytes long, so the values start 4 bytes off an 8-byte boundary in every other
    frame: each is stored through one of two float64 views of raw, the one that starts 0 or 4 bytes in (one store a
    value, where a byte loop took eight and ~1 us a row)."""
    size = raw.size
    even = raw[:size - size % 8].view(np.float64)                        # raw[8 j: 8 j + 8]
    odd = raw[4:4 + (size - 4) - (size - 4) % 8].view(np.float64)      # raw[4 + 8 j: 4 + 8 j + 8]
    t = np.empty(1, np.float64)
    tb = t.view(np.uint8)
    s = np.empty(1, np.uint32)
    sb = s.view(np.uint8)
    for r in range(values.shape[0]):
        base = r * row_bytes
        t[0] = times[r]
        for k in range(stamps.size):
            at = base + stamps[k]
            s[0] = seqs[r, k] & 0xFFFFFFFF
            for j in range(8):
                raw[at + j] = tb[j]
            for j in range(4):
                raw[at + 8 + j] = sb[j]
        for i in range(value_at.size):
            at = base + value_at[i]
            if at % 8 == 0:
                even[at // 8] = values[r, i]
            else:
                odd[(at - 4) // 8] = values[r, i]


class FrameBlock:
    """The bundle entries of `topics` (pairs of Topic and value count; no text topics), one time per row, up to
    `capacity` rows.

    names: the topics' names in order; values: the row being filled, their values back to back (float64, in each
    topic's field order); view(name) is one topic's slice of it. encode(time_s, seqs) returns that row's entries now,
    for sequence numbers seqs (one per topic); frame(k) the k-th frame of the last encode alone. Or the row is kept:
    its sequence numbers written into row_seqs (int64, one per topic), commit(time_s) keeps it and moves `values` and
    row_seqs on to the next row; encode_rows() returns the entries of the kept rows, each row's apart, and empties the
    block. A full block (commit returned True) must be emptied before the next row is filled.
    """

    __slots__ = ("topics", "names", "capacity", "count", "values", "row_seqs", "_rows", "_times", "_seqs", "_raw",
                 "_bytes", "_mem", "_row_bytes", "_slices", "_spans", "_stamps", "_values_at")

    def __init__(self, topics: Sequence[tuple[Topic, int]], capacity: int = 1):
        if not topics:
            raise ValueError("a FrameBlock needs at least one topic")
        if capacity < 1:
            raise ValueError(f"a FrameBlock holds at least one row, not {capacity!r}")
        for t, n in topics:
            if t.text:
                raise ValueError(f"telemetry {t.name}: a text topic cannot be in a FrameBlock")
            t.variable_length(n)             # ValueError on a count this topic cannot have
        self.topics = tuple(t for t, _ in topics)
        self.names = tuple(t.name for t in self.topics)
        row = bytearray()
        spans, slices, first = [], {}, 0
        for t, n in topics:
            size = HEADER_SIZE + 8 * n
            row += BUNDLE_LENGTH.pack(size) + HEADER.pack(MAGIC, VERSION, 0, t.schema_id, 0.0, 0, n) + bytes(8 * n)
            spans.append((len(row) - size, len(row)))
            slices[t.name] = (first, first + n)
            first += n
        self.capacity = capacity
        self.count = 0
        self._rows = np.zeros((capacity, first), np.float64)
        self._times = np.zeros(capacity, np.float64)
        self._seqs = np.zeros((capacity, len(spans)), np.int64)
        self.values = self._rows[0]
        self.row_seqs = self._seqs[0]
        self._raw = row * capacity                     # every row's headers, laid out once
        self._bytes = np.frombuffer(self._raw, np.uint8)
        self._mem = memoryview(self._raw)              # slices of it copy once (a bytearray slice copies, then bytes())
        self._row_bytes = len(row)
        self._slices = slices
        self._spans = tuple(spans)
        self._stamps = np.array([a + _STAMP_AT for a, _ in spans], np.int64)
        # where each value of a row goes in the row's bytes: the values of frame k after its header
        self._values_at = np.concatenate([np.arange(a + HEADER_SIZE, b, 8, dtype=np.int64) for a, b in spans])

    def view(self, name: str) -> np.ndarray:
        """The writable values of topic `name` in the row being filled (float64, in its field order)."""
        a, b = self._slices[name]
        return self.values[a:b]

    def offset(self, name: str) -> int:
        """Where topic `name`'s values start in a row."""
        return self._slices[name][0]

    def encode(self, time_s: float, seqs: Sequence[int]) -> bytes:
        """Every topic's bundle entry (uint32 length, frame) of the row being filled, at simulated time_s [s] with
        sequence numbers seqs (one per topic, uint32), as FrameWriter.encode and encoding.encode_bundle would lay
        them out. The row is not kept."""
        if not math.isfinite(time_s):
            raise ValueError(f"telemetry block: time must be finite, got {time_s!r}")
        if len(seqs) != len(self._stamps):
            raise ValueError(f"telemetry block: {len(self._stamps)} sequence numbers needed, got {len(seqs)}")
        k, rb = self.count, self._row_bytes      # the row being filled: its own values, its own place in the buffer
        self._times[k] = time_s
        self._seqs[k] = seqs                      # (row_seqs: the row is not kept, so they are free to take these)
        place_rows(self._bytes[k * rb:], self._stamps, rb, self._times[k:k + 1], self._seqs[k:k + 1],
                   self._rows[k:k + 1], self._values_at)
        return bytes(self._mem[k * rb:(k + 1) * rb])

    def frame(self, k: int) -> bytes:
        """The k-th topic's frame (without its length) as the last encode() left it."""
        a, b = self._spans[k]
        base = self.count * self._row_bytes
        return bytes(self._mem[base + a:base + b])

    def commit(self, time_s: float) -> bool:
        """Keep the row being filled, at simulated time_s [s] with the sequence numbers in row_seqs, and start the
        next; True when the block is now full (encode_rows before the next fill)."""
        k = self.count
        self._times[k] = time_s
        self.count = k = k + 1
        if k == self.capacity:
            return True
        self.values = self._rows[k]
        self.row_seqs = self._seqs[k]
        return False

    def encode_rows(self) -> list[memoryview]:
        """The bundle entries of every kept row (each row's as one piece, in order), and the block empty again."""
        k, rb = self.count, self._row_bytes
        if k == 0:
            return []
        place_rows(self._bytes, self._stamps, rb, self._times[:k], self._seqs[:k], self._rows[:k], self._values_at)
        data = memoryview(bytes(self._mem[:k * rb]))
        self.count = 0
        self.values = self._rows[0]
        self.row_seqs = self._seqs[0]
        return [data[r * rb:(r + 1) * rb] for r in range(k)]
