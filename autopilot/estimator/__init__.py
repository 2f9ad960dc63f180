"""State estimation: an EKF fusing IMU, depth, DVL, acoustic fixes and compass heading
(filterpy's prediction and update, held equal to filterpy by tests/test_ekf.py).

`Estimator(params)` consumes HAL samples through `handle(sample)` and offers `estimate -> Estimate`.
"""
from autopilot.estimator.ekf import Estimator
from autopilot.estimator.estimate import Estimate

__all__ = ["Estimate", "Estimator"]
