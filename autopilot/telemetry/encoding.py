"""The telemetry wire format (version 1): a fixed little-endian header, float64 values, optional UTF-8 text.

    offset size type     field
    0      4    bytes    magic b"ROVT"
    4      1    uint8    version (VERSION); a decoder refuses any other
    5      1    uint8    flags: bit 0 set = a UTF-8 text follows the values; other bits 0
    6      2    uint16   schema id (topics.Topic.schema_id): which field table the values follow
    8      8    float64  time: simulated seconds (for sensor topics, the sample's time)
    16     4    uint32   sequence: frames sent on this key so far (wraps at 2**32); a gap means loss
    20     4    uint32   n_values: number of float64 values that follow
    24     8*n  float64  the values, in the topic's field order
    24+8n  rest utf-8    text (only when flags bit 0 is set)

The values start at offset 24, a multiple of 8, so `numpy.frombuffer(payload, '<f8', n, 24)` reads
them in place. `docs/telemetry.md` states the same layout for decoders in other languages.
"""
from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .topics import BY_SCHEMA_ID, VARIABLE, Topic

MAGIC = b"ROVT"
VERSION = 1
HEADER = struct.Struct("<4sBBHdII")
HEADER_SIZE = HEADER.size  # 24
FLAG_TEXT = 0x01
_F64 = np.dtype("<f8")


class TelemetryFormatError(ValueError):
    """A payload that is not a well-formed telemetry frame of this version."""


class VersionMismatchError(TelemetryFormatError):
    """A frame of another wire-format version: refused rather than misread."""


class FrameWriter:
    """Encodes the frames of one topic with one struct.Struct of header and values (re-made only if N changes).

    encode() is one C-level pack into a new immutable bytes, the only allocation per frame (packing the
    header and values together costs about a third of filling a buffer through numpy, and a vehicle at
    --speedup max encodes tens of thousands of frames a second). Bad input raises ValueError and leaves
    nothing half-sent.
    """

    __slots__ = ("topic", "_struct", "_n", "_flags")

    def __init__(self, topic: Topic):
        self.topic = topic
        self._flags = FLAG_TEXT if topic.text else 0
        self._n = -1
        self._resize(topic.fixed_size)

    def _resize(self, n: int) -> None:
        self._struct = struct.Struct(f"{HEADER.format}{n}d")
        self._n = n

    def encode(self, time_s: float, seq: int, values: Sequence[float], text: str | None = None) -> bytes:
        """One frame: time_s [s, simulated], seq (uint32), values flat in field order, text for text topics."""
        t = self.topic
        n = len(values)
        if n != self._n:
            t.variable_length(n)  # raises ValueError on a count this topic cannot have
            self._resize(n)
        if not math.isfinite(time_s):
            raise ValueError(f"telemetry {t.name}: time must be finite, got {time_s!r}")
        if t.text != (text is not None):
            raise ValueError(f"telemetry {t.name}: {'a text is required' if t.text else 'takes no text'}")
        try:
            payload = self._struct.pack(MAGIC, VERSION, self._flags, t.schema_id, time_s, seq & 0xFFFFFFFF, n,
                                        *values)
        except (TypeError, ValueError, struct.error) as e:
            raise ValueError(f"telemetry {t.name}: values must be {n} numbers: {e}") from None
        if text is None:
            return payload
        return payload + text.encode("utf-8")


@dataclass(frozen=True, slots=True)
class Frame:
    """A decoded frame: header fields, the raw values (read-only float64 array) and the text ('' if none)."""
    version: int
    schema_id: int
    time_s: float
    seq: int
    values: np.ndarray
    text: str

    @property
    def topic(self) -> Topic:
        return BY_SCHEMA_ID[self.schema_id]

    def fields(self) -> dict[str, object]:
        """The values split into the topic's named fields: float/int/bool for size 1, arrays otherwise;
        text topics add 'text'."""
        out = split_fields(self.topic, self.values)
        if self.topic.text:
            out["text"] = self.text
        return out


def decode(payload: bytes | bytearray | memoryview) -> Frame:
    """Parse one frame; TelemetryFormatError (VersionMismatchError for another version) when malformed."""
    payload = bytes(payload)
    if len(payload) < HEADER_SIZE:
        raise TelemetryFormatError(f"telemetry frame too short: {len(payload)} bytes, header is {HEADER_SIZE}")
    magic, version, flags, schema_id, time_s, seq, n = HEADER.unpack_from(payload)
    if magic != MAGIC:
        raise TelemetryFormatError(f"not a telemetry frame: magic {magic!r}, expected {MAGIC!r}")
    if version != VERSION:
        raise VersionMismatchError(f"telemetry frame version {version}, this decoder reads version {VERSION}")
    topic = BY_SCHEMA_ID.get(schema_id)
    if topic is None:
        raise TelemetryFormatError(f"unknown telemetry schema id {schema_id}")
    end = HEADER_SIZE + 8 * n
    if len(payload) < end or (not flags & FLAG_TEXT and len(payload) != end):
        raise TelemetryFormatError(f"telemetry {topic.name}: {len(payload)} bytes do not hold {n} values")
    try:
        topic.variable_length(n)
        text = payload[end:].decode("utf-8") if flags & FLAG_TEXT else ""
    except (ValueError, UnicodeDecodeError) as e:
        raise TelemetryFormatError(str(e)) from None
    return Frame(version, schema_id, time_s, seq, np.frombuffer(payload, _F64, n, HEADER_SIZE), text)


_CAST = {"float": float, "int": lambda v: int(v) if math.isfinite(v) else v, "bool": lambda v: bool(v)}


def split_fields(topic: Topic, values: np.ndarray) -> dict[str, object]:
    """Name the values of one frame by the topic's field table."""
    n_var = topic.variable_length(len(values))
    out: dict[str, object] = {}
    i = 0
    for f in topic.fields:
        size = n_var if f.size == VARIABLE else f.size
        out[f.name] = _CAST[f.kind](values[i]) if f.size == 1 else values[i:i + size]
        i += size
    return out


# The bundle (docs/telemetry.md): several frames in one zenoh sample, so a tool that wants every topic costs the
# vehicle one put per bundle instead of one per frame. Little-endian: magic b"ROVB", version uint8
# (BUNDLE_VERSION), 3 bytes 0, uint32 count; then per frame a uint32 byte length and the frame as above.
BUNDLE_MAGIC = b"ROVB"
BUNDLE_VERSION = 1
BUNDLE_HEADER = struct.Struct("<4sB3xI")
BUNDLE_LENGTH = struct.Struct("<I")     # before each bundled frame: its length in bytes


def bundle_header(count: int) -> bytes:
    """The header of a bundle of `count` frames."""
    return BUNDLE_HEADER.pack(BUNDLE_MAGIC, BUNDLE_VERSION, count)


def encode_bundle(frames: Sequence[bytes]) -> bytes:
    """One bundle payload of complete frames (encode() outputs), in the order given."""
    parts = [bundle_header(len(frames))]
    for frame in frames:
        parts += (BUNDLE_LENGTH.pack(len(frame)), frame)
    return b"".join(parts)


def split_bundle(payload: bytes | bytearray | memoryview) -> list[bytes]:
    """The frames of a bundle payload; TelemetryFormatError when it is not a well-formed version-1 bundle."""
    data = bytes(payload)
    if len(data) < BUNDLE_HEADER.size:
        raise TelemetryFormatError(f"bundle of {len(data)} bytes, shorter than its {BUNDLE_HEADER.size}-byte header")
    magic, version, count = BUNDLE_HEADER.unpack_from(data)
    if magic != BUNDLE_MAGIC:
        raise TelemetryFormatError(f"bad bundle magic {magic!r}, expected {BUNDLE_MAGIC!r}")
    if version != BUNDLE_VERSION:
        raise VersionMismatchError(f"bundle version {version}, this decoder reads version {BUNDLE_VERSION}")
    frames, at = [], BUNDLE_HEADER.size
    for _ in range(count):
        if at + BUNDLE_LENGTH.size > len(data):
            raise TelemetryFormatError(f"bundle truncated: {len(frames)} of {count} frames")
        (n,), at = BUNDLE_LENGTH.unpack_from(data, at), at + BUNDLE_LENGTH.size
        if at + n > len(data):
            raise TelemetryFormatError(f"bundle truncated: {len(frames)} of {count} frames")
        frames.append(data[at:at + n])
        at += n
    if at != len(data):
        raise TelemetryFormatError(f"bundle of {count} frames has {len(data) - at} bytes left over")
    return frames
