"""A seeded UDP impairment relay on loopback, between a ground station and a vehicle, for the link tests.

The vehicle sends (udpout) to `relay.vehicle_port`; the relay forwards to the ground station listening
(udpin) on `gcs_port`, and what the ground station sends back goes to the vehicle's last address. Each
datagram, in each direction, is dropped with probability `loss`, else delayed by `delay_s` +- `jitter_s`
(uniform; unequal delays reorder), duplicated with probability `dup`, and released no faster than
`bandwidth_bps` bytes per second (0: no cap), as a radio's serial link would. One seeded numpy generator
draws every decision, so a run's impairments are reproducible (the timing of the threads is not).
`loss`, `dup` and `drop` may be changed while the relay runs (loss 1.0 cuts the link, as a 100 % outage).
`drop(direction, data) -> bool`, if given, is asked first about every datagram ("up": ground station to
vehicle, "down": vehicle to ground station) and True drops it: a test's deterministic loss of a chosen message.
Bounded: the relay stops after `max_s` seconds or `max_datagrams` datagrams, whichever comes first, and always
on close().
"""
from __future__ import annotations

import heapq
import select
import socket
import threading
import time

import numpy as np


class ImpairmentRelay:
    def __init__(self, gcs_port: int, loss: float = 0.0, delay_s: float = 0.0, jitter_s: float = 0.0,
                 dup: float = 0.0, bandwidth_bps: float = 0.0, seed: int = 1, max_s: float = 600.0,
                 max_datagrams: int = 2_000_000, drop=None):
        self.loss, self.delay_s, self.jitter_s, self.dup = loss, delay_s, jitter_s, dup
        self.bandwidth_bps = bandwidth_bps
        self.drop = drop
        self.rng = np.random.default_rng(seed)
        self.gcs_address = ("127.0.0.1", gcs_port)
        self.vehicle_side = self._bind()
        self.gcs_side = self._bind()
        self.vehicle_port = self.vehicle_side.getsockname()[1]
        self.vehicle_address = None
        self.counts = {"in": 0, "dropped": 0, "duplicated": 0, "out": 0}
        self._queue: list = []          # (release time, sequence, socket, data, address)
        self._sequence = 0
        self._line_free_at = {id(self.vehicle_side): 0.0, id(self.gcs_side): 0.0}
        self._deadline = time.monotonic() + max_s
        self._max_datagrams = max_datagrams
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    @staticmethod
    def _bind() -> socket.socket:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        return s

    def _impair(self, out: socket.socket, data: bytes, address) -> None:
        self.counts["in"] += 1
        drop = self.drop
        if drop is not None and drop("up" if out is self.vehicle_side else "down", data):
            self.counts["dropped"] += 1
            return
        if self.rng.random() < self.loss:
            self.counts["dropped"] += 1
            return
        copies = 2 if self.rng.random() < self.dup else 1
        self.counts["duplicated"] += copies - 1
        now = time.monotonic()
        for _ in range(copies):
            release = now + max(0.0, self.delay_s + self.rng.uniform(-self.jitter_s, self.jitter_s))
            if self.bandwidth_bps:
                # the line carries one datagram at a time: it starts when the line is free
                start = max(release, self._line_free_at[id(out)])
                self._line_free_at[id(out)] = start + len(data) / self.bandwidth_bps
                release = self._line_free_at[id(out)]
            self._sequence += 1
            heapq.heappush(self._queue, (release, self._sequence, out, data, address))

    def _run(self) -> None:
        sockets = [self.vehicle_side, self.gcs_side]
        while not self._stop.is_set() and time.monotonic() < self._deadline \
                and self.counts["in"] < self._max_datagrams:
            wait = 0.01 if not self._queue else min(0.01, max(0.0, self._queue[0][0] - time.monotonic()))
            readable, _, _ = select.select(sockets, [], [], wait)
            for s in readable:
                try:
                    data, address = s.recvfrom(65535)
                except OSError:
                    continue
                if s is self.vehicle_side:
                    self.vehicle_address = address
                    self._impair(self.gcs_side, data, self.gcs_address)
                elif self.vehicle_address is not None:
                    self._impair(self.vehicle_side, data, self.vehicle_address)
            now = time.monotonic()
            while self._queue and self._queue[0][0] <= now:
                _, _, out, data, address = heapq.heappop(self._queue)
                try:
                    out.sendto(data, address)
                    self.counts["out"] += 1
                except OSError:
                    pass

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.vehicle_side.close()
        self.gcs_side.close()
