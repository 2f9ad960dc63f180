"""ArduPilot's JSON SITL physics interface: our plant as the physics of a real ArduPilot (ArduSub) SITL.

The protocol as ArduSub V4.7.0-dev implements it (ArduPilot libraries/SITL/SIM_JSON.cpp; the facts below were
measured by running that SITL against a small external physics):
- SITL sends each servo frame as one UDP datagram from an ephemeral port, little-endian:
  uint16 magic 18458, uint16 frame_rate [Hz], uint32 frame_count, uint16 pwm[16] [us] (40 bytes); with
  SERVO_32_ENABLE magic 29569 and pwm[32] (72 bytes).
- The physics answers each frame once, to the frame's source address, with one JSON object between two
  newlines. SITL's parser is a text search, not JSON: no space after ':', the "imu" section before its
  keys, and never NaN or Inf (SITL dies of a floating-point exception). SITL's clock follows the
  differences of our `timestamp`s (starting from 0); a timestamp that goes back is a physics reset.
- SITL blocks until the reply and resends the same frame_count after 1 s of silence; every extra reply
  stays queued as permanent lag, so a repeated count is answered again only after a silence.

Lockstep here: each new frame advances the plant by one step of 1/frame_rate (clamped to
[MIN_DT_S, MAX_DT_S]) with the PWM mapped onto our thruster commands (MotorMap), and is answered exactly
once; a frame count that starts over, or a frame from another source address, is ArduPilot restarted:
the vehicle goes back to its initial state. Malformed packets are counted and ignored.
Frames: NED earth, body FRD; SI units, radians.
"""
from __future__ import annotations

import copy
import logging
import math
import socket
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from compiled import njit

from sim import _snapshot

log = logging.getLogger(__name__)

MAGIC_16, MAGIC_32 = 18458, 29569
_HEADER = struct.Struct("<HHI")                 # magic, frame_rate, frame_count
_RATE_COUNT = struct.Struct("<HI")              # the header after the magic
FRAME_SIZE = {MAGIC_16: _HEADER.size + 2 * 16, MAGIC_32: _HEADER.size + 2 * 32}   # 40 and 72 bytes
MIN_DT_S, MAX_DT_S = 1.0 / 4000.0, 0.005        # step bounds: 4 kHz down to the plant's own 5 ms limit
PWM_NEUTRAL_US, PWM_HALF_RANGE_US = 1500.0, 400.0   # ArduSub: 1100..1900 us is full reverse..forward
PWM_VALID_US = (1000, 2000)                     # outside (0 while SITL starts up): no thrust
DEFAULT_ADDRESS = ("127.0.0.1", 9002)


# ----- motors: ArduSub's AP_Motors6DOF order and directions ---------------------------------------------
@dataclass(frozen=True)
class Motor:
    """One ArduSub motor (SERVOn = pwm[n-1]): where it sits (sign of body x and y; 0 = on that axis or
    either) and the unit force it puts on the vehicle, body FRD, for PWM above 1500 us."""
    number: int
    where: str
    side_x: int
    side_y: int
    push: tuple[float, float, float]


_S = math.sqrt(0.5)
_HORIZONTAL = (Motor(1, "front-right horizontal, pushes back-right", 1, 1, (-_S, _S, 0.0)),
               Motor(2, "front-left horizontal, pushes back-left", 1, -1, (-_S, -_S, 0.0)),
               Motor(3, "rear-right horizontal, pushes forward-right", -1, 1, (_S, _S, 0.0)),
               Motor(4, "rear-left horizontal, pushes forward-left", -1, -1, (_S, -_S, 0.0)))
# ArduPilot's AP_Motors6DOF.cpp motor factors for these frames (PWM to thrusters), as ArduSub V4.7.0-dev SITL
# drives them
FRAMES: dict[str, tuple[Motor, ...]] = {
    "vectored_6dof": _HORIZONTAL + (Motor(5, "front-right vertical, pushes down", 1, 1, (0.0, 0.0, 1.0)),
                                    Motor(6, "front-left vertical, pushes down", 1, -1, (0.0, 0.0, 1.0)),
                                    Motor(7, "rear-right vertical, pushes down", -1, 1, (0.0, 0.0, 1.0)),
                                    Motor(8, "rear-left vertical, pushes down", -1, -1, (0.0, 0.0, 1.0))),
    "vectored": _HORIZONTAL + (Motor(5, "right vertical, pushes down", 0, 1, (0.0, 0.0, 1.0)),
                               Motor(6, "left vertical, pushes down", 0, -1, (0.0, 0.0, 1.0))),
}
FRAME_CONFIG = {"vectored": 1, "vectored_6dof": 2}      # ArduSub's FRAME_CONFIG for each
_ALIGNED = math.cos(math.radians(20.0))                 # a thruster within 20 deg of the motor's push


class FrameMismatch(ValueError):
    """The vehicle's thrusters are not the ArduSub frame's motors; the message says which and why."""


@dataclass(frozen=True)
class MotorMap:
    """ArduSub motor k (pwm[k]) drives our thruster thruster[k] with command sign[k] * (PWM - 1500) / 400."""
    frame: str
    thruster: np.ndarray        # int64, one per motor
    sign: np.ndarray            # float64, +1 or -1

    def describe(self, vehicle) -> str:
        return ", ".join(f"SERVO{k + 1}->{vehicle.thrusters[i].name}{'' if s > 0 else ' reversed'}"
                         for k, (i, s) in enumerate(zip(self.thruster.tolist(), self.sign.tolist())))


def _side(value: float) -> int:
    return 0 if abs(value) < 1e-6 else (1 if value > 0 else -1)


def motor_map(vehicle, frame: str | None = None) -> MotorMap:
    """Match the ArduSub frame's motors to the vehicle's thrusters by position and direction.

    frame: a key of FRAMES, or None for the frame with as many motors as the vehicle has thrusters.
    Raises FrameMismatch naming the motor that has no thruster (or the count that differs)."""
    thrusters = vehicle.thrusters
    if frame is None:
        frame = next((name for name, motors in FRAMES.items() if len(motors) == len(thrusters)), None)
        if frame is None:
            raise FrameMismatch(f"vehicle {vehicle.name} has {len(thrusters)} thrusters; ArduSub's frames here "
                                f"drive {', '.join(f'{len(m)} ({n})' for n, m in FRAMES.items())}")
    if frame not in FRAMES:
        raise FrameMismatch(f"unknown ArduSub frame {frame!r}; known: {', '.join(FRAMES)}")
    motors = FRAMES[frame]
    if len(motors) != len(thrusters):
        raise FrameMismatch(f"vehicle {vehicle.name} has {len(thrusters)} thrusters but ArduSub frame {frame} "
                            f"drives {len(motors)} motors")
    index, sign = [], []
    for m in motors:
        push = np.array(m.push)
        found = [(i, float(np.dot(t.direction, push))) for i, t in enumerate(thrusters)
                 if (m.side_x == 0 or _side(t.position[0]) == m.side_x) and _side(t.position[1]) == m.side_y
                 and abs(float(np.dot(t.direction, push))) >= _ALIGNED]
        if len(found) != 1:
            raise FrameMismatch(f"vehicle {vehicle.name} does not match ArduSub frame {frame}: motor {m.number} "
                                f"({m.where}, force {m.push} body FRD) has "
                                f"{'no' if not found else len(found)} thrusters at that place along that axis")
        index.append(found[0][0])
        sign.append(1.0 if found[0][1] > 0 else -1.0)
    if len(set(index)) != len(index):
        raise FrameMismatch(f"vehicle {vehicle.name}: two ArduSub motors of frame {frame} map onto one thruster")
    return MotorMap(frame, np.array(index, dtype=np.int64), np.array(sign))


@njit(cache=True)
def commands_from_pwm(pwm, thruster, sign, u) -> None:
    """u[thruster[k]] = sign[k] * (pwm[k] - 1500) / 400, saturated to [-1, 1]; a PWM outside 1000..2000 us
    (SITL's start-up zeros) is no thrust. The dead band is the thruster model's (sim/thrusters.py)."""
    for k in range(thruster.shape[0]):
        v = pwm[k]
        c = 0.0
        if 1000 <= v <= 2000:
            c = min(max((v - 1500.0) / 400.0, -1.0), 1.0)
        u[thruster[k]] = sign[k] * c


# ----- packets --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ServoFrame:
    """One SITL servo packet: frame_rate [Hz], frame_count, pwm [us] (16 or 32 channels, uint16)."""
    frame_rate: int
    frame_count: int
    pwm: np.ndarray


def servo_header(data: bytes) -> tuple[int, int] | None:
    """(frame_rate, frame_count) of a servo frame, or None when the datagram is not one (short, long or
    wrong magic)."""
    if len(data) < _HEADER.size:
        return None
    magic, rate, count = _HEADER.unpack_from(data)
    return (rate, count) if FRAME_SIZE.get(magic) == len(data) else None


def parse_servo(data: bytes) -> ServoFrame | None:
    """The servo frame in a datagram, or None when it is not one (servo_header)."""
    header = servo_header(data)
    if header is None:
        return None
    return ServoFrame(*header, np.frombuffer(data, "<u2", (len(data) - _HEADER.size) // 2, _HEADER.size))


def servo_packet(frame_count: int, pwm, frame_rate: int = 1200) -> bytes:
    """The packet SITL sends (what tests and benchmarks play): 16 channels -> 40 bytes, 32 -> 72 bytes."""
    pwm = [int(v) for v in pwm]
    magic = {16: MAGIC_16, 32: MAGIC_32}.get(len(pwm))
    if magic is None:
        raise ValueError(f"servo_packet: 16 or 32 PWM values, got {len(pwm)}")
    return _HEADER.pack(magic, frame_rate, frame_count) + struct.pack(f"<{len(pwm)}H", *pwm)


# The reply, piece by piece: (literal text, number of values after it, decimals of those values).
_REPLY_PARTS = (('\n{"timestamp":', 1, 9), (',"imu":{"gyro":[', 3, 8), ('],"accel_body":[', 3, 8),
                (']},"position":[', 3, 8), ('],"velocity":[', 3, 8), ('],"quaternion":[', 4, 9))
_RANGE_PART = (',"rng_1":', 1, 4)
REPLY_MAX_BYTES = 512
RX_MAX_BYTES = 256          # a receive buffer larger than any servo frame (72 bytes): longer is malformed too


def _fixed(value: float, decimals: int) -> str:
    """value in fixed point with `decimals` digits, rounded as round(|value| 10^decimals): never an exponent."""
    q = round(abs(value) * 10 ** decimals)
    sign = "-" if value < 0 and q else ""
    return f"{sign}{q // 10 ** decimals}.{q % 10 ** decimals:0{decimals}d}"


def format_reply(t: float, felt, rangefinder: bool) -> bytes:
    """The JSON state SITL parses (the readable reference of encode_reply): fixed-point numbers (never
    NaN, Inf or an exponent), no spaces, a newline before and after. felt: Plant.step_felt's 17 values;
    rng_1 only when asked and known. Values must be finite and below 1e9 in size."""
    values, text, k = [t, *felt[:16]], [], 0
    for literal, n, decimals in _REPLY_PARTS:
        text.append(literal + ",".join(_fixed(v, decimals) for v in values[k:k + n]))
        k += n
    text.append("]")
    if rangefinder and felt[16] == felt[16]:
        text.append(_RANGE_PART[0] + _fixed(felt[16], _RANGE_PART[2]))
    return ("".join(text) + "}\n").encode()


def _literal(text: str) -> np.ndarray:
    return np.frombuffer(text.encode(), dtype=np.uint8)


_L = tuple(_literal(lit) for lit, _, _ in _REPLY_PARTS)
_L0, _L1, _L2, _L3, _L4, _L5 = _L
_L_RANGE, _L_END, _L_CLOSE = _literal(_RANGE_PART[0]), _literal("}\n"), _literal("]")
_POW10 = np.array([10 ** k for k in range(19)], dtype=np.int64)


@njit(cache=True)
def _put(buf, pos, literal) -> int:
    for i in range(literal.shape[0]):
        buf[pos + i] = literal[i]
    return pos + literal.shape[0]


@njit(cache=True)
def _put_fixed(buf, pos, value, decimals) -> int:
    """_fixed(value, decimals) written into buf at pos; returns the position after it."""
    scale = _POW10[decimals]
    q = np.int64(round(abs(value) * scale))
    if value < 0.0 and q != 0:
        buf[pos] = 45                                       # '-'
        pos += 1
    whole, frac = q // scale, q % scale
    digits = 1
    while digits < 18 and whole >= _POW10[digits]:
        digits += 1
    for i in range(digits - 1, -1, -1):
        buf[pos + i] = 48 + whole % 10
        whole //= 10
    pos += digits
    buf[pos] = 46                                           # '.'
    pos += 1
    for i in range(decimals - 1, -1, -1):
        buf[pos + i] = 48 + frac % 10
        frac //= 10
    return pos + decimals


@njit(cache=True)
def _put_values(buf, pos, values, first, n, decimals) -> int:
    for k in range(n):
        if k:
            buf[pos] = 44                                   # ','
            pos += 1
        pos = _put_fixed(buf, pos, values[first + k], decimals)
    return pos


@njit(cache=True)
def encode_reply(t, felt, rangefinder, buf) -> int:
    """format_reply(t, felt, rangefinder) into buf (uint8, REPLY_MAX_BYTES), compiled; returns its length.
    The caller guarantees finite values below 1e9 in size (Plant.step_felt refuses a non-finite state)."""
    pos = _put(buf, 0, _L0)
    pos = _put_fixed(buf, pos, t, 9)
    pos = _put_values(buf, _put(buf, pos, _L1), felt, 0, 3, 8)
    pos = _put_values(buf, _put(buf, pos, _L2), felt, 3, 3, 8)
    pos = _put_values(buf, _put(buf, pos, _L3), felt, 6, 3, 8)
    pos = _put_values(buf, _put(buf, pos, _L4), felt, 9, 3, 8)
    pos = _put_values(buf, _put(buf, pos, _L5), felt, 12, 4, 9)
    pos = _put(buf, pos, _L_CLOSE)
    if rangefinder and felt[16] == felt[16]:
        pos = _put_fixed(buf, _put(buf, pos, _L_RANGE), felt[16], 4)
    return _put(buf, pos, _L_END)


@njit(cache=True)
def serve_frame(data, thruster, sign, u, dt, x, vc, p, work, xdot, u_held, g, seafloor, felt, t_next, rangefinder,
                buf) -> tuple:
    """One whole frame in one compiled call, the fast twin of Lockstep's readable path (commands_from_pwm,
    Plant.step_felt's kernel, encode_reply; tests hold them equal): the PWM read from the packet's bytes
    (little-endian uint16 from byte 8), the step, and the reply into buf at time t_next.
    Returns (the step's total current [A] or step_felt's negative code, the reply's length; 0 on a code)."""
    for k in range(thruster.shape[0]):
        v = data[8 + 2 * k] | (data[9 + 2 * k] << 8)
        c = 0.0
        if 1000 <= v <= 2000:
            c = min(max((v - 1500.0) / 400.0, -1.0), 1.0)
        u[thruster[k]] = sign[k] * c
    total = _snapshot.step_felt(x, u, vc, p, dt, work, xdot, u_held, g, seafloor, felt)
    if total < 0.0:
        return total, 0
    return total, encode_reply(t_next, felt, rangefinder, buf)


def _compiled(kernel, args):
    """The machine-code entry point numba compiled `kernel` to for these arguments' types (numba keeps one per
    signature in Dispatcher.overloads), else the kernel itself. Called every frame with arguments of those very
    types (the lockstep's own arrays), it skips the dispatcher's per-call typing of 17 arguments, about 1 us of
    the frame (bench/ardupilot_json.py); test_the_compiled_frame_equals_the_readable_path holds it equal."""
    try:
        return kernel.overloads[tuple(kernel.typeof_pyval(a) for a in args)].entry_point
    except (AttributeError, KeyError):      # numba without these, or no such overload: the dispatcher
        return kernel


# ----- the lockstep -----------------------------------------------------------------------------------------
@dataclass
class LockstepStats:
    """Counters: frames stepped and answered, repeats answered again, duplicates ignored, resets, malformed."""
    stepped: int = 0
    repeated: int = 0
    duplicates: int = 0
    resets: int = 0
    malformed: int = 0


class Lockstep:
    """The protocol's state machine around a Plant (no sockets): handle(datagram, source) -> reply or None,
    or without a copy serve(n, source): the datagram is rx[:n] and the reply, when there is one, buf[:length].

    plant: a sim.plant.Plant (sensors=False is the fast choice: ArduPilot models its own sensors);
    motors: its MotorMap; eta0: the initial pose [x, y, z, phi, theta, psi] (NED m, rad) it restarts at;
    rangefinder: send rng_1; repeat_silence_s: how long without a frame before a repeated frame count is
    answered again (SITL resends after 1 s); clock: the wall clock for that silence.
    frame_hooks run after each step (the Zenoh bridge), reset_hooks after a restart, with the Lockstep.
    fast: each frame in one compiled call (serve_frame); False: the readable path it is held equal to.
    """

    def __init__(self, plant, motors: MotorMap, eta0=(0.0,) * 6, rangefinder: bool = True,
                 repeat_silence_s: float = 0.5, clock: Callable[[], float] = time.monotonic, fast: bool = True):
        self.plant = plant
        self.motors = motors
        self.fast = fast
        self._kernel_args = plant.felt_kernel_args()
        self.eta0 = np.array(eta0, dtype=float)
        self.rangefinder = rangefinder
        self.repeat_silence_s = repeat_silence_s
        self.clock = clock
        self.stats = LockstepStats()
        self.frame_hooks: list[Callable[[Lockstep], None]] = []
        self.reset_hooks: list[Callable[[Lockstep, str], None]] = []
        self.u = np.zeros(len(plant.vehicle.thrusters))
        self.felt = np.zeros(17)
        self.rx = bytearray(RX_MAX_BYTES)                   # the datagram, received in place (JsonServer)
        self._rx = np.frombuffer(self.rx, dtype=np.uint8)   # the same bytes, as the kernel reads them
        self.buf = np.zeros(REPLY_MAX_BYTES, dtype=np.uint8)    # the last reply, kept for a repeat
        self.total_current_a = 0.0
        self._battery0 = copy.deepcopy(plant.battery)
        self._source = None
        self._count: int | None = None
        self._reply_n = 0
        self._replied_at = -math.inf
        self._motor_args = (motors.thruster, motors.sign, self.u)
        self._rate, self._dt = None, MAX_DT_S
        # compile (or load) the kernels now, not at SITL's first frame: SITL resends after 1 s
        commands_from_pwm(np.full(len(motors.thruster), 1500, np.uint16), motors.thruster, motors.sign, self.u)
        plant.step_felt(MAX_DT_S, self.u, self.felt)
        encode_reply(0.0, self.felt, rangefinder, self.buf)
        neutral = servo_packet(0, [1500] * 16)
        self.rx[:len(neutral)] = neutral
        args = (self._rx, motors.thruster, motors.sign, self.u, MAX_DT_S, *self._kernel_args, self.felt, 0.0,
                rangefinder, self.buf)
        serve_frame(*args)
        self._serve_frame = _compiled(serve_frame, args)
        self.plant.reset(self.eta0)
        self.plant.battery = copy.deepcopy(self._battery0)

    @property
    def t(self) -> float:
        """Simulated time [s] since the (last) start: the timestamp of the last reply."""
        return self.plant.t

    def reset(self, reason: str) -> None:
        """Back to the initial state (pose, thrusters, current, battery), SITL's clock back to 0."""
        self.plant.reset(self.eta0)
        self.plant.battery = copy.deepcopy(self._battery0)
        self.u[:] = 0.0
        self._count, self._reply_n = None, 0
        self.stats.resets += 1
        log.info("vehicle reset: %s", reason)
        for hook in self.reset_hooks:
            hook(self, reason)

    def handle(self, data: bytes, source=None) -> bytes | None:
        """The reply to one datagram from source (an address), or None when nothing must be sent."""
        n = len(data)
        if n > RX_MAX_BYTES:
            self.stats.malformed += 1
            return None
        self.rx[:n] = data
        n = self.serve(n, source)
        return bytes(self.buf[:n]) if n else None

    def serve(self, n: int, source=None) -> int:
        """handle() for the datagram already in rx[:n]: the reply's length in buf (0: nothing to send).
        Neither the datagram nor the reply is copied (JsonServer's per-frame cost; bench/ardupilot_json.py)."""
        if n < 8 or FRAME_SIZE.get(self.rx[0] | self.rx[1] << 8) != n:
            self.stats.malformed += 1
            return 0
        rate, count = _RATE_COUNT.unpack_from(self.rx, 2)
        if self._count is not None:
            if source != self._source:
                self.reset(f"ArduPilot restarted: frames now come from {source}, before from {self._source}")
            elif count == self._count:
                now = self.clock()
                if now - self._replied_at < self.repeat_silence_s:
                    self.stats.duplicates += 1
                    return 0
                self.stats.repeated += 1
                self._replied_at = now
                return self._reply_n
            elif count < self._count:
                self.reset(f"ArduPilot restarted: frame count {count} after {self._count}")
        self._source = source
        if rate != self._rate:
            self._rate = rate
            self._dt = min(max(1.0 / rate, MIN_DT_S), MAX_DT_S) if rate > 0 else MAX_DT_S
        dt = self._dt
        plant = self.plant
        if self.fast:
            total, m = self._serve_frame(self._rx, *self._motor_args, dt, *self._kernel_args, self.felt,
                                         plant.t + dt, self.rangefinder, self.buf)
            plant.felt_stepped(dt, total, self.felt)
        else:       # the readable path
            commands_from_pwm(parse_servo(bytes(self.rx[:n])).pwm, self.motors.thruster, self.motors.sign, self.u)
            total = plant.step_felt(dt, self.u, self.felt)
            m = encode_reply(plant.t, self.felt, self.rangefinder, self.buf)
        self.total_current_a = total
        self._count = count
        self._reply_n = m
        self._replied_at = self.clock()     # the silence before a repeat counts from the answer, not the frame
        self.stats.stepped += 1
        for hook in self.frame_hooks:
            hook(self)
        return m


class JsonServer:
    """The UDP side: a socket bound at address (host, port) that feeds a Lockstep and replies to the source.

    In lockstep one frame is in flight at a time, so each poll is one blocking receive (the kernel's
    SO_RCVTIMEO bounds the wait, so no select() first) and one send: two system calls per frame, and no copy
    of either datagram (recvfrom_into the lockstep's buffer, the reply sent from its own)."""

    def __init__(self, lockstep: Lockstep, address=DEFAULT_ADDRESS):
        self.lockstep = lockstep
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind(address)
        except OSError as e:
            self.sock.close()
            raise OSError(f"cannot listen for ArduPilot's servo frames on {address[0]}:{address[1]}: "
                          f"{e.strerror or e}") from None
        self.address = self.sock.getsockname()
        self._timeout_s = None
        # bound once: the datagram is received into the lockstep's buffer and the reply sent from its own
        self._recv, self._send, self._serve = self.sock.recvfrom_into, self.sock.sendto, lockstep.serve
        self._rx, self._reply = lockstep.rx, memoryview(lockstep.buf)

    def poll(self, timeout_s: float) -> int:
        """Answer the next datagram, waiting up to timeout_s [s] (> 0) for it; returns 1, or 0 when none
        came. A non-finite plant state raises FloatingPointError (nothing is sent)."""
        if timeout_s != self._timeout_s:
            sec = int(timeout_s)
            usec = max(int((timeout_s - sec) * 1e6), 0 if sec else 1)
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.pack("ll", sec, usec))
            self._timeout_s = timeout_s
        try:
            n, source = self._recv(self._rx)
        except (BlockingIOError, InterruptedError):
            return 0
        n = self._serve(n, source)
        if n:
            self._send(self._reply[:n], source)
        return 1

    def close(self) -> None:
        self.sock.close()


def parse_address(text: str) -> tuple[str, int]:
    """'HOST:PORT' (or ':PORT', or 'HOST') -> (host, port), defaults 127.0.0.1 and 9002."""
    host, _, port = text.rpartition(":") if ":" in text else (text, "", "")
    try:
        number = int(port) if port else DEFAULT_ADDRESS[1]
    except ValueError:
        raise ValueError(f"expected HOST:PORT, got {text!r}") from None
    if not 0 < number < 65536:
        raise ValueError(f"port must be 1..65535, got {text!r}")
    return host or DEFAULT_ADDRESS[0], number
