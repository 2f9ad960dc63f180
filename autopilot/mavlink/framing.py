"""MAVLink frames from pymavlink messages: the exact bytes pymavlink's `MAVLink.send` writes, in one pass.

pymavlink packs each frame through a header object, several bytearray copies and its CRC class. At the
default streams the vehicle sends about 70 frames per simulated second, so at 200x real time that
packing alone was a fifth of the endpoint's cost. `FrameEncoder` packs from the same definitions each
pymavlink message class carries (its struct, `ordered_fieldnames`, `array_lengths`, `crc_extra`) and
with pymavlink's own CRC (`x25crc`, fastcrc when installed). `encode_values` takes a message as its class
and constructor values, so the telemetry streams build no message object at all. tests/test_mavlink_framing.py
checks both byte for byte against pymavlink for every message of the dialect: MAVLink 1, MAVLink 2, signed.

Frame layout (MAVLink 2): 0xFD, len, incompat_flags, compat_flags, seq, sysid, compid, msgid (24 bit LE),
payload with trailing zeros cut (at least one byte kept), CRC-16/MCRF4XX over everything after the magic
plus the message's CRC extra; when signing, link id, 48-bit timestamp and the first 6 bytes of
SHA-256(key + frame so far). MAVLink 1: 0xFE, len, seq, sysid, compid, msgid (8 bit), full payload, CRC.

Those pymavlink internals are not its public API. pyproject.toml bounds pymavlink to the series the tests ran
against (2.4.x; 2.4.50), and check_pymavlink() runs at import: a pymavlink whose internals moved raises
PymavlinkChanged naming what moved, instead of the endpoint sending frames no ground station can read.
"""
from __future__ import annotations

import hashlib
import inspect
import struct
from operator import attrgetter, itemgetter

from pymavlink.dialects.v20 import ardupilotmega as mavlink

_HEADER_V2 = struct.Struct("<BBBBBBBHB")
_HEADER_V1 = struct.Struct("<BBBBBB")
_CRC = struct.Struct("<H")
_SIGNATURE_PREFIX = struct.Struct("<BQ")      # link id, timestamp; only 1 + 6 bytes go on the wire


class _Layout:
    """How one message class goes on the wire: its id, CRC extra, how to read a message's field values
    (declaration order, as its constructor takes them) and how to pack such values into a payload."""

    __slots__ = ("msg_id", "crc_extra", "values_of", "payload", "defaults")

    def __init__(self, cls):
        self.msg_id = cls.id
        self.crc_extra = bytes([cls.crc_extra])
        # The constructor's defaults, one per field (MAVLink 2 extension fields default to 0): values may
        # stop before them.
        params = list(inspect.signature(cls.__init__).parameters.values())[1:]
        self.defaults = [p.default for p in params]
        # pymavlink's lists: fieldnames and fieldtypes in declaration order, ordered_fieldnames and
        # array_lengths in wire order. Char arrays go out as their raw bytes (pymavlink keeps them in
        # _<name>_raw, as given to the constructor); other arrays are flattened element by element, as
        # pymavlink's generated pack() does.
        raw = [f"_{name}_raw" if kind == "char" else name for name, kind in zip(cls.fieldnames, cls.fieldtypes)]
        self.values_of = attrgetter(*raw) if len(raw) > 1 else (lambda msg, get=attrgetter(raw[0]): (get(msg),))
        wire = [cls.fieldnames.index(name) for name in cls.ordered_fieldnames]
        lengths = [0 if cls.fieldtypes[i] == "char" else length for i, length in zip(wire, cls.array_lengths)]
        pack = cls.unpacker.pack
        if not any(lengths) and len(wire) > 1:
            in_wire_order = itemgetter(*wire)
            self.payload = lambda values: pack(*in_wire_order(values))
        else:
            def payload(values):
                out = []
                for i, length in zip(wire, lengths):
                    value = values[i]
                    if length:
                        if len(value) < length:
                            raise IndexError(f"{cls.msgname}: array shorter than {length}")
                        out.extend(value[:length])
                    else:
                        out.append(value)
                return pack(*out)
            self.payload = payload


_LAYOUTS: dict[type, _Layout] = {}


def _complete(layout: _Layout, cls, values: tuple) -> tuple:
    """values padded with the constructor's defaults; TypeError where the constructor would raise one."""
    missing = layout.defaults[len(values):]
    if len(values) > len(layout.defaults) or any(d is inspect.Parameter.empty for d in missing):
        raise TypeError(f"{cls.msgname}: {len(values)} values for {len(layout.defaults)} fields")
    return tuple(values) + tuple(missing)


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
        """One frame of a pymavlink message; struct.error / IndexError / TypeError for values the message
        cannot carry, in which case the sequence number is not used up."""
        layout = _layout(type(msg))
        return self._frame(layout, layout.payload(layout.values_of(msg)), mavlink1)

    def encode_values(self, cls, values: tuple, mavlink1: bool = False) -> bytes:
        """The frame encode(cls(*values)) would give, without building the message object (the telemetry
        streams' path): values in the order of cls's constructor, the trailing ones with defaults optional."""
        layout = _layout(cls)
        if len(values) != len(layout.defaults):
            values = _complete(layout, cls, values)
        return self._frame(layout, layout.payload(values), mavlink1)

    def _frame(self, layout: _Layout, payload: bytes, mavlink1: bool) -> bytes:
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


# ----- what this module relies on, checked at import --------------------------------------------------------
class PymavlinkChanged(ImportError):
    """The installed pymavlink no longer has the internals FrameEncoder packs from (see the module docstring)."""


# What _Layout reads of every message class and _crc / FrameEncoder of the dialect module.
_CLASS_NEEDS = ("id", "msgname", "crc_extra", "fieldnames", "fieldtypes", "ordered_fieldnames", "array_lengths",
                "unpacker")
_MODULE_NEEDS = ("MAVLink", "MAVLinkSigning", "mavlink_map", "x25crc", "PROTOCOL_MARKER_V1", "PROTOCOL_MARKER_V2",
                 "MAVLINK_IFLAG_SIGNED")


def _probes(dialect) -> list:
    """Known messages covering what the layouts handle: plain fields, a char array with MAVLink 2 extensions
    (STATUSTEXT), a float array (ATTITUDE_TARGET) and trailing zeros to truncate (PARAM_VALUE)."""
    return [dialect.MAVLink_heartbeat_message(12, 3, 0x81, 19, 4, 3),
            dialect.MAVLink_statustext_message(6, b"framing check", 7, 0),
            dialect.MAVLink_attitude_target_message(1234, 0x07, [1.0, 0.0, 0.0, 0.0], 0.1, -0.2, 0.3, 0.5),
            dialect.MAVLink_param_value_message(b"FS_GCS_TIMEOUT", 5.0, 9, 123, 0)]


def _advice() -> str:
    """What to do about a changed pymavlink, naming its version: looked up only when a check fails (importlib.metadata
    was 25 ms of every rov-vehicle start)."""
    from importlib import metadata
    try:
        version = metadata.version("pymavlink")
    except metadata.PackageNotFoundError:
        version = "(unknown version)"
    return (f"autopilot/mavlink/framing.py packs frames from pymavlink internals and was tested against "
            f"pymavlink 2.4.50; this is pymavlink {version}: install the version pyproject.toml allows")


def check_pymavlink(dialect=mavlink) -> None:
    """Raise PymavlinkChanged, naming the internal, when `dialect` (pymavlink's ardupilotmega module) lacks an
    attribute this module reads or a known frame does not come out byte for byte as pymavlink's MAVLink.send
    writes it (MAVLink 1, 2 and signed 2). A few milliseconds."""
    missing = [name for name in _MODULE_NEEDS if not hasattr(dialect, name)]
    if missing:
        raise PymavlinkChanged(f"{dialect.__name__} has no {', '.join(missing)}; {_advice()}")
    for cls in dict.fromkeys(dialect.mavlink_map.values()):
        missing = [name for name in _CLASS_NEEDS if not hasattr(cls, name)]
        if missing:
            raise PymavlinkChanged(f"{dialect.__name__}.{cls.__name__} has no {', '.join(missing)}; {_advice()}")
    key = hashlib.sha256(b"framing check").digest()
    for mavlink1, signed in ((True, False), (False, False), (False, True)):
        frames = []
        theirs = dialect.MAVLink(type("_Out", (), {"write": lambda self, buf: frames.append(bytes(buf))})(), 42, 1)
        ours = FrameEncoder(42, 1, dialect.MAVLinkSigning() if signed else None)
        for side in ((theirs.signing, ours.signing) if signed else ()):
            side.secret_key, side.sign_outgoing, side.link_id, side.timestamp = key, True, 3, 123456789
        for msg in _probes(dialect):
            kind = f"{msg.msgname} as MAVLink {'1' if mavlink1 else '2 signed' if signed else '2'}"
            try:
                theirs.send(msg, force_mavlink1=mavlink1)
                frame = ours.encode(msg, mavlink1)
            except (AttributeError, IndexError, KeyError, TypeError, ValueError, struct.error) as exc:
                raise PymavlinkChanged(f"packing {kind} failed ({type(exc).__name__}: {exc}); {_advice()}") from exc
            if frame != frames[-1]:
                raise PymavlinkChanged(f"{kind}: FrameEncoder wrote {frame.hex()}, pymavlink's MAVLink.send "
                                       f"{frames[-1].hex()}; {_advice()}")


check_pymavlink()
