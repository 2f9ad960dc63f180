"""Fuzz: a hundred thousand of random, mutated and hostile datagrams into a real socket, after which the
vehicle still answers, its state is unchanged, and it still flies. Seeded, so every run sends the same bytes.

The vehicle is stepped in this thread (no pacing) so the flood is deterministic and the loop's own
timing under the flood can be measured (printed, not asserted: timing belongs to bench/)."""
from __future__ import annotations

import gc
import logging
import math
import random
import socket
import time
import tracemalloc

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink import MavlinkEndpoint
from autopilot.mavlink.ftp import MAX_SESSIONS
from autopilot.mavlink.link import MAX_PEERS_PER_LINK
from sim.sitl import SimulatedVehicle
from tests.mavlink_fixtures import Out, polled_endpoint

M = mavlink
N_DATAGRAMS = 100_000
BATCH = 100          # datagrams sent before the endpoint is drained (well inside the socket buffer)


class Draw:
    """The fuzz's seeded draws (Python's random.Random: a scalar draw costs ~0.1 us, numpy's Generator ~2 us, and
    the flood makes about two million of them)."""
    EXTREMES = (math.nan, math.inf, -math.inf, 1e38, -1e38, 0.0)

    def __init__(self, seed: int):
        self.r = random.Random(seed)

    def u(self, n: int) -> int:
        """An integer in [0, n)."""
        return self.r.randrange(n)

    def i32(self) -> int:
        return self.r.randrange(-2**31, 2**31)

    def f(self) -> float:
        """A float field: NaN, +-inf, +-1e38, 0 or an ordinary value, each kind equally likely."""
        k = self.r.randrange(len(self.EXTREMES) + 1)
        return self.EXTREMES[k] if k < len(self.EXTREMES) else self.r.gauss(0.0, 1e3)

    def pick(self, values):
        return values[self.r.randrange(len(values))]

    def bytes(self, n: int) -> bytes:
        return self.r.randbytes(n)


# Well-formed frames with hostile contents: NaN targets, broken missions, bad parameter writes. Each is a builder,
# so a datagram draws only the messages it sends.
HOSTILE = [
    lambda d: M.MAVLink_set_position_target_local_ned_message(0, 1, 1, d.u(30), d.u(65536), *(d.f() for _ in range(11))),
    lambda d: M.MAVLink_set_position_target_global_int_message(0, 1, 1, d.u(30), d.u(65536), d.i32(), d.i32(), d.f(),
                                                               d.f(), d.f(), d.f(), 0, 0, 0, d.f(), d.f()),
    lambda d: M.MAVLink_set_attitude_target_message(0, 1, 1, d.u(256), [d.f(), d.f(), d.f(), d.f()], d.f(), d.f(),
                                                    d.f(), d.f()),
    lambda d: M.MAVLink_manual_control_message(1, *(d.u(65536) - 32768 for _ in range(4)), 0),
    lambda d: M.MAVLink_param_set_message(1, 1, d.bytes(16), d.f(), d.u(12)),
    # a real name with values out of its range (a value in range would rightly be set)
    lambda d: M.MAVLink_param_set_message(1, 1, b"FS_GCS_TIMEOUT", d.pick((math.nan, math.inf, -math.inf, 1e38, -1.0)), 9),
    lambda d: M.MAVLink_param_set_message(1, 1, b"SYSID_SW_TYPE", d.f(), 2),
    lambda d: M.MAVLink_mission_count_message(1, 1, d.u(65536), d.u(4)),
    lambda d: M.MAVLink_mission_item_int_message(1, 1, d.u(65536), d.u(40), d.u(65536), 0, 1, d.f(), d.f(), d.f(),
                                                 d.f(), d.i32(), d.i32(), d.f(), 0),
    lambda d: M.MAVLink_mission_request_int_message(1, 1, d.u(65536), d.u(256)),
    lambda d: M.MAVLink_mission_set_current_message(1, 1, d.u(65536)),
    lambda d: M.MAVLink_command_long_message(1, 1, d.pick((176, 178, 115, 245, 511, 512, 510, 300, 17, 21, d.u(65536))),
                                             0, *(d.f() for _ in range(7))),
    lambda d: M.MAVLink_request_data_stream_message(1, 1, d.u(256), d.u(65536), 1),
    lambda d: M.MAVLink_file_transfer_protocol_message(0, 1, 1, list(d.bytes(251))),
    lambda d: M.MAVLink_set_mode_message(1, d.u(256), d.u(2**32)),
    lambda d: M.MAVLink_command_long_message(7, 1, 400, 0, 1, 21196, 0, 0, 0, 0, 0),     # another system's arm
]


def _ftp_open(d: Draw) -> list:
    """An FTP OpenFileRO of a random path in a random session, never terminated."""
    path = d.pick((b"@PARAM/param.pck", b"@MISSION/mission.dat", b"/etc/passwd", b"\xff" * 40))
    header = bytes([0, 0, d.u(256), 4, len(path), 0, 0, 0, 0, 0, 0, 0])
    return list((header + path).ljust(251, b"\0"))


# Protocol steps out of order: a lying MISSION_COUNT then items from the wrong end, FTP sessions opened and never
# closed, PARAM_SET of every MAV_PARAM_TYPE for a real name (`name`), SETUP_SIGNING with a junk key.
SEQUENCES = [
    lambda d, name: M.MAVLink_mission_count_message(1, 1, 1 + d.u(65535), 0),
    lambda d, name: M.MAVLink_mission_item_int_message(1, 1, d.u(65536), 0, 16, 0, 1, 0, 0, 0, 0, 0, 0, 1.0, 0),
    lambda d, name: M.MAVLink_mission_ack_message(1, 1, d.u(256), 0),
    lambda d, name: M.MAVLink_file_transfer_protocol_message(0, 1, 1, _ftp_open(d)),
    lambda d, name: M.MAVLink_param_set_message(1, 1, name, d.pick((math.nan, math.inf, -math.inf, 1e38, -1e38)),
                                                1 + d.u(10)),
    lambda d, name: M.MAVLink_setup_signing_message(1, 1, list(d.bytes(32)), d.u(2**48)),
    lambda d, name: M.MAVLink_param_request_list_message(1, 1),
    lambda d, name: M.MAVLink_mission_request_list_message(1, 1, 0),
]


def hostile_messages(d: Draw) -> list:
    return [build(d) for build in HOSTILE]


def hostile_sequences(d: Draw, names: list[str]) -> list:
    name = d.pick(names).encode()
    return [build(d, name) for build in SEQUENCES]


class FreshGroundStation:
    """A ground station on a new socket (a new source port on the same link), parsing what comes back."""

    def __init__(self, address):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.address = address
        self.out = Out()
        self.mav = M.MAVLink(self.out, 255, 190)
        self.parser = M.MAVLink(None)
        self.seen: list = []

    def send(self, msg) -> None:
        self.mav.send(msg)
        self.sock.sendto(self.out.frames.pop(), self.address)

    def read(self) -> None:
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                return
            self.seen.extend(self.parser.parse_buffer(data) or [])

    def until(self, v, predicate, sim_s: float = 5.0):
        """Step the vehicle until a received message satisfies predicate (beating at 1 Hz meanwhile)."""
        t_end = v.time_s + sim_s
        next_beat = v.time_s
        while v.time_s < t_end:
            if v.time_s >= next_beat:
                self.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3))
                next_beat += 1.0
            v.run(0.02)
            self.read()
            for m in self.seen:
                if predicate(m):
                    return m
        return None


def _flood(d: Draw, mav, out, good, names, send) -> int:
    """Send one hostile datagram through send(data); returns how many were sent (1)."""
    kind = d.u(5)
    if kind == 0:                                      # random bytes
        return send(d.bytes(d.u(300)))
    if kind == 1:                                      # a valid frame with flipped bits
        frame = bytearray(d.pick(good))
        for _ in range(1 + d.u(3)):
            frame[d.u(len(frame))] ^= 1 << d.u(8)
        return send(bytes(frame))
    if kind == 2:                                      # valid frames, hostile content
        for _ in range(4):
            mav.send(d.pick(HOSTILE)(d))
    elif kind == 3:                                    # protocol steps out of order
        name = d.pick(names).encode()
        for _ in range(3):
            mav.send(d.pick(SEQUENCES)(d, name))
    else:                                              # truncated or concatenated frames
        frame = d.pick(good)
        return send(frame[:d.u(len(frame))] + good[0])
    data = b"".join(out.frames)
    out.frames.clear()
    return send(data)


@pytest.mark.filterwarnings("error")
def test_fuzz_flood_changes_nothing_and_a_fresh_ground_station_still_flies_it(caplog):
    """100,000 hostile datagrams, every one read (the endpoint is drained after each batch, so the kernel
    drops none), with numpy's warnings as errors: a NaN reaching arithmetic would be a handler error."""
    caplog.set_level(logging.WARNING)
    d = Draw(20240604)
    v = SimulatedVehicle(eta=[0, 0, 2.0, 0, 0, 0])
    ep, s = polled_endpoint(v, rcvbuf=1 << 20)
    v.params.set("MAV_RX_PEER_MAX", 0)         # every datagram parsed: the receive budget would drop most
    address = ep.links[0].local_address
    try:
        v.run(2.0)
        params_before = dict(v.params.items())
        mission_before = v.mission.items
        names = list(v.params.names())
        out = Out()
        mav = M.MAVLink(out, 255, 190)
        good = []
        for m in hostile_messages(d) + hostile_sequences(d, names):
            mav.send(m)
            good.append(out.frames.pop())

        def send(data: bytes) -> int:
            s.sendto(data, address)
            return 1

        t0, cpu0 = time.perf_counter(), time.process_time()
        sent = 0
        while sent < N_DATAGRAMS:
            for _ in range(BATCH):
                sent += _flood(d, mav, out, good, names, send)
            while ep.wait(0.0):                      # drain: every datagram of the batch is read
                ep.poll(v.time_s)
            v.run(0.02)                               # one control tick and its poll
        wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        stats = ep.links[0].stats
        print(f"\nfuzz: {sent} datagrams in {wall:.1f} s wall, {cpu:.1f} s CPU (both sides), {stats.datagrams} read, "
              f"{stats.messages} frames accepted, {stats.bad_frames} bad, {stats.unknown_ids} unknown")
        assert stats.datagrams == sent
        assert ep.counts["handler_errors"] == 0, ep.last_error
        assert stats.bad_frames > 10_000 and stats.messages > 10_000
        # nothing changed: parameters, mission, arming (another system's arm was ignored); state bounded
        assert dict(v.params.items()) == params_before
        assert v.mission.items == mission_before or len(v.mission) == 0
        assert not v.armed
        assert len(ep.links[0].peers) <= MAX_PEERS_PER_LINK and len(ep.ftp._sessions) <= MAX_SESSIONS
        while True:                                   # the flood's socket is done with
            try:
                s.recv(65535)
            except BlockingIOError:
                break
        # a fresh ground station on the same link: heartbeat, parameter read, command ACK, attitude, goto
        gcs = FreshGroundStation(address)
        try:
            assert gcs.until(v, lambda m: m.get_type() == "HEARTBEAT") is not None
            gcs.send(M.MAVLink_param_request_read_message(1, 1, b"FS_GCS_TIMEOUT", -1))
            value = gcs.until(v, lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == "FS_GCS_TIMEOUT")
            assert value is not None and value.param_value == params_before["FS_GCS_TIMEOUT"]
            gcs.send(M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
            ack = gcs.until(v, lambda m: m.get_type() == "COMMAND_ACK" and m.command == 400)
            assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED and v.armed
            attitude = gcs.until(v, lambda m: m.get_type() == "ATTITUDE")
            assert attitude is not None and all(math.isfinite(x) for x in (attitude.roll, attitude.pitch,
                                                                            attitude.yaw))
            gcs.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_DO_SET_MODE, 0, 1, 4, 0, 0, 0, 0, 0))
            assert gcs.until(v, lambda m: m.get_type() == "COMMAND_ACK" and m.command == M.MAV_CMD_DO_SET_MODE
                             and m.result == M.MAV_RESULT_ACCEPTED) is not None
            gcs.send(M.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, M.MAV_FRAME_LOCAL_NED, 0b110111111000, 1.0, 0.0, 2.5, 0, 0, 0, 0, 0, 0, 0, 0))
            target = np.array([1.0, 0.0, 2.5])
            gcs.until(v, lambda m: np.linalg.norm(v.truth.eta[:3] - target) < 0.3, sim_s=30.0)
            assert np.linalg.norm(v.truth.eta[:3] - target) < 0.3
        finally:
            gcs.sock.close()
        problems = [r for r in caplog.records if r.levelno >= logging.WARNING]
        assert not problems, problems[:3]
    finally:
        s.close()
        ep.close()


def test_ten_thousand_spoofed_source_ports_do_not_grow_memory():
    """Each spoofed port opens an FTP session, asks for the parameter list and starts a mission upload;
    the per-peer state stays capped, so traced memory after 10,000 ports is what it was after 1,000."""
    v = SimulatedVehicle()
    ep = MavlinkEndpoint(v, ["udpin:127.0.0.1:0"])
    v.params.set("MAV_RX_PEER_MAX", 0)         # every port becomes a peer (the budget would drop most)
    address = ep.links[0].local_address
    out = Out()
    mav = M.MAVLink(out, 255, 190)
    for m in (M.MAVLink_file_transfer_protocol_message(0, 1, 1, _ftp_open(Draw(7))),
              M.MAVLink_param_request_list_message(1, 1),
              M.MAVLink_mission_count_message(1, 1, 50, 0)):
        mav.send(m)
    frames = b"".join(out.frames)
    tracemalloc.start()
    try:
        sizes = {}
        for i in range(1, 10_001):
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                s.bind(("127.0.0.1", 0))
                s.sendto(frames, address)
            if i % 50 == 0:
                while ep.wait(0.0):
                    ep.poll(v.time_s)
            if i in (1000, 10_000):
                gc.collect()
                sizes[i] = tracemalloc.get_traced_memory()[0]
        print(f"\ntraced memory after 1,000 ports {sizes[1000] / 1e3:.0f} kB, after 10,000 "
              f"{sizes[10_000] / 1e3:.0f} kB; {ep.links[0].stats.datagrams} datagrams read")
        assert ep.links[0].stats.datagrams > 9000
        assert len(ep.links[0].peers) <= MAX_PEERS_PER_LINK
        assert len(ep.ftp._sessions) <= MAX_SESSIONS and len(ep.params_protocol._streams) <= MAX_PEERS_PER_LINK
        assert sizes[10_000] - sizes[1000] < 200_000
    finally:
        tracemalloc.stop()
        ep.close()


def test_sockets_looked_at_once_per_receive_interval_unless_wait_saw_them_readable(monkeypatch):
    import autopilot.mavlink.endpoint as endpoint_module
    monkeypatch.setattr(endpoint_module, "RECEIVE_INTERVAL_S", 1e9)     # only the first poll and wait() read
    v = SimulatedVehicle()
    ep = MavlinkEndpoint(v, ["udpin:127.0.0.1:0"])
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(2.0)
    try:
        out = Out()
        mav = M.MAVLink(out, 255, 190)
        ep.poll(v.time_s)
        mav.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1, 0, 0, 0, 0, 0, 0))
        s.sendto(out.frames.pop(), ep.links[0].local_address)
        time.sleep(0.05)
        ep.poll(v.time_s)
        assert ep.counts["commands"] == 0                   # within the interval: not looked at
        assert ep.wait(1.0) is True
        ep.poll(v.time_s)
        assert ep.counts["commands"] == 1
        parser = M.MAVLink(None)
        msgs = parser.parse_buffer(s.recv(65535)) or []
        assert any(m.get_type() == "COMMAND_ACK" and m.result == M.MAV_RESULT_ACCEPTED for m in msgs)
    finally:
        s.close(), ep.close()


def test_at_max_speed_frames_are_read_within_the_simulated_time_bound(monkeypatch):
    """Without wait() and with the wall-time interval never passing (as at --speedup max on a fast
    machine), a frame is still read within RECEIVE_MAX_SIM_S of simulated time."""
    import autopilot.mavlink.endpoint as endpoint_module
    monkeypatch.setattr(endpoint_module, "RECEIVE_INTERVAL_S", 1e9)
    v = SimulatedVehicle()
    ep, s = polled_endpoint(v)
    v.params.set("MAV_RX_PEER_MAX", 0)         # every datagram parsed: the receive budget would drop most
    try:
        v.run(1.0)
        out = Out()
        mav = M.MAVLink(out, 255, 190)
        mav.send(M.MAVLink_command_long_message(1, 1, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 0, 1, 0, 0, 0, 0, 0, 0))
        s.sendto(out.frames.pop(), ep.links[0].local_address)
        time.sleep(0.05)
        t_sent = v.time_s
        while ep.counts["commands"] == 0 and v.time_s < t_sent + 1.0:
            v.run(0.02)
        assert ep.counts["commands"] == 1
        assert v.time_s - t_sent <= endpoint_module.RECEIVE_MAX_SIM_S + 0.02 + 1e-9
    finally:
        s.close(), ep.close()
