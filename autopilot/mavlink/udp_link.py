"""udpout and udpin links (link.py's Link): one socket, a peer per source address, held frames sent as few
datagrams of whole frames as fit DATAGRAM_MAX, datagrams over a source's receive budget read and dropped unparsed."""
from __future__ import annotations

import select
import socket
import time

from autopilot.mavlink.link import MAX_PEERS_PER_LINK, Link, Peer, reset_parser
from autopilot.mavlink.receive_budget import SourceBucket

MAX_WAITING_SOURCES = 256        # unknown UDP sources earning standing before they become peers (oldest forgotten)
UDP_PEER_TIMEOUT_S = 60.0        # an udpin peer silent this long (wall time) is forgotten
DATAGRAM_MAX = 1400              # bytes of whole frames per held UDP datagram: under a 1500-byte Ethernet MTU
DROPS_PER_FRAME = 16             # datagrams a receive() may drop over the budget per frame it may parse (~5 us each)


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
            reset_parser(peer.parser)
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
