"""The physical world: vehicle models, 6-DOF plant, thrusters, water, sensors, battery.

Public API: `load_vehicle(name_or_path)`, `Plant(vehicle, seed=0, current=(0, 0, 0), ...)`,
`BatchPlant(vehicle, n)`. NED earth frame, body FRD, SI units, radians.
"""
from sim.batch import BatchPlant
from sim.environment import CurrentVariation
from sim.plant import DEFAULT_DT, Plant
from sim.truth import TrueState
from sim.vehicle import ThrusterModel, VehicleFileError, VehicleModel, load_vehicle, vehicle_names

__all__ = ["load_vehicle", "vehicle_names", "VehicleModel", "ThrusterModel", "VehicleFileError", "Plant",
           "BatchPlant", "CurrentVariation", "TrueState", "DEFAULT_DT"]
