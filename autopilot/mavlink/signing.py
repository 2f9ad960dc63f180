"""MAVLink 2 message signing: the key file, the signing clock, and the one signing state the links share.

A key file holds 32 raw bytes, 64 hexadecimal characters, or a passphrase (hashed with SHA-256 as
MAVProxy's `signing setup PASSPHRASE` does). With a key, every frame we send is signed (pymavlink's
MAVLinkSigning packs the signature). Incoming signed frames are checked here, hash first and then the
timestamp, so a forged frame cannot poison the replay state (which pymavlink's own check would let it do):
a timestamp must be newer than the last one of its stream (link id, system, component), and a new stream
may lag our clock by at most SIGNING_NEW_STREAM_WINDOW. link.py drops and counts what fails.
"""
from __future__ import annotations

import hashlib
import os
import time
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

# MAVLink 2 signing: timestamps count 10 us units since 2015-01-01 00:00 UTC (MAVLink signing spec).
SIGNING_EPOCH_S = 1420070400
SIGNING_TICKS_PER_S = 100_000
SIGNING_NEW_STREAM_WINDOW = 60 * SIGNING_TICKS_PER_S   # a new stream may lag our clock by one minute


def key_from_bytes(data: bytes) -> bytes:
    """A 32-byte signing key from the contents of a key file.

    Accepted forms: 32 raw bytes; 64 hexadecimal characters; otherwise a passphrase (one line), hashed
    with SHA-256 as MAVProxy's `signing setup PASSPHRASE` does, so the same passphrase works on both ends.
    """
    if len(data) == 32 and any(b < 0x20 or b > 0x7E for b in data):
        return bytes(data)
    try:
        text = bytes(data).decode("utf-8").strip()
    except UnicodeDecodeError:
        raise ValueError("signing key: not 32 raw bytes, 64 hex characters or a text passphrase") from None
    if not text:
        raise ValueError("signing key: empty")
    if len(text) == 64:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode("utf-8")).digest()


def load_signing_key(path: str | os.PathLike) -> bytes:
    """Read a signing key file (see key_from_bytes); ValueError names the file."""
    try:
        return key_from_bytes(Path(path).read_bytes())
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def signing_now() -> int:
    """The current MAVLink signing timestamp (wall clock, 10 us ticks since 2015)."""
    return int((max(time.time(), SIGNING_EPOCH_S) - SIGNING_EPOCH_S) * SIGNING_TICKS_PER_S)


# (link id, system, component) streams remembered for the replay check; spoofed system ids evict the stalest.
MAX_SIGNING_STREAMS = 64


class Signing:
    """MAVLink 2 signing state shared by every link and peer (like ArduPilot's one signing_streams table).

    outgoing: pymavlink's signing state used to sign every frame we pack.
    verify(frame) checks an incoming signed frame: "good", "bad" (hash mismatch) or "replay".
    """

    def __init__(self, key: bytes, link_id: int = 0):
        if not isinstance(key, (bytes, bytearray)) or len(key) != 32:
            raise ValueError("signing key must be 32 bytes")
        self.key = bytes(key)
        self.outgoing = mavlink.MAVLinkSigning()
        self.outgoing.secret_key = self.key
        self.outgoing.sign_outgoing = True
        self.outgoing.link_id = link_id
        self.outgoing.timestamp = signing_now()
        self._streams: dict[tuple[int, int, int], int] = {}
        self._forgotten_up_to = -1      # the newest timestamp of a stream forgotten to stay within the cap

    def verify(self, frame: bytes | bytearray) -> str:
        """Check a complete signed MAVLink 2 frame (header .. signature)."""
        if len(frame) < 10 + 2 + 13:
            return "bad"
        digest = hashlib.sha256(self.key + bytes(frame[:-6])).digest()[:6]
        if digest != bytes(frame[-6:]):
            return "bad"
        link_id = frame[-13]
        timestamp = int.from_bytes(frame[-12:-6], "little")
        stream = (link_id, frame[5], frame[6])
        last = self._streams.get(stream)
        now = max(self.outgoing.timestamp, signing_now())
        if last is not None and timestamp <= last:
            return "replay"
        if last is None and (timestamp + SIGNING_NEW_STREAM_WINDOW < now or timestamp <= self._forgotten_up_to):
            return "replay"
        self._streams.pop(stream, None)          # re-inserted last: the dict is ordered by last heard
        self._streams[stream] = timestamp
        if len(self._streams) > MAX_SIGNING_STREAMS:
            # Forget the stalest stream, but keep its last timestamp as a floor for every new stream, so
            # none of its frames can be replayed (ArduPilot instead refuses new streams once full).
            self._forgotten_up_to = max(self._forgotten_up_to, self._streams.pop(next(iter(self._streams))))
        # Our next timestamp is never behind a good one we heard (MAVLink signing spec).
        self.outgoing.timestamp = max(now, timestamp)
        return "good"
