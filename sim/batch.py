"""N copies of one vehicle stepped together (Monte-Carlo runs, tuning sweeps).

The same numba RK4 kernel as the single Plant, looped over the rows of an (N, nx) state array, so a
batch is exactly N independent Plants without sensors. NED earth frame, body FRD, SI units, radians.
"""
from __future__ import annotations

import numpy as np

from sim import _rk4
from sim.environment import CurrentVariation, WaterCurrent, seafloor_limit
from sim.kinematics import euler_from_quat, quat_from_euler
from sim.vehicle import VehicleModel, load_vehicle


class BatchPlant:
    """n vehicles of one model. current: (3,) or (n, 3) NED [m/s]; current_variation: a seeded
    Gauss-Markov variation per vehicle (CurrentVariation), drawn from `seed`; seafloor_depth [m] or None."""

    def __init__(self, vehicle, n: int, seed: int = 0, current=(0.0, 0.0, 0.0),
                 current_variation: CurrentVariation | None = None, seafloor_depth: float | None = None):
        if not isinstance(vehicle, VehicleModel):
            vehicle = load_vehicle(vehicle)
        if not isinstance(n, (int, np.integer)) or isinstance(n, bool) or n < 1:
            raise ValueError(f"BatchPlant: n must be a positive integer, got {n!r}")
        self.vehicle, self.n = vehicle, int(n)
        self.n_thrusters = len(vehicle.thrusters)
        self._current = WaterCurrent(current, current_variation, np.random.default_rng(seed), n=self.n)
        self._p = _rk4.pack_params(vehicle, seafloor_limit(seafloor_depth, vehicle.hull_height))
        self._work = np.zeros(_rk4.work_size(self.n_thrusters))
        self._X = np.zeros((self.n, _rk4.NX_BASE + self.n_thrusters))
        self._amps = np.zeros(self.n)
        self.t = 0.0
        self.reset()

    def reset(self, eta=None, nu=None) -> None:
        """Every vehicle (eta, nu of shape (6,)) or each its own (shape (n, 6)); thrusters at rest."""
        eta = np.broadcast_to(np.zeros(6) if eta is None else np.asarray(eta, dtype=float), (self.n, 6))
        nu = np.broadcast_to(np.zeros(6) if nu is None else np.asarray(nu, dtype=float), (self.n, 6))
        if not (np.all(np.isfinite(eta)) and np.all(np.isfinite(nu))):
            raise ValueError("BatchPlant.reset: eta and nu must be finite")
        self._X[:] = 0.0
        self._X[:, 0:3] = eta[:, :3]
        self._X[:, 3:7] = [quat_from_euler(*e[3:]) for e in eta]
        self._X[:, 7:13] = nu
        self._current.reset()
        self.t = 0.0

    def step(self, dt: float, u) -> None:
        """Advance all vehicles by dt [s]; u: (n_thrusters,) for all or (n, n_thrusters) each."""
        u = np.asarray(u, dtype=np.float64)
        if u.shape == (self.n_thrusters,):
            u = np.broadcast_to(u, (self.n, self.n_thrusters))
        if u.shape != (self.n, self.n_thrusters) or not np.all(np.isfinite(u)):
            raise ValueError(f"BatchPlant.step: u must be finite, shape ({self.n}, {self.n_thrusters}) "
                             f"or ({self.n_thrusters},), got {u.shape}")
        if not (np.isfinite(dt) and dt > 0.0):
            raise ValueError(f"BatchPlant.step: dt must be finite and > 0, got {dt!r}")
        _rk4.rk4_batch(self._X, u, self._current.velocity_ned, self._p, float(dt), self._work, self._amps)
        self._current.step(dt)
        self.t += dt

    @property
    def states(self) -> np.ndarray:
        """(n, nx) state rows [p, q, nu, thrust] (a copy)."""
        return self._X.copy()

    @property
    def position_ned(self) -> np.ndarray:
        return self._X[:, 0:3].copy()

    @property
    def quaternion(self) -> np.ndarray:
        return self._X[:, 3:7].copy()

    @property
    def nu(self) -> np.ndarray:
        return self._X[:, 7:13].copy()

    @property
    def eta(self) -> np.ndarray:
        """(n, 6): NED position and zyx Euler angles [rad]."""
        return np.column_stack([self._X[:, 0:3], [euler_from_quat(q) for q in self._X[:, 3:7]]])

    @property
    def current_a(self) -> np.ndarray:
        """(n,) total thruster current of each vehicle [A] after the last step."""
        return self._amps.copy()
