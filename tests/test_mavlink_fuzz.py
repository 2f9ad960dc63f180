"""Fuzz: tens of thousands of random, mutated and hostile datagrams into a real socket, after which the
vehicle still answers, its state is unchanged, and it still flies. Seeded, so every run sends the same bytes.

The vehicle is stepped in this thread (no pacing) so the flood is deterministic and the loop's own
timing under the flood can be measured (printed, not asserted: timing belongs to bench/)."""
from __future__ import annotations

import math
import socket
import time

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink import MavlinkEndpoint
from sim.sitl import SimulatedVehicle

M = mavlink
N_DATAGRAMS = 30_000


class Out:
    def __init__(self):
        self.frames = []

    def write(self, b):
        self.frames.append(bytes(b))


def hostile_messages(rng):
    """Well-formed frames with hostile contents: NaN targets, broken missions, bad parameter writes."""
    nan, inf = math.nan, math.inf
    f = lambda: float(rng.choice([nan, inf, -inf, 1e38, -1e38, 0.0, rng.normal() * 1e3]))  # noqa: E731
    i32 = lambda: int(rng.integers(-2**31, 2**31))  # noqa: E731
    return [
        M.MAVLink_set_position_target_local_ned_message(0, 1, 1, int(rng.integers(0, 30)), int(rng.integers(0, 65536)),
                                                        f(), f(), f(), f(), f(), f(), f(), f(), f(), f(), f()),
        M.MAVLink_set_position_target_global_int_message(0, 1, 1, int(rng.integers(0, 30)), int(rng.integers(0, 65536)),
                                                         i32(), i32(), f(), f(), f(), f(), 0, 0, 0, f(), f()),
        M.MAVLink_set_attitude_target_message(0, 1, 1, int(rng.integers(0, 256)), [f(), f(), f(), f()], f(), f(), f(), f()),
        M.MAVLink_manual_control_message(1, int(rng.integers(-32768, 32768)), int(rng.integers(-32768, 32768)),
                                         int(rng.integers(-32768, 32768)), int(rng.integers(-32768, 32768)), 0),
        M.MAVLink_param_set_message(1, 1, bytes(rng.integers(0, 256, 16, dtype=np.uint8)), f(),
                                    int(rng.integers(0, 12))),
        M.MAVLink_param_set_message(1, 1, b"FS_GCS_TIMEOUT", f(), 9),
        M.MAVLink_param_set_message(1, 1, b"SYSID_SW_TYPE", f(), 2),
        M.MAVLink_mission_count_message(1, 1, int(rng.integers(0, 65536)), int(rng.integers(0, 4))),
        M.MAVLink_mission_item_int_message(1, 1, int(rng.integers(0, 65536)), int(rng.integers(0, 40)),
                                           int(rng.integers(0, 65536)), 0, 1, f(), f(), f(), f(), i32(), i32(), f(), 0),
        M.MAVLink_mission_request_int_message(1, 1, int(rng.integers(0, 65536)), int(rng.integers(0, 256))),
        M.MAVLink_mission_set_current_message(1, 1, int(rng.integers(0, 65536))),
        M.MAVLink_command_long_message(1, 1, int(rng.choice([176, 178, 115, 245, 511, 512, 510, 300, 17, 21,
                                                             int(rng.integers(0, 65536))])),
                                       0, f(), f(), f(), f(), f(), f(), f()),
        M.MAVLink_request_data_stream_message(1, 1, int(rng.integers(0, 256)), int(rng.integers(0, 65536)), 1),
        M.MAVLink_file_transfer_protocol_message(0, 1, 1, list(rng.integers(0, 256, 251, dtype=np.uint8))),
        M.MAVLink_set_mode_message(1, int(rng.integers(0, 256)), int(rng.integers(0, 2**32))),
        M.MAVLink_command_long_message(7, 1, 400, 0, 1, 21196, 0, 0, 0, 0, 0),     # another system's arm
    ]


def test_fuzz_flood_changes_nothing_and_the_vehicle_still_answers_and_flies():
    rng = np.random.default_rng(20240604)
    v = SimulatedVehicle(eta=[0, 0, 2.0, 0, 0, 0])
    ep = MavlinkEndpoint(v, ["udpin:127.0.0.1:0"])
    v.control_hooks.append(lambda vv: ep.poll(vv.time_s))
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    address = ep.links[0].local_address
    try:
        v.run(2.0)
        params_before = dict(v.params.items())
        mission_before = v.mission.items
        out = Out()
        mav = M.MAVLink(out, 255, 190)
        good = []
        for m in hostile_messages(rng):
            mav.send(m)
            good.append(out.frames.pop())
        tick_wall = []
        sent = 0
        while sent < N_DATAGRAMS:
            for _ in range(200):
                kind = rng.integers(0, 4)
                if kind == 0:                                  # random bytes
                    data = rng.integers(0, 256, int(rng.integers(0, 300)), dtype=np.uint8).tobytes()
                elif kind == 1:                                # a valid frame with flipped bits
                    frame = bytearray(good[int(rng.integers(0, len(good)))])
                    for _ in range(int(rng.integers(1, 4))):
                        frame[int(rng.integers(0, len(frame)))] ^= 1 << int(rng.integers(0, 8))
                    data = bytes(frame)
                elif kind == 2:                                # valid frame, hostile content
                    for m in hostile_messages(rng):
                        mav.send(m)
                    data = b"".join(out.frames[:4])
                    out.frames.clear()
                else:                                           # truncated or concatenated frames
                    frame = good[int(rng.integers(0, len(good)))]
                    data = frame[:int(rng.integers(0, len(frame)))] + good[0]
                try:
                    s.sendto(data, address)
                except BlockingIOError:
                    pass
                sent += 1
            t0 = time.perf_counter()
            v.run(0.02)                                       # one control tick and its poll
            tick_wall.append(time.perf_counter() - t0)
        for _ in range(100):
            v.run(0.02)
        stats = ep.links[0].stats
        print(f"\nfuzz: {sent} datagrams, {stats.messages} frames accepted, {stats.bad_frames} bad, "
              f"{stats.unknown_ids} unknown; tick p50 {np.median(tick_wall) * 1e3:.2f} ms, "
              f"max {max(tick_wall) * 1e3:.2f} ms")
        assert ep.counts["handler_errors"] == 0, ep.last_error
        assert stats.bad_frames > 1000 and stats.messages > 1000
        # nothing changed: parameters, mission, arming (another system's arm was ignored)
        assert dict(v.params.items()) == params_before
        assert v.mission.items == mission_before or len(v.mission) == 0
        assert not v.armed
        # the vehicle still answers a well-formed command ...
        while True:
            try:
                s.recv(65535)
            except BlockingIOError:
                break
        mav.send(M.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
        s.sendto(out.frames.pop(), address)
        ack = None
        deadline = time.monotonic() + 5
        parser = M.MAVLink(None)
        while ack is None and time.monotonic() < deadline:
            v.run(0.02)
            try:
                data = s.recv(65535)
            except BlockingIOError:
                continue
            for m in parser.parse_buffer(data) or []:
                if m.get_type() == "COMMAND_ACK" and m.command == 400:
                    ack = m
        assert ack is not None and ack.result == M.MAV_RESULT_ACCEPTED and v.armed
        # ... and flies: a GUIDED target is reached (the GCS keeps beating, or its failsafe would disarm)
        v.tick_hooks.append(lambda vv: vv.gcs_heartbeat())
        assert v.set_mode("GUIDED").ok
        assert v.set_target(position=(1.0, 0.0, 2.5)).ok
        v.run(30.0)
        assert np.linalg.norm(v.truth.eta[:3] - np.array([1.0, 0.0, 2.5])) < 0.3
    finally:
        s.close()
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
    ep = MavlinkEndpoint(v, ["udpin:127.0.0.1:0"])
    v.control_hooks.append(lambda vv: ep.poll(vv.time_s))
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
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
