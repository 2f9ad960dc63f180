"""The fast twin of FrameWriter for a control tick: the frames of several topics at one time in one buffer.

A recorder makes the vehicle send every topic of every tick (the bundle, docs/telemetry.md). Building ~13 frames one
by one (a tuple of Python floats per topic, a struct pack per frame, a length prefix each) cost the vehicle ~150 us
per tick. A FrameBlock instead holds the tick's bundle entries (uint32 length, then the frame exactly as
FrameWriter.encode makes it) in one preallocated buffer whose headers never change: the caller writes the values in
place through numpy views of the buffer (`view`, `table`; unaligned, which numpy handles), and encode() writes each
frame's time and sequence number and returns a copy of the bytes. tests/test_telemetry_block.py holds it equal, byte
for byte, to FrameWriter.encode with encoding.encode_bundle's length prefixes.
"""
from __future__ import annotations

import math
import struct
from typing import Sequence

import numpy as np

from .encoding import HEADER, HEADER_SIZE, MAGIC, VERSION
from .topics import Topic

_LENGTH = struct.Struct("<I")      # the bundle's uint32 length before each frame (encoding.encode_bundle)
_STAMP = struct.Struct("<dI")      # a header's time and sequence number, the only fields that change
_STAMP_AT = 8                      # their offset in the header (encoding.HEADER)


class FrameBlock:
    """The bundle entries of `topics` (pairs of Topic and value count; no text topics), all at one time.

    names: the topics' names in order. view(name) is the writable float64 array of that topic's values; table(names)
    a (k, n) view of k consecutive topics of n values each (the six control loops). encode(time_s, seqs) returns the
    entries of every topic, in order, for sequence numbers seqs; frame(k) the k-th frame of the last encode alone.
    """

    __slots__ = ("topics", "names", "_raw", "_views", "_spans", "_stamps")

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
        spans = []
        for t, n in topics:
            size = HEADER_SIZE + 8 * n
            raw += _LENGTH.pack(size) + HEADER.pack(MAGIC, VERSION, 0, t.schema_id, 0.0, 0, n) + bytes(8 * n)
            spans.append((len(raw) - size, len(raw)))
        self._raw = raw
        self._spans = tuple(spans)
        self._stamps = tuple(a + _STAMP_AT for a, _ in spans)
        self._views = {t.name: np.ndarray((n,), "<f8", raw, a + HEADER_SIZE)
                       for (t, n), (a, _) in zip(topics, spans)}

    def view(self, name: str) -> np.ndarray:
        """The writable values of topic `name` (float64, in its field order), in place in the buffer."""
        return self._views[name]

    def table(self, names: Sequence[str]) -> np.ndarray:
        """A writable (k, n) view of k topics that follow each other in the block and have n values each:
        row i is topic names[i]."""
        first, k = self.names.index(names[0]), len(names)
        n = self._views[names[0]].size
        if tuple(names) != self.names[first:first + k] or any(self._views[m].size != n for m in names):
            raise ValueError(f"table: {list(names)} are not consecutive topics of one size in this block")
        a = self._spans[first][0]
        stride = self._spans[first + 1][0] - a if k > 1 else 0
        return np.ndarray((k, n), "<f8", self._raw, a + HEADER_SIZE, (stride, 8))

    def encode(self, time_s: float, seqs: Sequence[int]) -> bytes:
        """Every topic's bundle entry (uint32 length, frame) at simulated time_s [s] with sequence numbers seqs
        (one per topic, uint32), as FrameWriter.encode and encoding.encode_bundle would lay them out."""
        if not math.isfinite(time_s):
            raise ValueError(f"telemetry block: time must be finite, got {time_s!r}")
        if len(seqs) != len(self._stamps):
            raise ValueError(f"telemetry block: {len(self._stamps)} sequence numbers needed, got {len(seqs)}")
        raw, pack = self._raw, _STAMP.pack_into
        for at, seq in zip(self._stamps, seqs):
            pack(raw, at, time_s, seq & 0xFFFFFFFF)
        return bytes(raw)

    def frame(self, k: int) -> bytes:
        """The k-th topic's frame (without its length) as the last encode() left it."""
        a, b = self._spans[k]
        return bytes(self._raw[a:b])
