"""Two senders under one MAVLink identity (gcs_tools/client/senders.py), on real MAVLink 2 frames packed by
pymavlink and parsed back as a ground station receives them: what one sender's losses, duplicates,
reordering and restart look like, and what two interleaved senders look like.
The same check against two real rov-vehicle processes: tests/test_gcs_links.py."""
from __future__ import annotations

import os
import random

import pytest

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import ardupilotmega as mavlink  # noqa: E402

from gcs_tools.client.senders import SenderCheck  # noqa: E402

A, B = ("127.0.0.1", 40001), ("127.0.0.1", 40002)


class Sender:
    """One vehicle's MAVLink encoder (sysid 1, component 1): frames with its own sequence counter."""

    def __init__(self, seq: int = 0, boot_ms: int = 0):
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.mav.seq = seq
        self.boot_ms = boot_ms or random.Random(seq).randrange(10**6)    # its own clock, as each vehicle has

    def frame(self) -> bytes:
        self.boot_ms += 20
        msg = mavlink.MAVLink_attitude_message(self.boot_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        frame = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256          # as MAVLink.send counts
        return frame


def received(frame: bytes):
    rx = mavlink.MAVLink(None)
    return rx.parse_char(frame)


def feed(check: SenderCheck, stream) -> str | None:
    """stream: (datagram, address, wall time) in arrival order, address None for a link without them; each
    datagram given to the check as a ground station's reader does, then its frame; the first finding."""
    found = None
    for frame, address, t in stream:
        if address is not None:
            found = found or check.datagram(frame, address, t)
        found = found or check.frame(received(frame), t)
    return found


def test_one_sender_with_loss_duplicates_reordering_and_a_restart_is_one_sender():
    rng = random.Random(0)
    s = Sender()
    frames = [s.frame() for _ in range(3000)]
    kept = [f for f in frames if rng.random() > 0.3]                   # 30 % lost
    kept = [f for f in kept for _ in range(2 if rng.random() < 0.02 else 1)]  # 2 % duplicated
    for i in range(0, len(kept) - 60, 90):                           # reordered up to 60 frames deep
        window = kept[i:i + 60]
        rng.shuffle(window)
        kept[i:i + 60] = window
    t = [i * 0.01 for i in range(len(kept))]
    # the vehicle restarts: a new address and a new counter, 100 behind the old one, at 20 frames a second
    # (so it repeats the old numbers for 5 s); the old one is silent
    restarted = Sender(seq=(3000 - 100) % 256)
    after = [restarted.frame() for _ in range(500)]
    stream = [(f, A, ti) for f, ti in zip(kept, t)] + [(f, B, t[-1] + 4 + i * 0.05) for i, f in enumerate(after)]
    assert feed(SenderCheck("udpin:127.0.0.1:14550"), stream) is None
    # the same on a link without source addresses (TCP, or relayed by a session)
    assert feed(SenderCheck("tcp:127.0.0.1:5760"), [(f, None, ti) for f, _, ti in stream]) is None


def test_two_senders_from_two_addresses_are_found_and_the_fix_named():
    one, two = Sender(), Sender(seq=3)           # counters close together: only the addresses tell them apart
    stream = []
    for i in range(20):
        stream += [(one.frame(), A, i * 0.02), (two.frame(), B, i * 0.02 + 0.01)]
    found = feed(SenderCheck("udpin:127.0.0.1:14550"), stream)
    assert found is not None and "\n" not in found
    assert found.startswith("two vehicles send as sysid 1 component 1 on udpin:127.0.0.1:14550 (from ")
    assert "127.0.0.1:40001" in found and "127.0.0.1:40002" in found
    assert "start one of them with --sysid 2" in found


def test_one_sender_with_frames_arriving_120_frames_late_now_and_then_is_one_sender():
    """A relay with 100 +- 50 ms of jitter delays one datagram of a parameter burst (500 frames a second) by about
    120 frames: a step back of about half a cycle, then one forward (CI found this called two counters)."""
    s = Sender()
    frames = [s.frame() for _ in range(3000)]
    for i in range(200, 2800, 200):
        frames.insert(i + 120, frames.pop(i))
    stream = [(f, None, i * 0.002) for i, f in enumerate(frames)]
    assert feed(SenderCheck("udpout:127.0.0.1:40000"), stream) is None


@pytest.mark.parametrize("offset", [3, 60, 128, 200])
def test_two_interleaved_counters_are_found_without_addresses(offset):
    one, two = Sender(), Sender(seq=offset)
    stream = []
    for i in range(300):
        stream += [(one.frame(), None, i * 0.002), (two.frame(), None, i * 0.002 + 0.001)]
    found = feed(SenderCheck("udpout:127.0.0.1:40000"), stream)
    assert found is not None and "sequence numbers from two counters" in found


def test_the_finding_is_given_once_and_only_for_the_identity_watched():
    one, two = Sender(), Sender()
    check = SenderCheck("udpin:127.0.0.1:14550")
    results = [check.datagram(s.frame(), addr, i * 0.01, wanted=(1, 1))
               for i in range(10) for s, addr in ((one, A), (two, B))]
    assert sum(r is not None for r in results) == 1
    other = SenderCheck("udpin:127.0.0.1:14550")
    assert all(other.datagram(s.frame(), addr, i * 0.01, wanted=(2, 1)) is None
               for i in range(10) for s, addr in ((one, A), (two, B)))


def test_a_datagram_of_several_frames_is_judged_by_its_first_header():
    """Vehicles batch frames into one datagram; a parser hands them out later, after the next datagram (from
    another vehicle, with another sysid) was read: the addresses are judged per datagram, not per frame."""
    one, two = Sender(), Sender()
    two.mav.srcSystem = 2
    check = SenderCheck("udpin:127.0.0.1:14550")
    for i in range(20):
        assert check.datagram(b"".join(one.frame() for _ in range(5)), A, i * 0.02, wanted=(1, 1)) is None
        assert check.datagram(b"".join(two.frame() for _ in range(5)), B, i * 0.02 + 0.01, wanted=(1, 1)) is None
