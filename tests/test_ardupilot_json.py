"""ArduPilot's JSON SITL interface, written from the protocol as ArduSub V4.7.0-dev SITL speaks it (ArduPilot
libraries/SITL/SIM_JSON.cpp, measured against a running SITL; no ArduSub needed).

Real UDP sockets on 127.0.0.1 play SITL's side: 40- and 72-byte servo frames, the reply's exact text
shape, one answer per frame, repeats, restarts, malformed packets, and the motor table both ways (a
frame of PWM gives the wrench the table says, and above/below 1500 us the opposite).
"""
from __future__ import annotations

import contextlib
import json
import math
import re
import socket
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gcs_tools import telemetry as gcs
from gcs_tools.processes import free_port
from sim.ardupilot_json import (FRAMES, MAX_DT_S, FrameMismatch, JsonServer, Lockstep, commands_from_pwm,
                                encode_reply, format_reply, motor_map, parse_address, servo_packet)
from sim.kinematics import rotation_from_quat
from sim.plant import Plant
from sim.vehicle import load_vehicle

ROOT = Path(__file__).resolve().parents[1]
REQUIRED = ("timestamp", "imu", "position", "velocity", "quaternion")


def lockstep(vehicle="bluerov2_heavy", depth=5.0, seafloor=50.0, **kw) -> Lockstep:
    plant = Plant(vehicle, sensors=False, seafloor_depth=seafloor)
    return Lockstep(plant, motor_map(plant.vehicle), eta0=(0, 0, depth, 0, 0, 0), **kw)


class Sitl:
    """SITL's side of the link: a UDP socket on an ephemeral port sending servo frames to the server."""

    def __init__(self, server: JsonServer):
        self.server = server
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.0)

    def send(self, data: bytes) -> list[bytes]:
        """Send one datagram, let the server answer what is waiting, return every datagram that came back."""
        self.sock.sendto(data, self.server.address)
        self.server.poll(1.0)
        return self.drain()

    def drain(self) -> list[bytes]:
        got = []
        while True:
            try:
                got.append(self.sock.recv(4096))
            except BlockingIOError:
                return got

    def close(self):
        self.sock.close()


@pytest.fixture
def link():
    server = JsonServer(lockstep(repeat_silence_s=0.3), ("127.0.0.1", 0))
    sitl = Sitl(server)
    yield sitl
    sitl.close()
    server.close()


def neutral(n=16):
    return [1500] * 8 + [1000] * (n - 8)


def parse(reply: bytes) -> dict:
    # SITL parses the text between the last two newlines
    assert reply.startswith(b"\n{") and reply.endswith(b"}\n") and reply.count(b"\n") == 2, reply
    return json.loads(reply)


@pytest.mark.parametrize("channels", [16, 32], ids=["40-byte", "72-byte"])
def test_each_frame_is_answered_once_with_the_state_sitl_parses(link, channels):
    packet = servo_packet(0, neutral(channels), frame_rate=400)
    assert len(packet) == {16: 40, 32: 72}[channels]
    replies = link.send(packet)
    assert len(replies) == 1
    text = replies[0].decode()
    assert " " not in text and "nan" not in text.lower() and "inf" not in text.lower() and "e" not in re.sub(
        r'"[a-z_0-9]+"', "", text), text             # no spaces, no NaN/Inf, no exponents: SITL's text search
    assert text.index('"imu"') < text.index('"gyro"') < text.index('"accel_body"')   # the section before its keys
    state = parse(replies[0])
    assert list(state) == [*REQUIRED, "rng_1"]
    assert state["timestamp"] == pytest.approx(1 / 400, abs=1e-9)     # one step of 1/frame_rate from 0
    assert state["position"][2] == pytest.approx(5.0, abs=1e-3)       # the initial depth
    assert state["quaternion"] == pytest.approx([1, 0, 0, 0], abs=1e-6)
    ax, ay, az = state["imu"]["accel_body"]
    assert abs(ax) < 1e-6 and abs(ay) < 1e-6 and -10.0 < az < -9.5   # specific force at rest, level
    assert state["rng_1"] == pytest.approx(45.0, abs=1e-3)            # 50 m floor, 5 m deep
    for k in range(1, 20):                                            # lockstep: each next frame one step
        (reply,) = link.send(servo_packet(k, neutral(channels), frame_rate=400))
        assert parse(reply)["timestamp"] == pytest.approx((k + 1) / 400, abs=1e-9)
    time.sleep(0.05)
    assert link.drain() == []                                         # never a second answer
    assert link.server.lockstep.stats.stepped == 20


def test_frame_rate_sets_the_step_within_bounds(link):
    for k, (rate, dt) in enumerate(((1200, 1 / 1200), (0, MAX_DT_S), (50, MAX_DT_S), (60000, 1 / 4000))):
        before = link.server.lockstep.t
        link.send(servo_packet(k, neutral(), frame_rate=rate))
        assert link.server.lockstep.t - before == pytest.approx(dt, abs=1e-12)


def test_a_repeated_frame_is_answered_again_only_after_a_silence(link):
    (first,) = link.send(servo_packet(7, neutral()))
    t = link.server.lockstep.t
    assert link.send(servo_packet(7, neutral())) == []          # at once: a duplicate, not answered (no lag)
    time.sleep(0.35)                                            # silence longer than repeat_silence_s
    assert link.send(servo_packet(7, neutral())) == [first]     # SITL's resend: the same answer, no step
    assert link.server.lockstep.t == t
    stats = link.server.lockstep.stats
    assert (stats.stepped, stats.duplicates, stats.repeated) == (1, 1, 1)


def test_a_frame_count_that_starts_over_resets_the_vehicle(link):
    down = [1500] * 4 + [1800] * 4 + [1000] * 8                 # motors 5-8 push down
    for k in range(400):
        (reply,) = link.send(servo_packet(100 + k, down, frame_rate=400))
    moved = parse(reply)
    assert moved["position"][2] > 5.2 and moved["velocity"][2] > 0.1
    (reply,) = link.send(servo_packet(3, neutral(), frame_rate=400))       # ArduPilot restarted
    state = parse(reply)
    assert state["timestamp"] == pytest.approx(1 / 400)                     # SITL's clock back to 0
    assert state["position"][2] == pytest.approx(5.0, abs=1e-3) and abs(state["velocity"][2]) < 0.01
    assert link.server.lockstep.stats.resets == 1
    assert link.server.lockstep.plant.battery.consumed_ah < 1e-4          # the battery is fresh again


def test_frames_from_a_new_source_are_a_restarted_ardupilot(link):
    for k in range(50):
        link.send(servo_packet(k, neutral()))
    other = Sitl(link.server)                          # a new SITL process: another ephemeral port
    try:
        (reply,) = other.send(servo_packet(60, neutral(), frame_rate=400))
    finally:
        other.close()
    assert parse(reply)["timestamp"] == pytest.approx(1 / 400)
    assert link.server.lockstep.stats.resets == 1


@pytest.mark.parametrize("packet", [b"", b"\x1aH", servo_packet(1, neutral())[:39], servo_packet(1, neutral()) + b"\0",
                                    b"\x00\x00" + servo_packet(1, neutral())[2:],       # wrong magic
                                    servo_packet(1, neutral(32))[:40],                  # 32-channel magic, 40 bytes
                                    b'{"pwm": [1500]}' * 3],
                         ids=["empty", "short", "39", "41", "magic", "mixed", "text"])
def test_malformed_packets_are_counted_and_ignored(link, packet):
    assert link.send(packet) == []
    assert link.server.lockstep.stats.malformed == 1 and link.server.lockstep.t == 0.0
    (reply,) = link.send(servo_packet(1, neutral()))           # the link still works
    assert parse(reply)["timestamp"] > 0


def test_a_non_finite_state_is_a_loud_error_and_nothing_is_sent(link):
    link.server.lockstep.plant.reset([0, 0, 5, 0, 0, 0], [1e200, 0, 0, 0, 0, 1e200])   # will overflow
    link.sock.sendto(servo_packet(1, neutral()), link.server.address)
    with pytest.raises(FloatingPointError, match="no longer finite"):
        link.server.poll(1.0)
    time.sleep(0.05)
    assert link.drain() == []


def test_the_rangefinder_needs_a_sea_floor():
    assert "rng_1" not in parse(lockstep(seafloor=None).handle(servo_packet(0, neutral()), "a"))
    assert "rng_1" not in parse(lockstep(rangefinder=False).handle(servo_packet(0, neutral()), "a"))


def test_the_compiled_reply_equals_the_readable_one():
    rng = np.random.default_rng(3)
    buf = np.zeros(512, np.uint8)
    for _ in range(3000):
        felt = rng.normal(0.0, 1.0, 17) * 10.0 ** rng.uniform(-10, 6, 17)
        felt[16] = math.nan if rng.random() < 0.3 else abs(felt[16])
        t, rangefinder = min(abs(float(felt[0])) * 1e3, 9e8), bool(rng.random() < 0.7)
        assert bytes(buf[:encode_reply(t, felt, rangefinder, buf)]) == format_reply(t, felt.tolist(), rangefinder)
    assert format_reply(1.5, [-0.000000001, *[0.0] * 15, 2.0], True).startswith(b'\n{"timestamp":1.500000000,'
                                                                                 b'"imu":{"gyro":[0.00000000,')


# ----- the motor table (ArduPilot's AP_Motors6DOF.cpp) -----------------------------------------------------
# For PWM above 1500 on motor n alone: the sign of each wrench component the table says (X, Y, Z, K, M, N);
# 0 where it says nothing (a horizontal thruster 8.5 cm below the CG also rolls and pitches a little).
TABLE = {"vectored_6dof": {1: (-1, 1, 0, 0, 0, 1), 2: (-1, -1, 0, 0, 0, -1), 3: (1, 1, 0, 0, 0, -1),
                           4: (1, -1, 0, 0, 0, 1), 5: (0, 0, 1, 1, -1, 0), 6: (0, 0, 1, -1, -1, 0),
                           7: (0, 0, 1, 1, 1, 0), 8: (0, 0, 1, -1, 1, 0)},
         "vectored": {1: (-1, 1, 0, 0, 0, 1), 2: (-1, -1, 0, 0, 0, -1), 3: (1, 1, 0, 0, 0, -1),
                      4: (1, -1, 0, 0, 0, 1), 5: (0, 0, 1, 1, 0, 0), 6: (0, 0, 1, -1, 0, 0)}}


def wrench_of(vehicle, motors, motor: int, pwm: int) -> np.ndarray:
    """tau = B f of the steady thrust a PWM on one motor gives (the thruster model of the plant)."""
    plant = Plant(vehicle, sensors=False)
    pwms = np.full(len(motors.thruster), 1500, dtype=np.uint16)
    pwms[motor - 1] = pwm
    u = np.zeros(len(vehicle.thrusters))
    commands_from_pwm(pwms, motors.thruster, motors.sign, u)
    out = np.zeros(17)
    for _ in range(100):                        # 0.5 s: five thruster time constants
        plant.step_felt(0.005, u, out)
    return vehicle.configuration_matrix() @ plant.thrust_n


@pytest.mark.parametrize("name,frame", [("bluerov2_heavy", "vectored_6dof"), ("bluerov2", "vectored")])
def test_a_frame_of_pwm_gives_the_wrench_the_table_says(name, frame):
    vehicle = load_vehicle(name)
    motors = motor_map(vehicle)
    assert motors.frame == frame and len(FRAMES[frame]) == len(TABLE[frame])
    for motor, signs in TABLE[frame].items():
        for pwm, way in ((1750, 1), (1250, -1)):             # both ways: above and below neutral
            tau = wrench_of(vehicle, motors, motor, pwm)
            for k, s in enumerate(signs):
                if s:                  # the table's effect, in its direction
                    assert np.sign(tau[k]) == way * s, (motor, pwm, k, tau.round(3).tolist())
                elif k < 3:            # no force along an axis the table does not name (moments: the arms'
                    assert abs(tau[k]) < 1e-9, (motor, pwm, k, tau.round(3).tolist())   # offsets add some)


def test_pwm_outside_the_servo_range_is_no_thrust_and_the_ends_are_full():
    motors = motor_map(load_vehicle("bluerov2_heavy"))
    u = np.ones(8)
    commands_from_pwm(np.array([0, 999, 2001, 65535, 1500, 1000, 2000, 1900], np.uint16), motors.thruster,
                      motors.sign, u)
    assert u.tolist() == [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, -1.0, -1.0]     # motors are reversed on the Heavy
    commands_from_pwm(np.array([1100, 1900, 1300, 1700] * 2, np.uint16), motors.thruster, motors.sign, u)
    assert u.tolist() == [1.0, -1.0, 0.5, -0.5] * 2


def test_a_vehicle_that_is_not_the_frame_is_refused_with_the_reason():
    with pytest.raises(FrameMismatch, match="paper_5thruster has 5 thrusters"):
        motor_map(load_vehicle("paper_5thruster"))
    heavy = load_vehicle("bluerov2_heavy")
    with pytest.raises(FrameMismatch, match="8 thrusters but ArduSub frame vectored drives 6"):
        motor_map(heavy, "vectored")
    t5 = heavy.thrusters[4]
    moved = replace(heavy, thrusters=(*heavy.thrusters[:4], replace(t5, position=np.array([0.12, -0.3, 0.0])),
                                      *heavy.thrusters[5:]))
    with pytest.raises(FrameMismatch, match=r"motor 5 \(front-right vertical"):
        motor_map(moved)
    tilted = replace(heavy, thrusters=(replace(heavy.thrusters[0], direction=np.array([1.0, 0.0, 0.0])),
                                       *heavy.thrusters[1:]))
    with pytest.raises(FrameMismatch, match="motor 1"):
        motor_map(tilted)


def test_addresses_parse_or_fail_clearly():
    assert parse_address("127.0.0.1:9012") == ("127.0.0.1", 9012)
    assert parse_address(":9003") == ("127.0.0.1", 9003) and parse_address("localhost") == ("localhost", 9002)
    for bad in ("127.0.0.1:x", "127.0.0.1:0", "h:70000"):
        with pytest.raises(ValueError):
            parse_address(bad)


# ----- the process: rov-vehicle --ardupilot-json -------------------------------------------------------------
@pytest.mark.slow
def test_rov_vehicle_refuses_a_vehicle_that_is_not_an_ardusub_frame():
    proc = subprocess.run([sys.executable, "-m", "sim.sitl", "--ardupilot-json", f"127.0.0.1:{free_port()}",
                           "--vehicle", "paper_5thruster", "--no-zenoh"], capture_output=True, text=True,
                          timeout=60, cwd=ROOT)
    assert proc.returncode == 2 and "paper_5thruster has 5 thrusters" in proc.stderr, proc.stderr
    proc = subprocess.run([sys.executable, "-m", "sim.sitl", "--ardupilot-json", "--mavlink", "udpout:1.2.3.4:1",
                           "--no-zenoh"], capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert proc.returncode == 2 and "--mavlink is for our autopilot" in proc.stderr, proc.stderr


@pytest.mark.slow
def test_rov_vehicle_serves_frames_and_publishes_the_truth_on_zenoh():
    port, endpoint = free_port(), f"tcp/127.0.0.1:{free_port(socket.SOCK_STREAM)}"
    proc = subprocess.Popen([sys.executable, "-m", "sim.sitl", "--ardupilot-json", f"127.0.0.1:{port}",
                             "--zenoh-listen", endpoint, "--depth", "3", "--current", "0.2,0,0", "--sysid", "4"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    got: list[gcs.Message] = []
    sitl = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sitl.bind(("127.0.0.1", 0))
    sitl.settimeout(1.0)
    try:
        for line in proc.stdout:                     # zenoh is open before the server says it serves
            if "ArduPilot JSON physics on udp" in line:
                break
        with gcs.subscribe(4, endpoint, got.append, topics="truth"):
            reply, k, deadline = None, 0, time.monotonic() + 60
            while time.monotonic() < deadline and not (got and got[-1].time_s > 0.5):
                sitl.sendto(servo_packet(k, neutral(), frame_rate=400), ("127.0.0.1", port))
                try:
                    reply = sitl.recv(4096)
                    k += 1
                except TimeoutError:
                    continue             # the process is still starting: SITL would resend too
        assert got and got[-1].time_s > 0.5, "no truth frames on zenoh"
        sitl.settimeout(0.3)
        with contextlib.suppress(TimeoutError):     # a late answer (a resend crossed it) is still queued
            while True:
                reply = sitl.recv(4096)
        state = parse(reply)
        truth = got[-1].fields
        assert truth["eta"][2] == pytest.approx(3.0, abs=0.05)             # --depth
        assert truth["current_ned"].tolist() == pytest.approx([0.2, 0, 0])  # --current
    finally:
        sitl.close()
        proc.terminate()
        out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    stepped = re.search(r"(\d+) frames stepped", out)
    assert stepped and int(stepped[1]) == round(state["timestamp"] * 400) and "0 malformed" in out, out


def test_step_felt_is_plant_step_with_what_the_autopilot_feels():
    a, b = Plant("bluerov2_heavy", sensors=False, current=(0.2, -0.1, 0.0)), Plant("bluerov2_heavy", sensors=False,
                                                                                   current=(0.2, -0.1, 0.0))
    for p in (a, b):
        p.reset([1, 2, 5, 0.1, -0.05, 0.3], [0.3, 0.1, 0.05, 0.02, -0.01, 0.1])
    u, out = np.array([0.5, -0.3, 0.2, 0.8, -0.6, 0.4, 0.1, -0.2]), np.zeros(17)
    for _ in range(200):
        a.step_felt(1 / 400, u, out)
        b.step(1 / 400, u)
    assert np.array_equal(a.state_vector, b.state_vector)
    s, g = a.truth(), a.vehicle.g
    R = rotation_from_quat(s.quaternion)
    v, w = s.nu[:3], s.nu[3:]
    assert out[0:3] == pytest.approx(w, abs=1e-12)
    assert out[3:6] == pytest.approx(s.nu_dot[:3] + np.cross(w, v) - R.T @ [0, 0, g], abs=1e-9)  # specific force
    assert out[6:9] == pytest.approx(s.eta[:3]) and out[12:16] == pytest.approx(s.quaternion)
    assert out[9:12] == pytest.approx(R @ v, abs=1e-12)                                          # NED velocity
    assert math.isnan(out[16])                                             # no sea floor
    assert a.battery.consumed_ah > 0 and b.battery.consumed_ah == 0      # step_felt draws on the battery


def test_the_ardusub_parameter_file_sets_what_the_reference_needs():
    lines = [ln.split("#")[0].split() for ln in (ROOT / "params" / "ardusub_json.parm").read_text().splitlines()]
    values = {ln[0]: float(ln[1]) for ln in lines if ln}
    assert values["BARO_SPEC_GRAV"] == 1.0247 and values["FRAME_CONFIG"] == 2 and values["SIM_RATE_HZ"] > 0


def test_the_compiled_frame_equals_the_readable_path():
    fast, readable = lockstep(), lockstep(fast=False)
    rng = np.random.default_rng(5)
    for k in range(600):
        channels = 16 if k % 3 else 32
        pwm = rng.integers(1050, 1950, channels)
        pwm[rng.random(channels) < 0.1] = rng.choice([0, 999, 2001, 65535])
        packet = servo_packet(k, pwm.tolist(), frame_rate=int(rng.choice([400, 1200, 50])))
        assert fast.handle(packet, "a") == readable.handle(packet, "a")
    assert np.array_equal(fast.plant.state_vector, readable.plant.state_vector)
    assert fast.plant.battery.consumed_ah == readable.plant.battery.consumed_ah > 0


def test_serving_in_place_is_handle():
    """JsonServer's path (the datagram received into Lockstep.rx, the reply left in Lockstep.buf, no copy of
    either) answers as handle() does: frames, a duplicate, a restart, a short and an over-long datagram."""
    by_copy, in_place = lockstep(), lockstep()
    packets = [servo_packet(k, [1500 + 10 * k] * 16, 400) for k in range(5)]
    packets += [packets[-1], servo_packet(0, [1600] * 32, 1200), b"\x1a\x48\x90\x01", bytes(300)]
    for packet in packets:
        n = len(packet)
        if n <= len(in_place.rx):
            in_place.rx[:n] = packet
            m = in_place.serve(n, "a")
            assert (bytes(in_place.buf[:m]) if m else None) == by_copy.handle(packet, "a")
        else:
            assert by_copy.handle(packet, "a") is None
    assert by_copy.stats.stepped == 6 and by_copy.stats.duplicates == 1 and by_copy.stats.resets == 1
    assert by_copy.stats.malformed == 2 and in_place.stats.malformed == 1
    assert np.array_equal(by_copy.plant.state_vector, in_place.plant.state_vector)
