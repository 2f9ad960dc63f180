"""Simulated sensors: IMU, magnetometer, depth (pressure), DVL, acoustic position, power and leak.

Driven from sim.truth.TrueState by SensorSuite; the samples match autopilot/hal.py field by field.
"""
from .config import (FRESH_WATER_RHO, P_ATM_PA, SALT_WATER_RHO, STANDARD_GRAVITY, DvlConfig, ImuConfig,
                     MagConfig, PositionConfig, PowerConfig, PressureConfig, SensorConfig)
from .noise import Sensor, discrete_std, random_walk_step_std
from .samples import (BatterySample, DvlSample, ImuSample, LeakSample, MagSample, PositionFix, PressureSample,
                      SensorSample)
from .suite import SENSOR_NAMES, SensorSuite

__all__ = ["SensorSuite", "SENSOR_NAMES", "Sensor", "SensorConfig", "ImuConfig", "MagConfig", "PressureConfig",
           "DvlConfig", "PositionConfig", "PowerConfig", "STANDARD_GRAVITY", "P_ATM_PA", "FRESH_WATER_RHO",
           "SALT_WATER_RHO", "discrete_std", "random_walk_step_std", "ImuSample", "MagSample", "PressureSample",
           "DvlSample", "PositionFix", "BatterySample", "LeakSample", "SensorSample"]
