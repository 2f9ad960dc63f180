"""MAVFTP (FILE_TRANSFER_PROTOCOL) serving one read-only file: ArduPilot's `@PARAM/param.pck`.

MAVProxy fetches parameters over MAVFTP first and falls back to PARAM_REQUEST_LIST only after about 11 s
unless the vehicle answers at once. We serve the packed parameter file as ArduPilot's
AP_Filesystem_Param does, and NAK everything else immediately (FileNotFound, or UnknownCommand for
writes, directory listings and the rest), so no client ever waits on a timeout.

Packet layout (https://mavlink.io/en/services/ftp.html): a 12-byte header
(seq u16, session u8, opcode u8, size u8, req_opcode u8, burst_complete u8, padding u8, offset u32)
and up to 239 bytes of data, inside FILE_TRANSFER_PROTOCOL.payload[251].

param.pck (AP_Filesystem_Param.cpp): header (magic u16 0x671b, or 0x671c with defaults; count u16;
total u16), then one entry per parameter: a type byte (low nibble 1 int8, 2 int16, 3 int32, 4 float;
high nibble flags, bit 0 "default follows"), a length byte (high nibble name_len - 1, low nibble the
number of leading characters shared with the previous name), the name's new characters, the value and,
with defaults and when it differs, the default.
"""
from __future__ import annotations

import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink

OP_TERMINATE_SESSION = 1
OP_RESET_SESSIONS = 2
OP_OPEN_FILE_RO = 4
OP_READ_FILE = 5
OP_BURST_READ_FILE = 15
OP_ACK = 128
OP_NAK = 129

ERR_FAIL = 1
ERR_INVALID_DATA_SIZE = 3
ERR_INVALID_SESSION = 4
ERR_EOF = 6
ERR_UNKNOWN_COMMAND = 7
ERR_FILE_NOT_FOUND = 10

HEADER = struct.Struct("<HBBBBBBI")
MAX_DATA = 239
MAX_SESSIONS = 4
BURST_PACKETS_PER_REQUEST = 32   # bounded work per request; the client asks again for the rest

PCK_MAGIC = 0x671B
PCK_MAGIC_DEFAULTS = 0x671C
PARAM_FILE = "@PARAM/param.pck"

# MAV_PARAM_TYPE -> (param.pck type code, struct format)
_PCK_TYPES = {
    mavlink.MAV_PARAM_TYPE_INT8: (1, "<b"),
    mavlink.MAV_PARAM_TYPE_INT16: (2, "<h"),
    mavlink.MAV_PARAM_TYPE_INT32: (3, "<i"),
    mavlink.MAV_PARAM_TYPE_REAL32: (4, "<f"),
}


def encode_param_pck(entries, with_defaults: bool = False) -> bytes:
    """Pack [(name, value, mav_param_type, default)] as ArduPilot's param.pck."""
    out = bytearray(struct.pack("<HHH", PCK_MAGIC_DEFAULTS if with_defaults else PCK_MAGIC,
                                len(entries), len(entries)))
    last = b""
    for name, value, ptype, default in entries:
        code, fmt = _PCK_TYPES[int(ptype)]
        raw = name.encode("ascii")
        common = 0
        while common < min(len(raw) - 1, len(last), 15) and raw[common] == last[common]:
            common += 1
        suffix = raw[common:]
        has_default = with_defaults and default != value
        out.append(code | (0x10 if has_default else 0))
        out.append(((len(suffix) - 1) << 4) | common)
        out += suffix
        out += struct.pack(fmt, value)
        if has_default:
            out += struct.pack(fmt, default)
        last = raw
    return bytes(out)


def param_entries(params) -> list:
    """(name, value, type, default) for every parameter of a Params store, in index order."""
    out = []
    for name in params.names():
        d = params.definition(name)
        out.append((name, params[name], int(d.type), d.default))
    return out


class FtpServer:
    """Answers FILE_TRANSFER_PROTOCOL requests. `handle(msg, params) -> [payload bytes, ...]`.

    Each reply payload goes back in a FILE_TRANSFER_PROTOCOL addressed to the requester; the caller
    (the endpoint) does the addressing. Sessions hold a snapshot of the file taken when it was opened.
    """

    def __init__(self):
        self._sessions: dict[int, bytes] = {}

    def handle(self, payload: bytes | list, params) -> list[bytes]:
        data = bytes(payload)
        if len(data) < HEADER.size:
            return []
        seq, session, opcode, size, _req, _burst, _pad, offset = HEADER.unpack_from(data)
        body = data[HEADER.size:HEADER.size + min(size, MAX_DATA)]
        reply_seq = (seq + 1) & 0xFFFF

        def ack(data_out: bytes = b"", off: int = offset, burst_complete: int = 0, seq_out: int = reply_seq):
            return HEADER.pack(seq_out, session, OP_ACK, len(data_out), opcode, burst_complete, 0, off) + data_out

        def nak(error: int):
            return HEADER.pack(reply_seq, session, OP_NAK, 1, opcode, 1 if opcode == OP_BURST_READ_FILE else 0,
                               0, offset) + bytes([error])

        if opcode == OP_OPEN_FILE_RO:
            path = body.split(b"\x00", 1)[0].decode("ascii", errors="replace")
            base, _, query = path.partition("?")
            if base != PARAM_FILE or params is None:
                return [nak(ERR_FILE_NOT_FOUND)]
            if len(self._sessions) >= MAX_SESSIONS and session not in self._sessions:
                self._sessions.pop(next(iter(self._sessions)))
            content = encode_param_pck(param_entries(params), with_defaults="withdefaults=1" in query)
            self._sessions[session] = content
            return [ack(struct.pack("<I", len(content)), off=0)]
        if opcode == OP_TERMINATE_SESSION:
            self._sessions.pop(session, None)
            return [ack()]
        if opcode == OP_RESET_SESSIONS:
            self._sessions.clear()
            return [ack()]
        if opcode in (OP_READ_FILE, OP_BURST_READ_FILE):
            content = self._sessions.get(session)
            if content is None:
                return [nak(ERR_INVALID_SESSION)]
            if offset >= len(content):
                return [nak(ERR_EOF)]
            chunk = max(1, min(size or MAX_DATA, MAX_DATA))
            if opcode == OP_READ_FILE:
                return [ack(content[offset:offset + chunk])]
            replies = []
            off = offset
            for i in range(BURST_PACKETS_PER_REQUEST):
                part = content[off:off + chunk]
                end = off + len(part) >= len(content)
                last = end or i == BURST_PACKETS_PER_REQUEST - 1
                replies.append(ack(part, off=off, burst_complete=1 if last else 0,
                                   seq_out=(reply_seq + i) & 0xFFFF))
                off += len(part)
                if last:
                    break
            if off >= len(content) and len(content) % chunk == 0:
                # The last packet was full, so a client cannot tell it was the end: say EOF.
                replies.append(HEADER.pack((reply_seq + len(replies)) & 0xFFFF, session, OP_NAK, 1,
                                           opcode, 1, 0, off) + bytes([ERR_EOF]))
            return replies
        return [nak(ERR_UNKNOWN_COMMAND)]
