"""The bridges between the simulated world (`sim`) and the autopilot: the only part of `sim` that imports `autopilot`.

- `vehicle.py`: `SimulatedVehicle`, plant + sensors + autopilot on one simulated clock (ArduPilot's SITL).
- `main.py`: `rov-vehicle`, the same paced against wall time, with the MAVLink endpoint and Zenoh telemetry.
- `telemetry.py`: fills the Zenoh topics from the vehicle's ticks and samples.
- `lab.py`: `LabVehicle` and the lab's helpers, which drive the autopilot's parts directly.

`SimulatedVehicle`, `sitl_definitions` and `to_hal` are loaded on first use (PEP 562), so `rov-vehicle --help`
does not import the autopilot.
"""
from __future__ import annotations

__all__ = ["SimulatedVehicle", "sitl_definitions", "to_hal"]


def __getattr__(name: str):
    if name in __all__:
        from sim.sitl import vehicle
        return getattr(vehicle, name)
    raise AttributeError(f"module 'sim.sitl' has no attribute {name!r}")
