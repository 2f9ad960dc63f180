"""State estimation: an EKF (filterpy) fusing IMU, depth, DVL, acoustic fixes and compass heading.

`Estimator(params)` consumes HAL samples through `handle(sample)` and offers `estimate -> Estimate`.
"""
from autopilot.estimator.ekf import Estimator
from autopilot.estimator.estimate import Estimate

__all__ = ["Estimate", "Estimator"]
