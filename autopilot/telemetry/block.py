"""The fast twin of FrameWriter for a control tick: the frames of several topics at one time in one buffer.

A recorder makes the vehicle send every topic of every tick (the bundle, docs/telemetry.md). Building ~11 frames one
by one (a tuple of Python floats per topic, a struct pack per frame, a length prefix each) cost the vehicle ~100 us
per tick. A FrameBlock instead holds the tick's bundle entries (uint32 length, then the frame exactly as
FrameWriter.encode makes it) in one preallocated buffer whose headers never change. The caller writes the values
into one aligned float64 array (`values`, with `view` into it), and encode() writes each frame's time and
sequence number, places all the values (one compiled call, `place`: ~1 us where eleven struct packs and a numpy
scatter took 6-10 us) and returns a copy of the bytes.
tests/test_telemetry_block.py holds it equal, byte for byte, to FrameWriter.encode with encoding.encode_bundle's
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
def place(raw, stamps, time_s, seqs, values, index) -> None:
    """raw (uint8) <- at each stamps[k] (int64) the little-endian float64 time_s and uint32 seqs[k] (int64), and at
    index (int64, one per byte of values) the bytes of values (float64): struct.pack_into("<dI") and the scatter
    raw[index] = values.view(uint8), compiled."""
    t = np.empty(1, np.float64)
    t[0] = time_s
    tb = t.view(np.uint8)
    s = np.empty(1, np.uint32)
    sb = s.view(np.uint8)
    for k in range(stamps.size):
        at = stamps[k]
        s[0] = seqs[k] & 0xFFFFFFFF
        for j in range(8):
            raw[at + j] = tb[j]
        for j in range(4):
            raw[at + 8 + j] = sb[j]
    vb = values.view(np.uint8)
    for i in range(index.size):
        raw[index[i]] = vb[i]


class FrameBlock:
    """The bundle entries of `topics` (pairs of Topic and value count; no text topics), all at one time.

    names: the topics' names in order; values: their values back to back (float64, in each topic's field order);
    view(name) is one topic's slice of it. encode(time_s, seqs) returns the entries of every topic, in order, for sequence numbers
    seqs; frame(k) the k-th frame of the last encode alone.
    """

    __slots__ = ("topics", "names", "values", "_raw", "_bytes", "_slices", "_spans", "_stamps", "_index")

    def __init__(self, topics: Sequence[tuple[Topic, int]]):
        if not topics:
            raise ValueError("a FrameBlock needs at least one topic")
        for t, n in topics:
            if t.text:
                raise ValueError(f"telemetry {t.name}: a text topic cannot be in a FrameBlock")
            t.variable_length(n)             # ValueError on a count this topic cannot have
        self.topics = tuple(t for t, _ in topics)
        self.names = tuple(t.name for t in self.topics)
        raw = bytearray()
        spans, slices, first = [], {}, 0
        for t, n in topics:
            size = HEADER_SIZE + 8 * n
            raw += BUNDLE_LENGTH.pack(size) + HEADER.pack(MAGIC, VERSION, 0, t.schema_id, 0.0, 0, n) + bytes(8 * n)
            spans.append((len(raw) - size, len(raw)))
            slices[t.name] = (first, first + n)
            first += n
        self.values = np.zeros(first, np.float64)
        self._raw = raw
        self._bytes = np.frombuffer(raw, np.uint8)
        self._slices = slices
        self._spans = tuple(spans)
        self._stamps = np.array([a + _STAMP_AT for a, _ in spans], np.int64)
        # where each byte of `values` goes in the buffer: the values of frame k after its header
        self._index = np.concatenate([np.arange(a + HEADER_SIZE, b, dtype=np.int64) for a, b in spans])

    def view(self, name: str) -> np.ndarray:
        """The writable values of topic `name` (float64, in its field order): a slice of `values`."""
        a, b = self._slices[name]
        return self.values[a:b]

    def offset(self, name: str) -> int:
        """Where topic `name`'s values start in `values`."""
        return self._slices[name][0]

    def encode(self, time_s: float, seqs: Sequence[int]) -> bytes:
        """Every topic's bundle entry (uint32 length, frame) at simulated time_s [s] with sequence numbers seqs
        (one per topic, uint32), as FrameWriter.encode and encoding.encode_bundle would lay them out."""
        if not math.isfinite(time_s):
            raise ValueError(f"telemetry block: time must be finite, got {time_s!r}")
        if len(seqs) != len(self._stamps):
            raise ValueError(f"telemetry block: {len(self._stamps)} sequence numbers needed, got {len(seqs)}")
        place(self._bytes, self._stamps, float(time_s), np.array(seqs, np.int64), self.values, self._index)
        return bytes(self._raw)

    def frame(self, k: int) -> bytes:
        """The k-th topic's frame (without its length) as the last encode() left it."""
        a, b = self._spans[k]
        return bytes(self._raw[a:b])
