"""The sensor samples the simulated hardware produces, one dataclass per kind.

Class names and fields match `autopilot/hal.py` one to one, so `sim/sitl/vehicle.py` converts them
field by field (sim/ may not import autopilot: see docs/architecture.md, import rules).
Units SI, radians, time in seconds of simulated time; body frame FRD, earth frame NED.
Arrays are numpy float64, fresh for every sample; receivers must not mutate them.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class ImuSample:
    """gyro: angular rate, body FRD [rad/s]; accel: specific force, body FRD [m/s^2]
    (reads (0, 0, -g) level at rest); dt: the sampling interval this reading represents [s]."""
    t: float
    gyro: np.ndarray
    accel: np.ndarray
    dt: float


@dataclass(frozen=True, slots=True)
class MagSample:
    """Magnetometer: Earth's field in body FRD [gauss]."""
    t: float
    field: np.ndarray


@dataclass(frozen=True, slots=True)
class PressureSample:
    """External (depth) pressure sensor: absolute pressure [Pa], water temperature [degC]."""
    t: float
    pressure_pa: float
    temperature_c: float


@dataclass(frozen=True, slots=True)
class DvlSample:
    """velocity: over the sea floor, body FRD [m/s] (nan when not valid); altitude_m: to the sea floor
    along the vertical [m] (nan when the bottom is not seen); valid: bottom lock."""
    t: float
    velocity: np.ndarray
    altitude_m: float
    valid: bool


@dataclass(frozen=True, slots=True)
class PositionFix:
    """Acoustic fix: NED position [m]; t is the time of validity (it is delivered later);
    std_m: the one-sigma accuracy the device reports [m]."""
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
