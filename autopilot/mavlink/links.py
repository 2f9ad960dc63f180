"""MAVLink links: udpout, udpin and tcpin sockets, one parser per ground station.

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

import errno
import select
import socket
import struct
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink.framing import FrameEncoder
from autopilot.mavlink.receive_budget import ReceiveBudget, SourceBucket
from autopilot.mavlink.signing import Signing

SCHEMES = ("udpout", "udpin", "tcpin")
MAX_PEERS_PER_LINK = 16          # a spoofing flood of source addresses evicts the stalest peer without standing
MAX_WAITING_SOURCES = 256        # unknown UDP sources earning standing before they become peers (oldest forgotten)
UDP_PEER_TIMEOUT_S = 60.0        # an udpin peer silent this long (wall time) is forgotten
TCP_SEND_BUFFER_MAX = 256 * 1024  # bytes queued for a slow TCP peer before frames are dropped
TCP_READ_CHUNK = 16 * 1024
DATAGRAM_MAX = 1400              # bytes of whole frames per held UDP datagram: under a 1500-byte Ethernet MTU
DROPS_PER_FRAME = 16             # datagrams a receive() may drop over the budget per frame it may parse (~5 us each)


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


def _reset_parser(parser: mavlink.MAVLink) -> None:
    # A UDP datagram holds whole frames: leftover bytes of a truncated frame must not
    # prefix the next datagram (pymavlink keeps them otherwise).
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
            _reset_parser(peer.parser)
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


class _UdpLink(Link):
    """udpin and udpout: one socket, peers keyed by source address."""

    def __init__(self, url, system, component, signing, sock: socket.socket):
        super().__init__(url, system, component, signing)
        self.sock = sock
        self._by_address: dict = {}
        self._waiting: dict = {}                 # address -> SourceBucket of a source not yet admitted
        self._outbox: dict[Peer, list] = {}      # peer -> [frames queued while held, how many]
        # Asked before reading: most polls find nothing, and poll(0) says so for a third of the cost of a
        # recvfrom that raises BlockingIOError. It also reports POLLERR (a pending ICMP error) unasked.
        self._poller = select.poll()
        self._poller.register(sock, select.POLLIN)

    @property
    def local_address(self):
        return self.sock.getsockname()

    def _peer(self, address, bucket: SourceBucket | None = None) -> Peer:
        peer = self._by_address.get(address)
        if peer is None:
            if len(self.peers) >= MAX_PEERS_PER_LINK:
                # a flood of spoofed addresses evicts its own peers first: a quiet ground station has standing
                now = time.monotonic()
                flooders = [p for p in self.peers if not self.receive_budget.has_standing(p.bucket, now)]
                self._forget(min(flooders or self.peers, key=lambda p: p.last_heard))
            peer = Peer(self, address, self.system, self.component, self.signing, bucket)
            self.peers.append(peer)
            self._by_address[address] = peer
        return peer

    def _forget(self, peer: Peer) -> None:
        peer.closed = True
        self.peers.remove(peer)
        self._by_address.pop(peer.address, None)

    def _transmit(self, peer: Peer, buf: bytes) -> None:
        if not self.held:
            self._send_datagram(peer, buf, 1)
            return
        queued = self._outbox.get(peer)
        if queued is None:
            self._outbox[peer] = [bytearray(buf), 1]
        elif len(queued[0]) + len(buf) > DATAGRAM_MAX:
            self._send_datagram(peer, queued[0], queued[1])
            self._outbox[peer] = [bytearray(buf), 1]
        else:
            queued[0] += buf
            queued[1] += 1

    def flush(self) -> None:
        super().flush()
        if not self._outbox:             # most polls send nothing
            return
        outbox, self._outbox = self._outbox, {}
        for peer, (data, frames) in outbox.items():
            if peer.closed:                  # forgotten (evicted or expired) while its frames waited
                self.stats.dropped_frames += frames
            else:
                self._send_datagram(peer, data, frames)

    def _send_datagram(self, peer: Peer, data, frames: int) -> None:
        try:
            self.sock.sendto(data, peer.address)
            self.stats.sent += frames
        except (BlockingIOError, InterruptedError):
            self.stats.dropped_frames += frames
        except OSError:
            # e.g. ECONNREFUSED from an earlier datagram's ICMP: nobody listening yet, keep going.
            self.stats.send_errors += frames

    def receive(self, budget: int) -> list:
        out: list = []
        taken = dropped = 0
        if not self._poller.poll(0):
            budget = 0
        # Datagrams over the receive budget are cheap to drop, and must be read: left in the socket buffer they
        # would fill it, and the kernel would drop a ground station's datagrams with the flood's.
        now = time.monotonic()           # one clock read for the receive budget of this batch (<= ~5 ms)
        stats, rb, recvfrom, by_address = self.stats, self.receive_budget, self.sock.recvfrom, self._by_address
        read = read_bytes = 0            # this loop runs for every datagram of a flood: locals, counted once
        while taken < budget and dropped < DROPS_PER_FRAME * budget:
            try:
                data, address = recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                # ICMP port-unreachable from an earlier sendto surfaces here on Linux: not data, go on.
                stats.send_errors += 1
                taken += 1
                continue
            read += 1
            read_bytes += len(data)
            peer = by_address.get(address)
            if rb.rate:
                bucket = self._waiting.get(address) if peer is None else peer.bucket
                if bucket is None:
                    bucket = SourceBucket(now)
                paid_by = rb.admit(bucket, now=now)
                if not paid_by:
                    dropped += 1
                    if peer is None:
                        self._wait(address, bucket)
                    continue
                if peer is None:
                    self._waiting.pop(address, None)
                    peer = self._peer(address, bucket)
                n = max(1, self._parse(peer, data, budget - taken, out))
                rb.charge(bucket, n, paid_by)
            else:
                peer = peer or self._peer(address)
                n = max(1, self._parse(peer, data, budget - taken, out))
            taken += n
            _reset_parser(peer.parser)
        stats.datagrams += read
        stats.bytes_in += read_bytes
        stats.throttled += dropped
        self._expire()
        return out

    def _wait(self, address, bucket: SourceBucket) -> None:
        """Remember an unknown source's bucket while it earns standing (bounded: the oldest is forgotten)."""
        if address not in self._waiting and len(self._waiting) >= MAX_WAITING_SOURCES:
            del self._waiting[next(iter(self._waiting))]
        self._waiting[address] = bucket

    def _expire(self) -> None:
        pass

    def sockets(self) -> list:
        return [self.sock]

    def close(self) -> None:
        self.sock.close()


class UdpOutLink(_UdpLink):
    """`udpout:HOST:PORT`: we send to a fixed address (where QGC/MAVProxy listen) and answer who replies."""

    def __init__(self, host: str, port: int, url: str, system: int, component: int, signing=None):
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_DGRAM)
        sock.setblocking(False)
        super().__init__(url, system, component, signing, sock)
        self.destination = (host, port)
        self._peer(self.destination)


class UdpInLink(_UdpLink):
    """`udpin:HOST:PORT`: we listen; a ground station becomes a peer when it first sends to us."""

    def __init__(self, host: str, port: int, url: str, system: int, component: int, signing=None):
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        sock = socket.socket(family, socket.SOCK_DGRAM)
        sock.setblocking(False)
        try:
            sock.bind((host, port))
        except OSError:
            sock.close()
            raise
        super().__init__(url, system, component, signing, sock)

    def _expire(self) -> None:
        now = time.monotonic()
        for peer in [p for p in self.peers if now - p.last_heard > UDP_PEER_TIMEOUT_S]:
            self._forget(peer)


class TcpInLink(Link):
    """`tcpin:HOST:PORT`: we listen; each accepted connection is a peer with a byte-stream parser."""

    THROTTLED = "reads over MAV_RX_PEER_MAX put off (the bytes wait in the kernel: TCP slows the sender)"

    def __init__(self, host: str, port: int, url: str, system: int, component: int, signing=None):
        super().__init__(url, system, component, signing)
        family = socket.AF_INET6 if ":" in host else socket.AF_INET
        self.sock = socket.socket(family, socket.SOCK_STREAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self.sock.bind((host, port))
            self.sock.listen(8)
        except OSError:
            self.sock.close()
            raise
        self.sock.setblocking(False)
        self._conn: dict[Peer, socket.socket] = {}
        self._pending: dict[Peer, bytearray] = {}

    @property
    def local_address(self):
        return self.sock.getsockname()

    def _accept_connections(self) -> None:
        for _ in range(4):
            try:
                conn, address = self.sock.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            if len(self.peers) >= MAX_PEERS_PER_LINK:
                conn.close()
                continue
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            peer = Peer(self, address, self.system, self.component, self.signing)
            self.peers.append(peer)
            self._conn[peer] = conn
            self._pending[peer] = bytearray()

    def _drop(self, peer: Peer) -> None:
        peer.closed = True
        if peer in self.peers:
            self.peers.remove(peer)
        conn = self._conn.pop(peer, None)
        self._pending.pop(peer, None)
        if conn is not None:
            conn.close()

    def _transmit(self, peer: Peer, buf: bytes) -> None:
        pending = self._pending.get(peer)
        if pending is None:
            return
        if len(pending) + len(buf) > TCP_SEND_BUFFER_MAX:
            self.stats.dropped_frames += 1
            return
        pending += buf
        self.stats.sent += 1
        if not self.held:
            self._flush(peer)

    def flush(self) -> None:
        super().flush()
        for peer in list(self.peers):
            self._flush(peer)

    def _flush(self, peer: Peer) -> None:
        pending = self._pending.get(peer)
        if not pending:
            return
        try:
            n = self._conn[peer].send(pending)
            del pending[:n]
        except (BlockingIOError, InterruptedError):
            pass
        except OSError:
            self._drop(peer)

    def receive(self, budget: int) -> list:
        self._accept_connections()
        out: list = []
        taken = 0
        for peer in list(self.peers):
            if taken >= budget:
                break
            self._flush(peer)
            rb = self.receive_budget
            peer.paid_by = rb.admit(peer.bucket, charge_refused=False)
            peer.deferred = not peer.paid_by
            if peer.deferred:          # left in the kernel: TCP's flow control slows the sender down
                self.stats.throttled += 1
                continue
            if peer.parser.buf_len() >= TCP_READ_CHUNK:
                continue               # parse what it sent first: its parser holds at most two chunks
            try:
                data = self._conn[peer].recv(TCP_READ_CHUNK)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError as exc:
                if exc.errno not in (errno.EAGAIN, errno.EWOULDBLOCK):
                    self._drop(peer)
                continue
            if not data:
                self._drop(peer)
                continue
            self.stats.bytes_in += len(data)
            n = self._parse(peer, data, budget - taken, out)
            rb.charge(peer.bucket, n, peer.paid_by)
            taken += n
            # Frames past the budget stay in the parser; drain them next call without new bytes.
        for peer in list(self.peers):
            if taken >= budget:
                break
            if peer.parser.buf_len() > 0 and not peer.deferred:
                n = self._parse(peer, b"", budget - taken, out)
                self.receive_budget.charge(peer.bucket, n, peer.paid_by)
                taken += n
        return out

    def sockets(self) -> list:
        """The listening socket and every connection but those put off by the receive budget (a poll
        looks at them again anyway; select() on them would wake the loop for bytes it must not read)."""
        return [self.sock, *(conn for peer, conn in self._conn.items() if not peer.deferred)]

    def close(self) -> None:
        for peer in list(self.peers):
            self._drop(peer)
        self.sock.close()


def open_link(url: str, system: int, component: int = 1, signing: Signing | None = None) -> Link:
    """Open one link from its URL; OSError if the socket cannot be bound, ValueError for a bad URL."""
    scheme, host, port = parse_url(url)
    cls = {"udpout": UdpOutLink, "udpin": UdpInLink, "tcpin": TcpInLink}[scheme]
    return cls(host, port, url, system, component, signing)
