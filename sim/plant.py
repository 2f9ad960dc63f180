"""The plant: one vehicle's 6-DOF dynamics, thrusters and water, stepped by fixed-step RK4.

Composes the vehicle model (sim/vehicle.py), the fast kernel (sim/_rk4.py, the model of
sim/kinetics.py), the water (sim/environment.py), the battery fed by the thrusters' current and the
sensor suite. Frames: NED earth, body FRD; SI units, radians; attitude kept as a unit quaternion.
"""
from __future__ import annotations

import math

import numpy as np

from sim import _rk4, _snapshot
from sim.environment import CurrentVariation, WaterCurrent, seafloor_limit
from sim.kinematics import quat_from_euler
from sim.sensors.noise import EPS_T
from sim.truth import ETA, NU_DOT, QUAT, TrueState, vector_size
from sim.vehicle import VehicleModel, load_vehicle

DEFAULT_DT = 0.005      # s; the plant's requirement (issue 1): fixed-step RK4, default step at most 5 ms


def _as_variation(value) -> CurrentVariation | None:
    if value is None or isinstance(value, CurrentVariation):
        return value
    try:
        std, tau = value
    except (TypeError, ValueError):
        raise ValueError(f"current_variation must be None, a CurrentVariation or (std_ms, time_constant_s), "
                         f"got {value!r}") from None
    return CurrentVariation(float(std), float(tau))


class Plant:
    """One simulated vehicle.

    vehicle: a VehicleModel, or a name in sim/vehicles/ or a TOML path. seed: the plant's randomness
    (current variation) and, through an independent SeedSequence child, the default sensors' noise.
    current: NED water current [m/s]; current_variation: CurrentVariation (or (std m/s, tau s)) for a
    seeded Gauss-Markov variation; seafloor_depth: depth of the sea floor [m] (None: bottomless).
    sensors: None builds the default SensorSuite (with the vehicle's g and water density: a real IMU
    and depth sensor measure the real gravity and water), False runs without sensors (and without
    battery or truth snapshots, for speed), or a SensorSuite. battery: None builds the default Battery.

    Per step one compiled call (sim/_snapshot.py) steps the state, integrates the IMU's true rate and
    specific force (the IMU delivers their mean at its rate) and, only when a sensor falls due, fills
    the truth vector (sim/truth.py) that the plant hands to the sensors as a list of floats.
    """

    def __init__(self, vehicle, seed: int = 0, current=(0.0, 0.0, 0.0), current_variation=None,
                 seafloor_depth: float | None = None, sensors=None, battery=None):
        if not isinstance(vehicle, VehicleModel):
            vehicle = load_vehicle(vehicle)
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise ValueError(f"Plant: seed must be a non-negative integer, got {seed!r}")
        self.vehicle = vehicle
        self.seed = int(seed)
        plant_seq, sensor_seq = np.random.SeedSequence(self.seed).spawn(2)
        self._current = WaterCurrent(current, _as_variation(current_variation), np.random.default_rng(plant_seq))
        self.seafloor_depth = None if seafloor_depth is None else float(seafloor_depth)
        self._z_max = seafloor_limit(self.seafloor_depth, vehicle.hull_height)
        self._n = len(vehicle.thrusters)
        self._p = _rk4.pack_params(vehicle, self._z_max)
        self._work = np.zeros(_rk4.work_size(self._n))
        self._x = np.zeros(_rk4.NX_BASE + self._n)
        self._xdot = np.zeros_like(self._x)
        self._tv = np.zeros(vector_size(self._n))     # the truth vector the sensors read
        self._floor = math.nan if self.seafloor_depth is None else self.seafloor_depth
        self._u = np.zeros(self._n)
        self._totals = np.zeros(64)                   # advance: each step's thruster current [A]
        self._tvs = np.zeros((64, self._tv.shape[0]))  # advance: each step's truth vector
        self._t = 0.0
        self._pending: list = []
        self.leaking = False
        if battery is None:
            from sim.battery import Battery      # lazy: the plant runs without the battery model imported
            battery = Battery()
        self.battery = battery
        if sensors is None:
            from sim.sensors import PressureConfig, SensorConfig, SensorSuite
            config = SensorConfig(g=vehicle.g, pressure=PressureConfig(rho=vehicle.rho))
            sensors = SensorSuite(config, seed=int(sensor_seq.generate_state(1)[0]))
        self.sensors = sensors or None
        self._imu = None if self.sensors is None else self.sensors["imu"]   # its integration runs in step_sense
        self.reset()

    # ----- state ------------------------------------------------------------------------------
    def reset(self, eta=None, nu=None) -> None:
        """Restart at t = 0 with pose eta = [x, y, z, phi, theta, psi] (NED m, rad) and body velocity nu;
        thrusters at rest, current at its mean, sensor schedules restarted. Bad input changes nothing."""
        eta = np.zeros(6) if eta is None else np.asarray(eta, dtype=float)
        nu = np.zeros(6) if nu is None else np.asarray(nu, dtype=float)
        for name, val in (("eta", eta), ("nu", nu)):
            if val.shape != (6,) or not np.all(np.isfinite(val)):
                raise ValueError(f"Plant.reset: {name} must be 6 finite numbers, got {val.tolist()}")
        if eta[2] > self._z_max:
            raise ValueError(f"Plant.reset: depth {eta[2]} m is below the sea floor limit {self._z_max} m")
        self._x[:] = 0.0
        self._x[0:3] = eta[:3]
        self._x[3:7] = quat_from_euler(*eta[3:])
        self._x[7:13] = nu
        self._u[:] = 0.0
        self._t = 0.0
        self._current.reset()
        self._pending.clear()
        if self.sensors is not None:
            self.sensors.reset()

    def step(self, dt: float, u) -> None:
        """Advance dt [s] with thruster commands u (n values in [-1, 1], saturated; held over the step)."""
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (self._n,):
            raise ValueError(f"Plant.step: u must have {self._n} commands, got shape {u.shape}")
        suite, current = self.sensors, self._current
        t_next = self._t + dt
        if suite is None:
            total_a = _rk4.rk4_step(self._x, u, current.velocity_ned, self._p, float(dt), self._work)
        else:
            # The common case in one compiled call: the step, the IMU's integration over it and, when a
            # sensor falls due, the truth vector it reads. The snapshot is fused only for a steady current:
            # a varying one changes between the two and the snapshot must see the new one.
            steady = current.variation is None
            fused = steady and suite.is_due(t_next, self.leaking)
            total_a = _snapshot.step_sense(self._x, u, current.velocity_ned, self._p, float(dt), self._work,
                                           self._xdot, self._u, self._imu.g, self._imu.sums, fused, t_next,
                                           self._floor, self._tv)
        if total_a < 0.0:
            raise ValueError(f"Plant.step: dt must be finite and > 0 and u finite, got dt={dt!r}, u={u.tolist()}")
        self._t = t_next
        if current.variation is not None:
            current.step(dt)
        if suite is None:
            self._u[:] = u
            return
        self.battery.step(dt, total_a)
        if fused or (not steady and suite.is_due(t_next, self.leaking)):   # steady: is_due was just asked
            tv = self._tv if fused else self._fill_truth()
            self._pending.extend(suite.update_vector(tv.tolist(), self.battery, self.leaking))

    def step_felt(self, dt: float, u, out: np.ndarray) -> float:
        """One step for an autopilot that models its own sensors (ArduPilot's JSON SITL interface,
        sim/ardupilot_json.py): the plant and its battery advance dt [s] with thruster commands u (n
        float64 values in [-1, 1]); our sensor suite is not sampled. out (17 float64): gyro [rad/s] and
        specific force [m/s^2] in body FRD, position [m] and velocity [m/s] in NED, the quaternion
        [w, x, y, z] body to NED, and the range to the sea floor along the body's down axis [m] (nan
        without one), all at the step's end (sim/_snapshot.py step_felt). Returns the thrusters' total
        current [A]. Bad dt or u raises ValueError and changes nothing; a state that is no longer finite
        raises FloatingPointError (an autopilot fed a NaN dies of it)."""
        if out.shape != (17,) or out.dtype != np.float64:
            raise ValueError(f"Plant.step_felt: out must be 17 float64 values, got {out.shape} {out.dtype}")
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (self._n,):
            raise ValueError(f"Plant.step_felt: u must have {self._n} commands, got shape {u.shape}")
        total_a = _snapshot.step_felt(self._x, u, self._current.velocity_ned, self._p, float(dt), self._work,
                                      self._xdot, self._u, self.vehicle.g, self._floor, out)
        if total_a == -1.0:
            raise ValueError(f"Plant.step_felt: dt must be finite and > 0 and u finite, got dt={dt!r}, "
                             f"u={u.tolist()}")
        self.felt_stepped(dt, total_a, out)
        return total_a

    def felt_kernel_args(self) -> tuple:
        """(x, current, p, work, xdot, u_held, g, seafloor): the arguments of sim/_snapshot.py step_felt around
        u and dt, views of the plant's own state, for a caller that fuses the step into its own compiled call
        (sim/ardupilot_json.py) and then reports each step with felt_stepped."""
        return (self._x, self._current.velocity_ned, self._p, self._work, self._xdot, self._u, self.vehicle.g,
                self._floor)

    def felt_stepped(self, dt: float, total_a: float, out: np.ndarray) -> None:
        """The rest of step_felt after its compiled step returned total_a: the clock, a varying current, the
        battery; a non-finite state (total_a -2) raises FloatingPointError."""
        self._t += dt
        if total_a < 0.0:
            raise FloatingPointError(f"Plant.step_felt: the state is no longer finite at t={self._t:.6f} s: "
                                     f"{out.tolist()}")
        if self._current.variation is not None:
            self._current.step(dt)
        self.battery.step(dt, total_a)

    def advance(self, dt: float, u, max_steps: int, hold_samples: bool = False) -> int:
        """Advance up to max_steps steps of dt [s] with u held; returns the number taken (>= 1).

        The same states, sensor samples and battery as that many Plant.step calls, bit for bit, in one
        compiled call: the steps between sensor updates need nothing from Python. It stops after the
        first step at whose end a sensor falls due, so the caller can hand the samples on before the
        next step; with hold_samples only where the IMU falls due (it reads the integration the call
        keeps running), the others sampled on the way from each step's truth, at their own times and
        with the battery as it was then, all held in sensor_samples() in time order.
        A varying current (stepped in Python) or no sensors: one Plant.step.
        """
        if isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1:
            raise ValueError(f"Plant.advance: max_steps must be an integer >= 1, got {max_steps!r}")
        suite = self.sensors
        if max_steps == 1 or suite is None or self._current.variation is not None:
            self.step(dt, u)
            return 1
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (self._n,):
            raise ValueError(f"Plant.advance: u must have {self._n} commands, got shape {u.shape}")
        # Find the stop in Python on the very clock Plant.step keeps (t += dt, same rounding), asking
        # what Plant.step asks after each step; leaking cannot change inside the call.
        leaking, imu_due, eps_t = self.leaking, self._imu.due, EPS_T
        t, k, due = self._t, 0, False
        while k < max_steps:
            t += dt
            k += 1
            if hold_samples:
                if t + eps_t >= imu_due:          # the suite's own test of "falls due"
                    break
            elif suite.is_due(t, leaking):
                due = True
                break
        if k > self._totals.shape[0]:
            self._totals = np.zeros(k)
            self._tvs = np.zeros((k, self._tv.shape[0]))
        totals, tvs = self._totals, self._tvs
        first = _snapshot.step_sense_many(self._x, u, self._current.velocity_ned, self._p, float(dt), k, self._t,
                                          self._work, self._xdot, self._u, self._imu.g, self._imu.sums,
                                          hold_samples, due, self._floor, tvs, totals)
        if first < 0.0:
            raise ValueError(f"Plant.advance: dt must be finite and > 0 and u finite, got dt={dt!r}, "
                             f"u={u.tolist()}")
        battery, pending = self.battery, self._pending
        if hold_samples:       # step by step: the battery as Plant.step leaves it, each sensor at its time
            t = self._t
            for i, total_a in enumerate(totals[:k].tolist()):
                t += dt
                battery.step(dt, total_a)
                if suite.is_due(t, leaking):
                    pending.extend(suite.update_vector(tvs[i].tolist(), battery, leaking))
        else:
            for total_a in totals[:k].tolist():
                battery.step(dt, total_a)
            if due:
                pending.extend(suite.update_vector(tvs[k - 1].tolist(), battery, leaking))
        self._t = t
        return k

    def sensor_samples(self) -> list:
        """The sensor samples that fell due since the last call, in time order (and forget them)."""
        out, self._pending = self._pending, []
        return out

    @property
    def t(self) -> float:
        """Simulated time [s] since reset."""
        return self._t

    @property
    def eta(self) -> np.ndarray:
        """[x, y, z, phi, theta, psi]: NED position [m] and zyx Euler angles [rad] (from the quaternion)."""
        return self._fill_truth()[ETA:QUAT].copy()

    @property
    def nu(self) -> np.ndarray:
        """[u, v, w, p, q, r]: body FRD velocity [m/s] and rates [rad/s]."""
        return self._x[7:13].copy()

    @property
    def quaternion(self) -> np.ndarray:
        """Unit quaternion [w, x, y, z], body FRD to NED."""
        return self._x[3:7].copy()

    @property
    def thrust_n(self) -> np.ndarray:
        """Each thruster's actual thrust after its lag [N], along its direction."""
        return self._x[13:].copy()

    @property
    def current_ned(self) -> np.ndarray:
        """Water current at the vehicle [m/s, NED]."""
        return self._current.velocity_ned.copy()

    @property
    def state_vector(self) -> np.ndarray:
        """The integrated state [p (3), q (4), nu (6), thrust (n)] (a copy), as in sim/kinetics.py."""
        return self._x.copy()

    def _fill_truth(self) -> np.ndarray:
        """The truth vector at the present state, in the plant's own buffer (overwritten by the next call)."""
        _snapshot.fill(self._x, self._u, self._current.velocity_ned, self._p, self._t, self._floor,
                       self._work, self._xdot, self._tv)
        return self._tv

    def nu_dot(self) -> np.ndarray:
        """Body acceleration [m/s^2, rad/s^2] at the present state and commands; on the sea floor the
        push into it is removed (the floor's reaction), so a resting vehicle reads no acceleration."""
        return self._fill_truth()[NU_DOT:NU_DOT + 6].copy()

    def truth_vector(self) -> np.ndarray:
        """The truth vector (layout in sim/truth.py) at the present state, in the plant's own buffer: read it before
        the next step or call, which overwrite it (a compiled reader's cheap truth(); truth() copies it)."""
        return self._fill_truth()

    def truth(self) -> TrueState:
        """An immutable snapshot of the true state (what sensors sample and tests compare to)."""
        return TrueState.from_vector(self._fill_truth().copy())
