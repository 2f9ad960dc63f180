"""The fast twin of the frame encoder (autopilot/telemetry/block.py) and of the per-topic telemetry path
(sim/sitl/telemetry.py, fill_block and publish_block) held equal, byte for byte, to the readable ones: FrameWriter.encode with
encode_bundle's length prefixes, and _publish_state on a flying vehicle seen by a real bundle subscriber."""
from __future__ import annotations

import socket
import time

import numpy as np
import pytest
import zenoh

from autopilot.telemetry import TOPICS, build_config
from autopilot.telemetry.block import FrameBlock
from autopilot.telemetry.encoding import BUNDLE_HEADER, FrameWriter, encode_bundle, split_bundle
from autopilot.telemetry.topics import BY_NAME, bundle_key

N_THRUSTERS = 8


def block_of(names):
    return FrameBlock([(BY_NAME[n], BY_NAME[n].n_values(N_THRUSTERS)) for n in names])


def test_a_block_encodes_every_topic_as_the_frame_writer_does():
    names = [t.name for t in TOPICS if not t.text]
    block = block_of(names)
    rng = np.random.default_rng(4)
    for time_s, seqs in ((0.0, range(len(names))), (1234.5678, [2**32 - 1, 7, *range(len(names) - 2)]),
                         (-3.25, [0] * len(names))):
        values = {n: np.append(rng.normal(0, 100, len(block.view(n)) - 1), np.nan) for n in names}
        for n in names:
            block.view(n)[:] = values[n]
        entries = block.encode(time_s, seqs)
        frames = [FrameWriter(BY_NAME[n]).encode(time_s, s, values[n].tolist()) for n, s in zip(names, seqs)]
        assert entries == encode_bundle(frames)[BUNDLE_HEADER.size:]
        assert [block.frame(k) for k in range(len(names))] == frames
        assert split_bundle(BUNDLE_HEADER.pack(b"ROVB", 1, len(names)) + entries) == frames


def test_bad_blocks_and_times_are_refused():
    with pytest.raises(ValueError, match="text topic"):
        FrameBlock([(BY_NAME["events"], 1)])
    with pytest.raises(ValueError, match="takes 21 values"):
        FrameBlock([(BY_NAME["truth"], 20)])
    with pytest.raises(ValueError, match="at least one"):
        FrameBlock([])
    block = block_of(("truth",))
    block.view("truth")[:] = 1.0
    before = block.encode(1.0, [3])
    with pytest.raises(ValueError, match="finite"):
        block.encode(float("nan"), [4])
    with pytest.raises(ValueError):
        block.encode(2.0, [4, 5])                                      # one sequence number per topic
    assert block.frame(0) == before[4:]


def _free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _bundled_frames(fast: bool) -> tuple[list[bytes], int]:
    """Every frame a real bundle subscriber receives from a seeded vehicle that arms, holds a GUIDED target and
    turns (controller outputs, innovations and thrusters all moving), with the fast or the readable path."""
    from sim.sitl import SimulatedVehicle
    from sim.sitl.telemetry import attach_telemetry
    endpoint = _free_endpoint()
    v = SimulatedVehicle(seed=5)
    close = attach_telemetry(v, listen=(endpoint,))
    tele = next(h.__self__ for h in v.control_hooks)
    tele.fast = fast
    tele.pub.bundle_min_wall_s = 0.0         # bundles on simulated time alone: the same bundles both ways
    payloads: list[bytes] = []
    session = zenoh.open(build_config(listen=(), connect=(endpoint,)))
    try:
        sub = session.declare_subscriber(bundle_key(1), lambda s: payloads.append(s.payload.to_bytes()))
        deadline = time.monotonic() + 20.0
        while not tele.pub.bundle_has_subscribers():
            assert time.monotonic() < deadline, "the bundle subscriber never matched"
            time.sleep(0.05)
        v.run(3.0)
        v.arm()
        v.set_mode("GUIDED")
        v.set_target(position=(1.0, -0.5, 1.5), yaw=2.5)
        v.run(3.0)
        close()                                                # puts the last bundle
        sent = tele.pub.bundles_sent
        deadline = time.monotonic() + 20.0
        while len(payloads) < sent and time.monotonic() < deadline:
            time.sleep(0.05)
        sub.undeclare()
    finally:
        session.close()
    return [f for p in payloads for f in split_bundle(p)], sent


@pytest.mark.slow    # two vehicles flying 6 s each with real zenoh sessions
def test_the_fast_tick_path_sends_the_same_bytes_as_the_readable_one():
    fast, fast_sent = _bundled_frames(fast=True)
    readable, readable_sent = _bundled_frames(fast=False)
    assert fast_sent == readable_sent and fast_sent >= 55           # 6 s in 0.1 s bundles
    assert len(fast) > 13 * 300                                      # every topic of 300 ticks, sensors too
    assert fast == readable


def test_publish_many_sends_what_publish_sends_one_by_one():
    """The sensor samples' batch path (TelemetryPublisher.publish_many) against publish() per frame, on two real
    publishers collecting a bundle: the same frames, sequence numbers, skips of the rate limit and counters."""
    from autopilot.telemetry import TelemetryPublisher
    rng = np.random.default_rng(9)
    frames = []
    for k in range(300):                    # IMU at 400 Hz on a 200 Hz topic, pressure and leak between
        frames.append(("sensors/imu", k * 0.0025, rng.normal(size=7).tolist()))
        if k % 8 == 0:
            frames.append(("sensors/pressure", k * 0.0025, [101325.0 + k, 12.5]))
        if k % 40 == 0:
            frames.append(("sensors/leak", k * 0.0025, (float(k % 80 == 0),)))
    with TelemetryPublisher(1, listen=(_free_endpoint(),)) as one, TelemetryPublisher(1, listen=(_free_endpoint(),)) \
            as many:
        for pub in (one, many):
            pub.route(set(), bundle=True)
        sent_one = sum(one.publish(*f) for f in frames)
        sent_many = many.publish_many(frames)
        assert sent_one == sent_many and 150 < sent_one < len(frames)        # every other IMU sample skipped
        assert b"".join(one._bundle) == b"".join(many._bundle) and one._bundle_count == many._bundle_count
        assert {k: (s.sent, s.skipped) for k, s in one.stats.items()} == \
               {k: (s.sent, s.skipped) for k, s in many.stats.items()}
        with pytest.raises(ValueError, match="unknown telemetry topic"):
            many.publish_many([("sensors/sonar", 1.0, [0.0])])


def test_kept_rows_encode_as_each_row_would_alone():
    """commit() keeps rows and encode_rows() returns each row's entries, equal to FrameWriter's frames of that row's
    values, time and sequence numbers (rows at both alignments in the buffer, times and seqs wrapping)."""
    names = [t.name for t in TOPICS if not t.text]
    block = FrameBlock([(BY_NAME[n], BY_NAME[n].n_values(N_THRUSTERS)) for n in names], capacity=5)
    rng = np.random.default_rng(21)
    for rounds in range(3):
        want = []
        for r in range(5 - rounds):
            t = rng.normal(0, 1000)
            seqs = rng.integers(0, 2**32, len(names))
            values = {n: rng.normal(0, 100, len(block.view(n))) for n in names}
            for n in names:
                block.view(n)[:] = values[n]
            block.row_seqs[:] = seqs
            full = block.commit(t)
            assert full == (r == 4)
            want.append(encode_bundle([FrameWriter(BY_NAME[n]).encode(t, int(s), values[n].tolist())
                                       for n, s in zip(names, seqs)])[BUNDLE_HEADER.size:])
        pieces = block.encode_rows()
        assert [bytes(p) for p in pieces] == want
        assert block.count == 0 and block.encode_rows() == []


def test_publish_block_keeping_rows_bundles_what_publish_sends_one_by_one():
    """TelemetryPublisher.publish_block on a bundle-only route keeps the block's rows and encodes them at the put,
    each in its place among other frames; against publish() per topic on a second publisher: the same bundle bytes,
    counters and sequence numbers, with the block filling up (capacity 3) and a topic held back by its rate."""
    from autopilot.telemetry import TelemetryPublisher
    names = ("truth", "estimate", "thrusters")
    block = FrameBlock([(BY_NAME[n], BY_NAME[n].n_values(N_THRUSTERS)) for n in names], capacity=3)
    rng = np.random.default_rng(3)
    with TelemetryPublisher(1, listen=(_free_endpoint(),)) as one, TelemetryPublisher(1, listen=(_free_endpoint(),)) \
            as rows:
        for pub in (one, rows):
            pub.route(set(), bundle=True)
        times = [0.02 * k for k in range(20)] + [0.405, 0.41, 0.5, 0.1, 0.12]   # early frames, then a reset
        for k, t in enumerate(times):
            values = {n: rng.normal(0, 10, len(block.view(n))).tolist() for n in names}
            for n in names:
                block.view(n)[:] = values[n]
            sent_rows = rows.publish_block(block, t)
            sent_one = sum(one.publish(n, t, values[n]) for n in names)
            assert sent_rows == sent_one, k
            if k % 4 == 0:                                      # a frame of another topic between the ticks
                for pub in (one, rows):
                    pub.publish("sensors/leak", t, [float(k)])
        rows._encode_kept()
        assert b"".join(one._bundle) == b"".join(rows._bundle) and one._bundle_count == rows._bundle_count
        assert {k: (s.sent, s.skipped) for k, s in one.stats.items()} == \
               {k: (s.sent, s.skipped) for k, s in rows.stats.items()}
        assert [one._channels[n].seq for n in names] == [rows._channels[n].seq for n in names]
