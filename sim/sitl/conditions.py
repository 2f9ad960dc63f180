"""Off-nominal conditions for the lab's campaigns: the water, a vehicle unlike its model, degraded sensors, faults.

The autopilot keeps its nominal model (its parameters: FRAME_CONFIG, the controller's inertia and limits);
only the plant is changed, which is the model mismatch a real vehicle shows:
  - `scaled_vehicle`: a VehicleModel with scale factors on mass (mass and inertia together, so the radii of
    gyration stay), buoyancy (displaced volume), added mass, linear and quadratic damping and thruster gain
    (each thruster's forward and reverse thrust at full command);
  - `sensor_suite`: the default SensorSuite with each sensor's noise figures scaled, seeded exactly as the
    Plant seeds its default suite (scale 1 gives the default streams, bit for bit);
  - `FaultPlan`: a DVL or position-fix dropout over [start, start + duration) and a thruster stuck at a command,
    applied at the control ticks of a LabVehicle or a SimulatedVehicle.
Frames: NED earth, body FRD; SI units, radians.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from sim import VehicleModel, load_vehicle
from sim.sensors import PressureConfig, SensorConfig, SensorSuite
from sim.thrusters import ThrusterArrays, current_draw

VEHICLE_SCALES = ("mass", "buoyancy", "added_mass", "linear_damping", "quadratic_damping", "thrust")
# sensor -> the config fields its noise scale multiplies (white noise and its floors; biases stay nominal)
NOISE_FIELDS = {"imu": ("gyro_noise_density", "accel_noise_density"),
                "mag": ("noise_std_gauss",),
                "pressure": ("noise_std_pa",),
                "dvl": ("velocity_noise_floor_m_s", "velocity_noise_fraction", "altitude_noise_std_m"),
                "position": ("std_fraction_of_range", "std_floor_m")}
DROPOUT_SENSORS = ("dvl", "position")


def _scale(name: str, value) -> float:
    x = float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise ValueError(f"scale factor {name} must be finite and > 0, got {value!r}")
    return x


def scaled_vehicle(vehicle, **scales: float) -> VehicleModel:
    """`vehicle` (a VehicleModel or a name / TOML path) with scale factors applied (names in VEHICLE_SCALES,
    each > 0; 1 leaves a figure as it is). The name is kept: the autopilot's per-vehicle defaults follow it."""
    model = vehicle if isinstance(vehicle, VehicleModel) else load_vehicle(vehicle)
    unknown = sorted(set(scales) - set(VEHICLE_SCALES))
    if unknown:
        raise ValueError(f"unknown vehicle scale factor(s) {unknown}; known: {', '.join(VEHICLE_SCALES)}")
    s = {k: _scale(k, scales.get(k, 1.0)) for k in VEHICLE_SCALES}
    if all(v == 1.0 for v in s.values()):
        return model
    thrusters = tuple(replace(t, max_forward_n=t.max_forward_n * s["thrust"],
                              max_reverse_n=t.max_reverse_n * s["thrust"]) for t in model.thrusters)
    return replace(model, mass=model.mass * s["mass"], inertia=np.asarray(model.inertia) * s["mass"],
                   volume=model.volume * s["buoyancy"], added_mass=np.asarray(model.added_mass) * s["added_mass"],
                   D_lin=np.asarray(model.D_lin) * s["linear_damping"],
                   D_quad=np.asarray(model.D_quad) * s["quadratic_damping"], thrusters=thrusters)


def plant_sensor_seed(seed: int) -> int:
    """The seed the Plant gives its default SensorSuite for plant seed `seed` (sim/plant.py: the second child)."""
    return int(np.random.SeedSequence(int(seed)).spawn(2)[1].generate_state(1)[0])


def sensor_suite(model: VehicleModel, seed: int, **noise_scales: float) -> SensorSuite:
    """The Plant's default sensor suite for `model` and plant seed `seed`, noise scaled per sensor
    (names in NOISE_FIELDS, each >= 0; 0 is a noiseless sensor)."""
    unknown = sorted(set(noise_scales) - set(NOISE_FIELDS))
    if unknown:
        raise ValueError(f"unknown sensor noise scale(s) {unknown}; known: {', '.join(NOISE_FIELDS)}")
    config = SensorConfig(g=model.g, pressure=PressureConfig(rho=model.rho))
    parts = {}
    for sensor, fields_ in NOISE_FIELDS.items():
        k = float(noise_scales.get(sensor, 1.0))
        if not (math.isfinite(k) and k >= 0.0):
            raise ValueError(f"noise scale {sensor} must be finite and >= 0, got {k!r}")
        part = getattr(config, sensor)
        parts[sensor] = replace(part, **{f: getattr(part, f) * k for f in fields_})
    return SensorSuite(replace(config, **parts), seed=plant_sensor_seed(seed))


@dataclass(frozen=True)
class FaultPlan:
    """Faults on a schedule of plant time [s]. dropouts: {sensor: (start_s, duration_s)} for "dvl" and
    "position" (the sensor stops delivering, as an injected "stop"); stuck_thruster: (index, command) holds that
    thruster's command at `command` in [-1, 1] from the start."""
    dropouts: dict = field(default_factory=dict)
    stuck_thruster: tuple | None = None

    def __post_init__(self) -> None:
        for sensor, (start, duration) in self.dropouts.items():
            if sensor not in DROPOUT_SENSORS:
                raise ValueError(f"dropout sensor must be one of {DROPOUT_SENSORS}, got {sensor!r}")
            if not (math.isfinite(start) and start >= 0 and math.isfinite(duration) and duration >= 0):
                raise ValueError(f"{sensor} dropout: start and duration must be finite and >= 0, got "
                                 f"{start!r}, {duration!r}")
        if self.stuck_thruster is not None:
            i, u = self.stuck_thruster
            if not (isinstance(i, int) and i >= 0 and math.isfinite(u) and -1.0 <= u <= 1.0):
                raise ValueError(f"stuck_thruster must be (index >= 0, command in [-1, 1]), got {self.stuck_thruster!r}")

    def apply_sensors(self, sensors, t: float) -> None:
        """Start or end the dropouts due at time t [s] of the experiment (call at every control tick)."""
        if sensors is None:
            return
        for sensor, (start, duration) in self.dropouts.items():
            s = sensors[sensor]
            inside = start <= t < start + duration
            if inside and s.fault != "stop":
                s.inject("stop")
            elif not inside and s.fault == "stop":
                s.clear_fault()

    def command(self, u: np.ndarray) -> np.ndarray:
        """The thruster commands the plant gets for the autopilot's u."""
        if self.stuck_thruster is None:
            return u
        i, value = self.stuck_thruster
        if i >= len(u):
            raise ValueError(f"stuck thruster {i}: the vehicle has {len(u)} thrusters (0..{len(u) - 1})")
        u = np.array(u, dtype=float)
        u[i] = value
        return u


class EnergyMeter:
    """Energy drawn by the thrusters [Wh]: the battery's voltage times the thrusters' current at each control
    tick (sim.thrusters.current_draw of the actual thrust), held over the tick. The same on a sensorless plant
    (whose battery is not stepped and stays at its start voltage) as with sensors."""

    def __init__(self, model: VehicleModel) -> None:
        self._arrays = ThrusterArrays.of(model.thrusters)
        self.wh = 0.0

    def add(self, plant, dt: float) -> None:
        amps = float(np.sum(current_draw(self._arrays, plant.thrust_n)))
        self.wh += plant.battery.voltage_v * amps * dt / 3600.0
