"""The receive budget (MAV_RX_PEER_MAX, autopilot/mavlink/receive_budget.py): a flooding source gets a bounded
number of frames parsed per wall second, a quiet ground station is served in full, on the flood's link or another.

The bucket arithmetic is checked on an injected clock (deterministic); the behaviour with real sockets, a real
flood (tests/test_mavlink_fuzz.py's seeded hostile datagrams, 10,000 a second) and the project's own client on
the same link as the flood is the slow test at the end."""
from __future__ import annotations

import socket
import threading
import time

import pytest

from autopilot.mavlink.receive_budget import DEBT_MAX, STANDING_SHARE, ReceiveBudget, SourceBucket
from gcs_tools.client import Vehicle
from tests.mavlink_fixtures import running_vehicle
from tests.test_mavlink_fuzz import M, Draw, Out, _flood, hostile_messages, hostile_sequences

RATE = 500.0


class Clock:
    """Wall time the test advances by hand."""

    def __init__(self):
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def parsed(budget: ReceiveBudget, bucket: SourceBucket, frames: int = 1) -> bool:
    """One datagram of `frames` frames through admit and charge, as a link does; True if it was parsed."""
    paid_by = budget.admit(bucket)
    if not paid_by:
        return False
    budget.charge(bucket, frames, paid_by)
    return True


def test_a_flooding_source_gets_the_shared_rate_and_a_quiet_one_everything():
    clock = Clock()
    budget = ReceiveBudget(RATE, clock)
    flood, quiet = SourceBucket(clock()), SourceBucket(clock())
    flood_taken, quiet_lost = 0, []
    for step in range(50_000):                  # 5 s: the flood at 10,000 datagrams/s, the quiet one at 50 Hz
        clock.now += 1e-4
        flood_taken += parsed(budget, flood)
        if step % 200 == 0 and not parsed(budget, quiet):
            quiet_lost.append(step * 1e-4)
    # new, the quiet source waits for standing (half a second of its own refill) while the flood takes the
    # shared bucket; from then on every one of its datagrams is parsed
    assert quiet_lost and max(quiet_lost) <= 0.6      # (each datagram refused meanwhile is charged too)
    # the flood: the shared bucket's first fill plus its refill, no more (the quiet source paid from its own)
    assert RATE * 5 - 10 <= flood_taken <= RATE * 6 + 1
    assert not budget.has_standing(flood, clock()) and budget.has_standing(quiet, clock())


@pytest.mark.parametrize("ports", [10, 1000])
def test_a_flood_from_many_ports_is_bounded_per_link(ports):
    """10,000 datagrams/s from `ports` spoofed ports: 10 ports send 1,000/s each (over the rate), 1,000 ports
    10/s each (each looks quiet): either way the link parses at most its standing and shared rates."""
    clock = Clock()
    budget = ReceiveBudget(RATE, clock)
    sources = [SourceBucket(clock()) for _ in range(ports)]
    taken = 0
    for step in range(50_000):                  # 5 s
        clock.now += 1e-4
        taken += parsed(budget, sources[step % len(sources)])
    assert taken <= (1 + STANDING_SHARE) * RATE * 6 + 1


def test_a_flooder_that_stops_regains_standing_and_a_burst_costs_frames_not_datagrams():
    clock = Clock()
    budget = ReceiveBudget(RATE, clock)
    source = SourceBucket(clock())
    for _ in range(20_000):
        clock.now += 1e-4
        parsed(budget, source)
    clock.now += 0.4
    assert not budget.has_standing(source, clock())
    clock.now += 0.75                                  # from at most DEBT_MAX owed, at RATE per second
    assert budget.has_standing(source, clock())
    shared = budget.shared
    assert parsed(budget, source, frames=64)           # served from its own bucket, not the shared one
    assert budget.shared == shared
    assert source.tokens == pytest.approx(min(RATE, -DEBT_MAX + RATE * 1.15) - 64)


def test_answers_to_a_source_without_standing_are_paid_from_the_shared_bucket():
    """A parameter list streamed to a flooder (pay_reply per value) and a burst of answers (charge_replies) come
    out of the shared bucket; a quiet source's answers never do."""
    clock = Clock()
    budget = ReceiveBudget(RATE, clock)
    flood, quiet = SourceBucket(clock()), SourceBucket(clock() - 1.0)
    quiet.tokens = RATE
    assert sum(budget.pay_reply(flood) for _ in range(1000)) == RATE      # then its stream waits
    clock.now += 0.1                                   # (its own sends keep its bucket empty meanwhile)
    assert 49 <= sum(budget.pay_reply(flood) for _ in range(1000)) <= RATE * 0.1
    assert all(budget.pay_reply(quiet) for _ in range(1000))
    shared = budget.shared
    assert shared < 1.0
    budget.charge_replies(quiet, 40)
    assert budget.shared == shared
    budget.charge_replies(flood, 40)
    assert budget.shared == pytest.approx(shared - 40.0)
    assert not budget.admit(flood)                     # its next datagram waits for the debt to be repaid


def test_no_cap_admits_everything_and_changing_the_rate_takes_effect():
    clock = Clock()
    budget = ReceiveBudget(0, clock)
    source = SourceBucket(clock())
    assert all(parsed(budget, source) for _ in range(10_000))
    budget.set_rate(10)
    clock.now += 1.0
    # a burst: half its own second while it keeps standing, then the shared bucket's second (full when the cap
    # is turned on)
    assert sum(parsed(budget, source) for _ in range(1000)) == 6 + 10


# ---- real sockets: a ground station beside a flood -----------------------------------------------------------
def flood_pool(n: int, seed: int = 16) -> list[bytes]:
    """n hostile datagrams from the fuzz test's generator (seeded; bench/link.py floods with them too)."""
    d, out = Draw(seed), Out()
    mav = M.MAVLink(out, 255, 190)
    names = ["FS_GCS_TIMEOUT", "WPNAV_SPEED", "SYSID_SW_TYPE", "MAV_LINK_BPS", "STAT_BOOTCNT"]
    good = []
    for m in hostile_messages(d) + hostile_sequences(d, names):
        mav.send(m)
        good.append(out.frames.pop())
    pool: list[bytes] = []
    while len(pool) < n:
        _flood(d, mav, out, good, names, lambda data: pool.append(data) or 1)
    return pool


class Flood:
    """A hostile peer sending `hz` datagrams per wall second (of `pool`, default flood_pool(2000)) from one socket,
    in bursts of 50 paced on the wall clock, reading what the vehicle answers it; from start() to stop() (or as a
    context manager). sent: datagrams so far; rate: the achieved datagrams per second, once stopped.
    bench/link.py's hostile peer is this one."""

    def __init__(self, address, hz: float = 10_000, pool: list[bytes] | None = None):
        self.pool = pool if pool is not None else flood_pool(2000)
        self.address, self.hz = address, hz
        self.sent = 0
        self.rate = 0.0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            s.setblocking(False)
            t0 = time.monotonic()
            while not self._stop.is_set():
                for _ in range(50):
                    try:
                        s.sendto(self.pool[self.sent % len(self.pool)], self.address)
                    except (BlockingIOError, ConnectionRefusedError):
                        pass
                    self.sent += 1
                ahead = self.sent / self.hz - (time.monotonic() - t0)
                if ahead > 0:
                    time.sleep(ahead)
                try:
                    while True:
                        s.recv(65535)          # what the vehicle answers it
                except (BlockingIOError, ConnectionRefusedError):
                    pass
            self.rate = self.sent / (time.monotonic() - t0)

    def start(self) -> "Flood":
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread.ident is not None:      # started
            self._thread.join(5)

    def __enter__(self) -> "Flood":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


@pytest.mark.slow
def test_a_ground_station_beside_a_flood_connects_fetches_parameters_and_changes_mode():
    """At 1x, a flood of 10,000 hostile datagrams/s on the udpin link; the project's client on the same link
    (another source port) and a second one on the vehicle's other link: both connect, hear HEARTBEATs, fetch
    the whole parameter list and change the mode; the flood's datagrams are dropped, counted and reported."""
    with running_vehicle(("udpin:127.0.0.1:0", "udpin:127.0.0.1:0"), speedup=1.0) as rv:
        shared_link, other_link = rv.endpoint.links
        names = list(rv.vehicle.params.names())
        with Flood(shared_link.local_address) as flood:
            time.sleep(1.0)                           # the flood has spent its share before the GCS comes
            t0 = time.monotonic()
            for port, mode in ((rv.port(0), "ALT_HOLD"), (rv.port(1), "STABILIZE")):
                with Vehicle(f"udpout:127.0.0.1:{port}", timeout=20) as gcs:
                    gcs.wait_ready(timeout=20)
                    params = gcs.param.fetch(timeout=20)
                    assert set(params) == set(names)
                    with rv.lock:
                        expected = {n: rv.vehicle.params[n] for n in ("FS_GCS_TIMEOUT", "WPNAV_SPEED")}
                    assert {n: params[n][0] for n in expected} == pytest.approx(expected)
                    assert gcs.set_mode(mode)["result"] == "ACCEPTED"
                    deadline = time.monotonic() + 15
                    while not any("MAV_RX_PEER_MAX" in text for _, _, text in gcs.statustexts):
                        assert time.monotonic() < deadline, list(gcs.statustexts)
                        time.sleep(0.2)
            elapsed = time.monotonic() - t0 + 1.0
        stats = shared_link.stats
        assert flood.sent > 5_000 and stats.throttled > 0
        # parsed datagrams: the flood's share (a first fill and the refill, RATE a second) plus the client's few
        assert stats.datagrams - stats.throttled < RATE * (elapsed + 2) + 2_000, (stats, elapsed)
        assert other_link.stats.throttled == 0


@pytest.mark.slow
def test_a_tcp_flood_is_left_in_the_kernel_while_another_connection_is_served():
    """tcpin: one connection writes hostile frames as fast as TCP lets it; the vehicle reads it only as its
    budget allows (TCP's flow control holds the writer), and the project's client on a second connection
    connects, fetches the parameters and changes the mode."""
    pool = b"".join(flood_pool(2000))
    with running_vehicle(("tcpin:127.0.0.1:0",), speedup=1.0) as rv:
        link = rv.endpoint.links[0]
        stop, written = threading.Event(), [0]

        def write() -> None:
            with socket.create_connection(link.local_address) as s:
                s.settimeout(0.5)
                while not stop.is_set():
                    try:
                        written[0] += s.send(pool[written[0] % len(pool):][:65536])
                    except (socket.timeout, BlockingIOError):
                        pass

        writer = threading.Thread(target=write, daemon=True)
        writer.start()
        try:
            time.sleep(1.0)
            t0 = time.monotonic()
            with Vehicle(f"tcp:127.0.0.1:{link.local_address[1]}", timeout=20) as gcs:
                gcs.wait_ready(timeout=20)
                assert len(gcs.param.fetch(timeout=20)) == len(list(rv.vehicle.params.names()))
                assert gcs.set_mode("ALT_HOLD")["result"] == "ACCEPTED"
            elapsed = time.monotonic() - t0 + 1.0
        finally:
            stop.set()
            writer.join(5)
        stats = link.stats
        assert stats.throttled > 0
        texts = [e.text for e in rv.vehicle.autopilot.events_since(0)[0] if "MAV_RX_PEER_MAX" in e.text]
        assert texts and all("reads over MAV_RX_PEER_MAX put off" in t and "dropped" not in t for t in texts), texts
        frames = stats.messages + stats.bad_frames + stats.unknown_ids
        assert frames < RATE * (elapsed + 2) + 2_000, (stats, elapsed)
        print(f"\ntcp flood: {written[0]} bytes written in {elapsed:.1f} s, {stats.bytes_in} read; {frames} frames "
              f"parsed, {stats.throttled} reads put off")
