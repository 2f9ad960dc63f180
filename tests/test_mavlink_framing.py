"""FrameEncoder writes the bytes pymavlink writes: every message of the ardupilotmega dialect, with random
field values (and all-zero ones, for MAVLink 2's payload truncation), in MAVLink 1, MAVLink 2 and signed
MAVLink 2, with the sequence number wrapping."""
from __future__ import annotations

import hashlib
import random
import struct
import types
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink.framing import FrameEncoder, PymavlinkChanged, check_pymavlink

KEY = hashlib.sha256(b"framing test").digest()

_INT_RANGES = {"uint8_t": (0, 2**8 - 1), "int8_t": (-2**7, 2**7 - 1), "uint16_t": (0, 2**16 - 1),
               "int16_t": (-2**15, 2**15 - 1), "uint32_t": (0, 2**32 - 1), "int32_t": (-2**31, 2**31 - 1),
               "uint64_t": (0, 2**64 - 1), "int64_t": (-2**63, 2**63 - 1)}

CLASSES = sorted({cls for cls in mavlink.mavlink_map.values()}, key=lambda c: c.id)


def _value(kind: str, rng: random.Random, zero: bool):
    if zero:
        return 0.0 if kind in ("float", "double") else 0
    if kind in ("float", "double"):
        return rng.uniform(-1e4, 1e4)
    lo, hi = _INT_RANGES[kind.replace("_mavlink_version", "")]
    return rng.randint(lo, hi)


def _message(cls, rng: random.Random, zero: bool):
    args = []
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))      # array_lengths is in wire order
    for name, kind in zip(cls.fieldnames, cls.fieldtypes):
        length = lengths[name]
        if kind == "char":
            n = 0 if zero else rng.randint(0, length or 1)
            args.append(bytes(rng.randint(0x20, 0x7E) for _ in range(n)))
        elif length:
            args.append([_value(kind, rng, zero) for _ in range(length)])
        else:
            args.append(_value(kind, rng, zero))
    return cls(*args), tuple(args)


class _Out:
    def __init__(self):
        self.frames = []

    def write(self, buf):
        self.frames.append(bytes(buf))


def _encoder(signed: bool) -> FrameEncoder:
    ours = FrameEncoder(42, 1)
    if signed:
        shared = mavlink.MAVLinkSigning()
        shared.secret_key, shared.sign_outgoing, shared.link_id, shared.timestamp = KEY, True, 3, 123456789
        ours.signing = shared
    return ours


def _pair(signed: bool):
    out = _Out()
    reference = mavlink.MAVLink(out, 42, 1)
    if signed:
        reference.signing.secret_key = KEY
        reference.signing.sign_outgoing = True
        reference.signing.link_id = 3
        reference.signing.timestamp = 123456789
    return reference, out, _encoder(signed)


@pytest.mark.parametrize("version", ["v1", "v2", "v2-signed"])
def test_every_dialect_message_encodes_exactly_as_pymavlink(version):
    rng = random.Random(7)
    reference, out, ours = _pair(signed=version == "v2-signed")
    from_values = _encoder(signed=version == "v2-signed")      # the streams' path: no message object
    mavlink1 = version == "v1"
    checked = 0
    for cls in CLASSES:
        if mavlink1 and cls.id > 255:
            continue
        for zero in (False, True, False):
            msg, args = _message(cls, rng, zero)
            reference.send(msg, force_mavlink1=mavlink1)
            expected = out.frames.pop()
            assert ours.encode(msg, mavlink1) == expected, f"{cls.msgname} ({version}, zero={zero})"
            assert from_values.encode_values(cls, args, mavlink1) == expected, f"{cls.msgname} from values"
            checked += 1
    assert checked > 3 * 150 and ours.seq == reference.seq       # ~300 classes; seq wrapped past 255
    decoded = mavlink.MAVLink(None)
    if version == "v2-signed":
        decoded.signing.secret_key = KEY
    frame = ours.encode(mavlink.MAVLink_attitude_message(1234, 0.1, -0.2, 3.0, 0.0, 0.0, 0.5), mavlink1)
    msg = decoded.parse_char(frame)
    assert msg.get_type() == "ATTITUDE" and msg.time_boot_ms == 1234 and abs(msg.yaw - 3.0) < 1e-6


def test_values_a_message_cannot_carry_raise_and_do_not_use_a_sequence_number():
    ours = FrameEncoder(1, 1)
    with pytest.raises(struct.error):
        ours.encode(mavlink.MAVLink_heartbeat_message(300, 3, 0, 0, 3, 3))          # type is a uint8
    assert ours.seq == 0
    with pytest.raises(IndexError):
        ours.encode(mavlink.MAVLink_attitude_quaternion_message(0, 1, 0, 0, 0, 0, 0, 0, [0.0, 0.0]))
    assert ours.seq == 0
    ours.encode(mavlink.MAVLink_heartbeat_message(12, 3, 0, 0, 3, 3))
    assert ours.seq == 1
    # values may stop before the fields with defaults (MAVLink 2 extensions), as the constructor's arguments
    ack = (mavlink.MAVLINK_MSG_ID_SET_MODE, 0)
    assert FrameEncoder(1, 1).encode_values(mavlink.MAVLink_command_ack_message, ack) == \
        FrameEncoder(1, 1).encode(mavlink.MAVLink_command_ack_message(*ack))
    with pytest.raises(TypeError):
        ours.encode_values(mavlink.MAVLink_command_ack_message, (1,))         # result has no default
    with pytest.raises(TypeError):
        ours.encode_values(mavlink.MAVLink_heartbeat_message, (12, 3, 0, 0, 3, 3, 9))


def test_streamed_values_of_every_telemetry_builder_make_the_requested_message_frame():
    """The streams send each builder's values without a message object; a REQUEST_MESSAGE builds the
    pymavlink message from the same values. Both must be the same frame, for every builder."""
    from autopilot.mavlink.messages import BUILDERS, build_values
    from sim.sitl import SimulatedVehicle
    v = SimulatedVehicle(eta=[0, 0, 2.0, 0, 0, 0])
    v.run(3.0)
    assert v.set_mode("ALT_HOLD").ok and v.arm().ok
    v.run(1.0)
    made = 0
    for msg_id in BUILDERS:
        built = build_values(msg_id, v.autopilot, v.time_s)
        assert built is not None, msg_id
        cls, values = built
        assert FrameEncoder(1, 1).encode_values(cls, values) == FrameEncoder(1, 1).encode(cls(*values)), cls.msgname
        made += 1
    assert made == len(BUILDERS) == 20


def _pymavlink_with(old: str, new: str) -> types.ModuleType:
    """pymavlink's own ardupilotmega dialect, compiled from its installed source with `old` replaced by `new`:
    what a later pymavlink that moved an internal looks like to framing.py."""
    source = Path(mavlink.__file__).read_text()
    assert old in source
    module = types.ModuleType("ardupilotmega_moved")
    exec(compile(source.replace(old, new), f"{mavlink.__file__} (moved)", "exec"), module.__dict__)
    return module


def test_the_installed_pymavlink_has_what_framing_reads():
    check_pymavlink()                                      # also run when autopilot.mavlink.framing is imported
    assert issubclass(PymavlinkChanged, ImportError)


@pytest.mark.parametrize("old,new,named", [
    ("ordered_fieldnames", "wire_fieldnames", "has no ordered_fieldnames"),      # a class attribute renamed
    ("x25crc", "crc16_x25", "has no x25crc"),                                      # a module attribute renamed
    # pymavlink stops cutting MAVLink 2's trailing zeros: every attribute is there, the bytes differ
    ("while plen > 1 and payload[plen - 1] == nullbyte:", "while False:", "STATUSTEXT as MAVLink 2: FrameEncoder"),
], ids=["class-attribute", "module-attribute", "frame-bytes"])
def test_a_pymavlink_whose_internals_moved_fails_loudly_by_name(old, new, named):
    moved = _pymavlink_with(old, new)
    with pytest.raises(PymavlinkChanged, match=named) as refused:
        check_pymavlink(moved)
    assert "pymavlink 2.4.50" in str(refused.value) and "pyproject.toml" in str(refused.value)
