"""MAVLink frames from pymavlink messages: the exact bytes pymavlink's `MAVLink.send` writes, in one pass.

pymavlink packs each frame through a header object, several bytearray copies and its CRC class. At the
default streams the vehicle sends about 70 frames per simulated second, so at 200x real time that
packing alone was a fifth of the endpoint's cost. `FrameEncoder` packs from the same definitions each
pymavlink message class carries (its struct, `ordered_fieldnames`, `array_lengths`, `crc_extra`) and
with pymavlink's own CRC (`x25crc`, fastcrc when installed). tests/test_mavlink_framing.py checks it byte
for byte against pymavlink for every message of the dialect: MAVLink 1, MAVLink 2, signed.

Frame layout (MAVLink 2): 0xFD, len, incompat_flags, compat_flags, seq, sysid, compid, msgid (24 bit LE),
payload with trailing zeros cut (at least one byte kept), CRC-16/MCRF4XX over everything after the magic
plus the message's CRC extra; when signing, link id, 48-bit timestamp and the first 6 bytes of
SHA-256(key + frame so far). MAVLink 1: 0xFE, len, seq, sysid, compid, msgid (8 bit), full payload, CRC.
"""
from __future__ import annotations

import hashlib
import struct
from operator import attrgetter

from pymavlink.dialects.v20 import ardupilotmega as mavlink

_HEADER_V2 = struct.Struct("<BBBBBBBHB")
_HEADER_V1 = struct.Struct("<BBBBBB")
_CRC = struct.Struct("<H")
_SIGNATURE_PREFIX = struct.Struct("<BQ")      # link id, timestamp; only 1 + 6 bytes go on the wire


class _Layout:
    """How one message class goes on the wire: its id, CRC extra and a payload packer."""

    __slots__ = ("msg_id", "crc_extra", "payload")

    def __init__(self, cls):
        self.msg_id = cls.id
        self.crc_extra = bytes([cls.crc_extra])
        names, lengths = [], []
        # pymavlink's lists: ordered_fieldnames and array_lengths in wire order, fieldtypes in declaration order.
        for name, length in zip(cls.ordered_fieldnames, cls.array_lengths):
            kind = cls.fieldtypes[cls.fieldnames.index(name)]
            # char arrays go out as their raw bytes (pymavlink keeps them in _<name>_raw); other arrays
            # are flattened element by element, as pymavlink's generated pack() does.
            names.append(f"_{name}_raw" if kind == "char" else name)
            lengths.append(0 if kind == "char" else length)
        pack = cls.unpacker.pack
        if not any(lengths) and len(names) > 1:
            get = attrgetter(*names)
            self.payload = lambda msg: pack(*get(msg))
        else:
            getters = [attrgetter(name) for name in names]

            def payload(msg):
                values = []
                for get, length in zip(getters, lengths):
                    value = get(msg)
                    if length:
                        if len(value) < length:
                            raise IndexError(f"{type(msg).__name__}: array shorter than {length}")
                        values.extend(value[:length])
                    else:
                        values.append(value)
                return pack(*values)
            self.payload = payload


_LAYOUTS: dict[type, _Layout] = {}


def _layout(cls) -> _Layout:
    layout = _LAYOUTS.get(cls)
    if layout is None:
        layout = _LAYOUTS[cls] = _Layout(cls)
    return layout


_mcrf4xx = getattr(mavlink, "mcrf4xx", None)    # fastcrc, as pymavlink's x25crc uses when it is installed
if _mcrf4xx is not None:

    def _crc(frame_after_magic: bytes, crc_extra: bytes) -> bytes:
        return _CRC.pack(_mcrf4xx(frame_after_magic + crc_extra, 0xFFFF))
else:
    def _crc(frame_after_magic: bytes, crc_extra: bytes) -> bytes:
        crc = mavlink.x25crc(frame_after_magic)
        crc.accumulate(crc_extra)
        return _CRC.pack(crc.crc)


class FrameEncoder:
    """Packs messages for one peer: our system and component ids, its own sequence numbers, and the
    shared signing state (pymavlink's MAVLinkSigning; None or sign_outgoing False means unsigned)."""

    def __init__(self, system: int, component: int, signing=None):
        self.system = system
        self.component = component
        self.signing = signing
        self.seq = 0

    def encode(self, msg, mavlink1: bool = False) -> bytes:
        """One frame; struct.error / IndexError / TypeError for values the message cannot carry, in
        which case the sequence number is not used up."""
        layout = _layout(type(msg))
        payload = layout.payload(msg)
        seq = self.seq
        if mavlink1:
            frame = _HEADER_V1.pack(mavlink.PROTOCOL_MARKER_V1, len(payload), seq, self.system,
                                    self.component, layout.msg_id) + payload
            frame += _crc(frame[1:], layout.crc_extra)
        else:
            payload = payload.rstrip(b"\x00") or payload[:1]      # MAVLink 2 payload truncation
            signing = self.signing
            signed = signing is not None and signing.sign_outgoing
            frame = _HEADER_V2.pack(mavlink.PROTOCOL_MARKER_V2, len(payload),
                                    mavlink.MAVLINK_IFLAG_SIGNED if signed else 0, 0, seq, self.system,
                                    self.component, layout.msg_id & 0xFFFF, layout.msg_id >> 16) + payload
            frame += _crc(frame[1:], layout.crc_extra)
            if signed:
                frame += _SIGNATURE_PREFIX.pack(signing.link_id, signing.timestamp)[:7]
                frame += hashlib.sha256(signing.secret_key + frame).digest()[:6]
                signing.timestamp += 1
        self.seq = (seq + 1) & 0xFF
        return frame
