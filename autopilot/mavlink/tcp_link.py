"""The tcpin link (link.py's Link): a listening socket, a peer per accepted connection with a byte-stream parser,
frames for a slow peer queued up to TCP_SEND_BUFFER_MAX, reads over a peer's receive budget put off."""
from __future__ import annotations

import errno
import socket

from autopilot.mavlink.link import MAX_PEERS_PER_LINK, Link, Peer

TCP_SEND_BUFFER_MAX = 256 * 1024  # bytes queued for a slow TCP peer before frames are dropped
TCP_READ_CHUNK = 16 * 1024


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
