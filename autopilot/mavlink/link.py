"""MAVLink links: what the three kinds (udp_link.py: udpout, udpin; tcp_link.py: tcpin) share, one parser per
ground station; links.py opens one from its URL.

A *link* is one socket the vehicle was told to use (`udpout:127.0.0.1:14550`, `udpin:0.0.0.0:14551`,
`tcpin:127.0.0.1:5760`). A *peer* is one ground station heard on a link (one UDP source address or one
TCP connection). Each peer has its own parser, its own sequence numbers and speaks its own protocol
version: MAVLink 2 by default, MAVLink 1 to a peer whose last frame was MAVLink 1 (like ArduPilot, which
answers a channel in the version it hears). Frames are parsed by pymavlink and packed by `FrameEncoder`
(framing.py, byte-identical to pymavlink's packer).

Between `hold()` and `flush()` a link queues what it sends and then writes it out in as few writes as it
can: one UDP datagram per peer for each DATAGRAM_MAX bytes of whole frames (as ArduPilot's SITL and
telemetry radios do; pymavlink, MAVProxy, MAVSDK and QGroundControl parse every frame of a datagram), and
one send() per TCP peer. The endpoint holds its links for the length of one poll, so the telemetry of one
control tick costs one system call instead of one per message. Outside hold/flush every frame is written
at once.

Everything here is non-blocking and bounded: `receive(budget)` handles at most `budget` frames per call;
what a flooding peer sends beyond that waits in (or overflows) the kernel's socket buffer, so a flood
cannot stall the control loop. Per wall second, `receive_budget` (receive_budget.py, MAV_RX_PEER_MAX) parses
only so many frames from sources that send more than a ground station does; their other datagrams are read
and dropped unparsed (`LinkStats.throttled`), so a flood cannot take the vehicle's CPU either. Malformed
frames, bad CRCs, unknown message ids and bad signatures are counted in `LinkStats` and dropped.

Signing (MAVLink 2 message signing, signing.py): with a key, every frame we send is signed; incoming
signed frames are checked by the shared `Signing` state (hash first, then the timestamp). Frames whose
signature is wrong, or whose timestamp is not newer than the last one of its stream (link id, system,
component), are dropped and counted. Unsigned frames are delivered marked `trusted=False`; the endpoint
decides what an untrusted frame may do.
"""
from __future__ import annotations

import struct
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink.framing import FrameEncoder
from autopilot.mavlink.receive_budget import ReceiveBudget, SourceBucket
from autopilot.mavlink.signing import Signing

SCHEMES = ("udpout", "udpin", "tcpin")
MAX_PEERS_PER_LINK = 16          # a spoofing flood of source addresses evicts the stalest peer without standing


@dataclass
class LinkStats:
    """What a link has seen since it opened. datagrams and bytes_in count what was read, the rest count
    frames: sent, dropped_frames (socket or TCP queue full, peer forgotten while its frames were queued) and
    send_errors (the message could not be packed, or the write failed) whether a frame went alone or in a
    held datagram. throttled counts datagrams read and dropped unparsed, and TCP reads put off, because
    their source was over its receive budget (MAV_RX_PEER_MAX, receive_budget.py)."""
    datagrams: int = 0
    bytes_in: int = 0
    messages: int = 0
    bad_frames: int = 0
    unknown_ids: int = 0
    bad_signatures: int = 0
    replays: int = 0
    sent: int = 0
    bytes_out: int = 0
    send_errors: int = 0
    dropped_frames: int = 0
    throttled: int = 0


def parse_url(url: str) -> tuple[str, str, int]:
    """`scheme:host:port` to (scheme, host, port); ValueError names the problem."""
    if not isinstance(url, str):
        raise ValueError(f"MAVLink link {url!r}: expected a string like udpout:127.0.0.1:14550")
    parts = url.strip().split(":")
    if len(parts) != 3:
        raise ValueError(f"MAVLink link {url!r}: expected scheme:host:port, e.g. udpout:127.0.0.1:14550")
    scheme, host, port_text = parts
    scheme = scheme.lower()
    if scheme not in SCHEMES:
        raise ValueError(f"MAVLink link {url!r}: scheme must be one of {', '.join(SCHEMES)}")
    if not host:
        raise ValueError(f"MAVLink link {url!r}: empty host")
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"MAVLink link {url!r}: port {port_text!r} is not a number") from None
    if not 0 <= port <= 65535 or (port == 0 and scheme == "udpout"):
        raise ValueError(f"MAVLink link {url!r}: port {port} out of range")
    return scheme, host, port


class Peer:
    """One ground station on one link: its parser, the encoder that packs our frames for it, what it speaks."""

    def __init__(self, link: "Link", address, system: int, component: int, signing: Signing | None,
                 bucket: SourceBucket | None = None):
        self.link = link
        self.address = address
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True   # bad bytes come back as MAVLink_bad_data, not exceptions
        self.encoder = FrameEncoder(system, component, None if signing is None else signing.outgoing)
        self.mavlink1 = False     # True while the peer's last frame was MAVLink 1
        self.gcs_system: int | None = None   # the source system id the peer uses
        self.last_heard = time.monotonic()
        self.bucket = bucket if bucket is not None else SourceBucket(self.last_heard)   # its receive budget
        self.deferred = False     # TCP: its last read was put off by the receive budget
        self.paid_by = 1          # TCP: who paid for its last read (receive_budget.OWN or SHARED)
        self.frames_out = 0       # frames packed for it (the endpoint charges answers to a flood's budget)
        self.closed = False

    def send(self, msg) -> bool:
        """Pack and send one pymavlink message in the peer's protocol version; False if it was not sent."""
        return self._send(msg.id, self.encoder.encode, msg)

    def send_values(self, cls, values: tuple) -> bool:
        """The same for a message given as its class and constructor values (the telemetry streams)."""
        return self._send(cls.id, self.encoder.encode_values, cls, values)

    def _send(self, msg_id: int, encode, *args) -> bool:
        if self.closed:
            return False
        if self.mavlink1 and msg_id > 255:
            return False          # cannot be expressed in MAVLink 1
        try:
            frame = encode(*args, self.mavlink1)
        except (struct.error, ValueError, TypeError, IndexError):
            self.link.stats.send_errors += 1
            return False
        self.link.stats.bytes_out += len(frame)
        self.frames_out += 1
        self.link._transmit(self, frame)
        return True

    def __repr__(self) -> str:
        return f"Peer({self.link.url}, {self.address})"


def reset_parser(parser: mavlink.MAVLink) -> None:
    """Forget a parser's partial frame: after hostile bytes, and after each UDP datagram (a datagram holds whole
    frames, so a truncated frame's leftover bytes must not prefix the next one; pymavlink keeps them otherwise)."""
    parser.buf = bytearray()
    parser.buf_index = 0
    parser.expected_length = mavlink.HEADER_LEN_V1 + 2
    parser.have_prefix_error = False


class Link:
    """Base of the three link kinds. `receive(budget)` -> [(peer, message, trusted)]."""

    THROTTLED = "datagrams over MAV_RX_PEER_MAX dropped"      # what stats.throttled counts, for the report

    def __init__(self, url: str, system: int, component: int, signing: Signing | None):
        self.url = url
        self.system = system
        self.component = component
        self.signing = signing
        self.stats = LinkStats()
        self.receive_budget = ReceiveBudget()     # off until the endpoint sets MAV_RX_PEER_MAX
        self.peers: list[Peer] = []
        self.held = False          # between hold() and flush(): frames are queued, not yet written

    def hold(self) -> None:
        """Queue what is sent from now until flush() (see the module docstring)."""
        self.held = True

    def flush(self) -> None:
        """Write out what hold() queued, and send at once again from now on."""
        self.held = False

    # -- shared frame handling ------------------------------------------------------------------
    def _accept(self, peer: Peer, msg, out: list) -> None:
        """Classify one parsed frame: count and drop the bad, deliver the rest."""
        if isinstance(msg, mavlink.MAVLink_bad_data):
            self.stats.bad_frames += 1
            return
        if isinstance(msg, mavlink.MAVLink_unknown):
            self.stats.unknown_ids += 1
            return
        frame = msg.get_msgbuf()
        v2 = frame[0] == mavlink.PROTOCOL_MARKER_V2
        signed = v2 and len(frame) > 2 and bool(frame[2] & mavlink.MAVLINK_IFLAG_SIGNED)
        trusted = self.signing is None
        if self.signing is not None and signed:
            verdict = self.signing.verify(frame)
            if verdict == "bad":
                self.stats.bad_signatures += 1
                return
            if verdict == "replay":
                self.stats.replays += 1
                return
            trusted = True
        self.stats.messages += 1
        peer.mavlink1 = not v2
        peer.gcs_system = msg.get_srcSystem()
        peer.last_heard = time.monotonic()
        out.append((peer, msg, trusted))

    def _parse(self, peer: Peer, data: bytes, budget: int, out: list) -> int:
        """Parse bytes into frames, at most `budget` of them; returns how many were taken."""
        taken = 0
        try:
            msg = peer.parser.parse_char(data)
            while msg is not None:
                taken += 1
                self._accept(peer, msg, out)
                if taken >= budget:
                    break
                msg = peer.parser.parse_char(b"")
        except Exception:  # noqa: BLE001 - hostile bytes must never escape into the control loop
            self.stats.bad_frames += 1
            reset_parser(peer.parser)
        return taken

    def broadcast(self, msg) -> None:
        """Send one message to every peer on this link."""
        for peer in self.peers:
            peer.send(msg)

    def broadcast_values(self, cls, values: tuple) -> None:
        """Send one message, given as its class and constructor values, to every peer on this link."""
        for peer in self.peers:
            peer.send_values(cls, values)

    def sockets(self) -> list:
        """The sockets a reader may select() on to learn that receive() has something to read."""
        raise NotImplementedError

    def _transmit(self, peer: Peer, buf: bytes) -> None:
        raise NotImplementedError

    def receive(self, budget: int) -> list:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError
