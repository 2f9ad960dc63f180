"""Hardware abstraction: the only messages that cross between the vehicle's hardware and the autopilot.

Like ArduPilot's AP_HAL and PX4's uORB topics, these small typed values are all the autopilot ever
sees of the world (sensor samples in) and all it says to it (thruster commands out). A real vehicle
would fill them from drivers; `sim/sitl/vehicle.py` fills them from the simulated plant.

Conventions for every field: SI units, radians, time in seconds on the vehicle clock (simulated
time in SITL), body frame FRD (x forward, y starboard, z down), earth frame NED.
Arrays are numpy float64 and must not be mutated by the receiver.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One IMU reading.

    gyro: angular rate, body FRD [rad/s].
    accel: specific force (acceleration minus gravity, so +9.8 up i.e. -9.8 along body z when level
      and at rest), body FRD [m/s^2].
    dt: the sampling interval this reading represents [s].
    """
    t: float
    gyro: np.ndarray
    accel: np.ndarray
    dt: float


@dataclass(frozen=True, slots=True)
class MagSample:
    """Magnetometer: Earth's field in body FRD [gauss] (MAVLink RAW_IMU reports milligauss)."""
    t: float
    field: np.ndarray


@dataclass(frozen=True, slots=True)
class PressureSample:
    """External (depth) pressure sensor, e.g. a Bar30: absolute pressure [Pa] and water temperature [degC]."""
    t: float
    pressure_pa: float
    temperature_c: float


@dataclass(frozen=True, slots=True)
class DvlSample:
    """Doppler velocity log.

    velocity: vehicle velocity over the sea floor, body FRD [m/s] (meaningful only when valid).
    altitude_m: distance to the sea floor along the vertical [m] (nan when unknown).
    valid: bottom lock.
    """
    t: float
    velocity: np.ndarray
    altitude_m: float
    valid: bool


@dataclass(frozen=True, slots=True)
class PositionFix:
    """Acoustic position fix (USBL / underwater GPS): NED position relative to the origin [m].

    t is the time of validity (the fix arrives later, after the acoustic latency).
    std_m: the one-sigma horizontal accuracy the device reports [m].
    """
    t: float
    position_ned: np.ndarray
    std_m: float


@dataclass(frozen=True, slots=True)
class BatterySample:
    """Power monitor: pack voltage [V], current drawn [A], charge consumed [A h]."""
    t: float
    voltage_v: float
    current_a: float
    consumed_ah: float


@dataclass(frozen=True, slots=True)
class LeakSample:
    """Leak detector: True when water is detected inside the enclosure."""
    t: float
    leak: bool


SensorSample = ImuSample | MagSample | PressureSample | DvlSample | PositionFix | BatterySample | LeakSample


@dataclass(frozen=True, slots=True)
class ThrusterCommand:
    """Commands to the n thrusters, each normalised to [-1, 1] (ArduSub PWM 1100..1900 us, 1500 neutral).

    armed: False means every output is at neutral and the ESCs are disarmed.
    """
    t: float
    u: np.ndarray
    armed: bool = False


@dataclass(frozen=True, slots=True)
class PilotInput:
    """Normalised joystick, MANUAL_CONTROL style: each axis in [-1, 1], 0 centred.

    x forward, y starboard, z down (z = +1 is full descend), r yaw clockwise.
    buttons: the MANUAL_CONTROL button bitmask.
    """
    t: float
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    r: float = 0.0
    buttons: int = 0


def pwm_from_command(u: float) -> int:
    """ArduSub's output mapping: command in [-1, 1] to PWM [us], 1100..1900, 1500 neutral."""
    return int(round(1500.0 + 400.0 * max(-1.0, min(1.0, u))))


def command_from_pwm(pwm_us: float) -> float:
    """Inverse of pwm_from_command, clamped to [-1, 1]."""
    return max(-1.0, min(1.0, (pwm_us - 1500.0) / 400.0))


@dataclass(slots=True)
class Event:
    """Something a ground station should hear about (STATUSTEXT): a failsafe, a refused mode, a mission step.

    severity uses MAVLink MAV_SEVERITY numbers (0 emergency .. 7 debug; 2 critical, 4 warning, 6 info).
    """
    t: float
    severity: int
    text: str
    kind: str = field(default="info")
    data: dict = field(default_factory=dict)   # e.g. {"seq": 3} for a mission item reached
