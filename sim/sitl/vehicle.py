"""SITL: the simulated plant and the real autopilot on one simulated clock (the only bridge sim <-> autopilot).

Like ArduPilot's SITL, the autopilot runs unchanged: it receives HAL sensor samples converted from the
plant's simulated sensors and returns thruster commands that drive the plant. The autopilot's clock is
simulated time since its (re)boot, so a reboot restarts its clock as a real one would.

    from sim.sitl import SimulatedVehicle
    v = SimulatedVehicle(vehicle="bluerov2_heavy", seed=0, store="runs/v1", current=(0.3, 0.0, 0.0))
    v.run(5.0)                      # let the EKF align
    v.arm(); v.set_mode("GUIDED")
    v.set_target(position=(10.0, 5.0, 5.0), yaw=0.5)
    v.run(30.0)
    v.truth.eta, v.estimate.eta, v.mode, v.armed
"""
from __future__ import annotations

import math
from dataclasses import replace
from operator import attrgetter
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from autopilot import hal
from autopilot.autopilot import Autopilot, Result
from autopilot.mission.storage import MissionStore
from autopilot.params import Params, registry
from sim import Plant, VehicleModel, load_vehicle
from sim.kinematics import quat_from_euler
from sim.sensors import samples as sim_samples
from sim.sitl import faults

# FRAME_CONFIG the autopilot should use for each shipped vehicle (ArduPilot SITL keeps such defaults per model).
FRAME_FOR_VEHICLE = {"bluerov2_heavy": 2, "bluerov2": 1, "paper_5thruster": 7}

_HAL_TYPES = {name: getattr(hal, name) for name in (
    "ImuSample", "MagSample", "PressureSample", "DvlSample", "PositionFix", "BatterySample", "LeakSample")}
_FIELDS = {name: cls.__slots__ for name, cls in _HAL_TYPES.items()}


def _getter(fields: tuple[str, ...]) -> Callable[[object], tuple]:
    """The values of `fields` of an object, as a tuple (attrgetter returns a bare value for one field)."""
    get = attrgetter(*fields)
    return get if len(fields) > 1 else (lambda obj: (get(obj),))


# sim sample class -> (HAL class, getter of the fields after t): every sample passes through to_hal, so it is
# one dict lookup, one C-level attrgetter and a positional call (the fields match one to one, t first)
_CONVERT = {getattr(sim_samples, name): (cls, _getter(_FIELDS[name][1:])) for name, cls in _HAL_TYPES.items()}


def to_hal(sample, t_offset: float = 0.0) -> hal.SensorSample:
    """Convert a sim-side sample to its HAL message (same class name and fields), shifting its time by -t_offset."""
    try:
        cls, rest = _CONVERT[type(sample)]
    except KeyError:
        raise TypeError(f"to_hal: not a sim sensor sample: {sample!r}") from None
    return cls(sample.t - t_offset, *rest(sample))


def sitl_definitions(vehicle_name: str):
    """The registry with SITL's per-vehicle defaults (FRAME_CONFIG matching the plant's thrusters), and SITL's
    own SIM_* fault parameters (sim/sitl/faults.py), served in the same list as ArduPilot SITL serves its own.

    Changing the default, not the value, keeps a FRAME_CONFIG the user stored or loaded in charge.
    """
    frame = FRAME_FOR_VEHICLE.get(vehicle_name)
    return tuple(replace(d, default=frame) if d.name == "FRAME_CONFIG" and frame is not None else d
                 for d in registry.collect()) + faults.PARAMS


class SimulatedVehicle:
    """Plant + sensors + autopilot in lockstep.

    vehicle: a name in sim/vehicles/, a TOML path or a VehicleModel (sensors: a SensorSuite for the plant,
    None its default). store: the autopilot's parameter directory (None: in memory).
    params: a .parm/.params file loaded at boot (all or nothing). current: NED water current [m/s].
    eta: initial pose [x, y, z, phi, theta, psi] (NED m, rad); z >= 0 (at or below the surface) and above the
    sea floor (seafloor_depth [m], None: bottomless). home: (lat deg, lon deg, alt m) of the NED origin.
    wipe: erase the store's values at the first boot (ArduPilot SITL's -w). gcs_clock: the clock the GCS-loss
    failsafe counts on (Autopilot's gcs_clock; None: simulated time; rov-vehicle gives wall time).
    """

    def __init__(self, vehicle: str | Path = "bluerov2_heavy", seed: int = 0, store: str | Path | None = None,
                 current: Sequence[float] = (0.0, 0.0, 0.0), params: str | Path | None = None,
                 eta: Sequence[float] | None = None, home: tuple[float, float, float] = (0.0, 0.0, 0.0),
                 seafloor_depth: float | None = 50.0, current_variation=None, dt: float = 0.005,
                 param_values: dict | None = None, sensors=None, wipe: bool = False, gcs_clock=None) -> None:
        self.model = vehicle if isinstance(vehicle, VehicleModel) else load_vehicle(vehicle)
        eta = [0.0] * 6 if eta is None else [float(v) for v in eta]
        _check_start(eta, seafloor_depth, self.model.hull_height)
        self.plant = Plant(self.model, seed=seed, current=current, current_variation=current_variation,
                           seafloor_depth=seafloor_depth, sensors=sensors)
        self.plant.reset(eta=eta, nu=[0.0] * 6)
        self.dt = float(dt)
        self.home = home
        self.store = None if store is None else Path(store)
        self.param_file = None if params is None else Path(params)
        self.param_values = dict(param_values or {})
        self.gcs_clock = gcs_clock
        self._wipe = bool(wipe)            # only the first boot wipes; a MAVLink reboot keeps the values
        self.param_load = None             # the LoadResult of the boot's parameter file (None without one)
        # After each control tick's autopilot update, before the plant moves on (as ArduPilot's scheduler runs
        # its GCS tasks after the fast loop): for what reports the tick's instant rather than the plant's
        # response to it (the MAVLink endpoint, the Zenoh telemetry). They cost no extra plant call.
        self.control_hooks: list[Callable[[SimulatedVehicle], None]] = []
        self.tick_hooks: list[Callable[[SimulatedVehicle], None]] = []      # one plant step after each tick
        self.sample_hooks: list[Callable[[SimulatedVehicle, object], None]] = []   # each HAL sample delivered
        # Each batch of HAL samples delivered (in time order, after the autopilot has them). Unlike a sample
        # hook it does not make the plant stop at every sensor sample: with only batch hooks the samples of
        # the steps up to the next tick arrive together, so watching them changes neither the run nor how the plant is stepped.
        self.sample_batch_hooks: list[Callable[[SimulatedVehicle, list], None]] = []
        self.reboot_hooks: list[Callable[[SimulatedVehicle], None]] = []    # after each reboot
        self._idle_u = np.zeros(len(self.model.thrusters))     # thrusters stopped (disarmed); never written
        self._u = self._idle_u
        self.thrust_scale: np.ndarray | None = None     # per thruster, SIM_ENGINE_FAIL/_MUL (None: all healthy)
        self.boot()
        self.faults = faults.FaultInjector(self)

    # ----- boot / reboot ------------------------------------------------------------------------
    def boot(self) -> None:
        """(Re)start the autopilot with its stored parameters, as a power cycle of the flight controller."""
        old = getattr(self, "params", None)
        if old is not None:
            old.close()
        self.params = Params(definitions=sitl_definitions(self.model.name), store=self.store, wipe=self._wipe)
        if self._wipe and self.store is not None:
            MissionStore(self.store).wipe()        # -w wipes the stored mission too (ArduPilot SITL's storage)
        self._wipe = False
        if self.param_file is not None:
            self.param_load = self.params.load_file(self.param_file)
        for name, value in self.param_values.items():
            self.params[name] = value
        self.autopilot = Autopilot(self.params, home=self.home, gcs_clock=self.gcs_clock)
        n_frame, n_plant = self.autopilot.allocator.n_thrusters, len(self.model.thrusters)
        if n_frame != n_plant:
            raise ValueError(f"FRAME_CONFIG {self.params['FRAME_CONFIG']} has {n_frame} thrusters but vehicle "
                             f"{self.model.name!r} has {n_plant}")
        self.boot_t = self.plant.t
        self._next_tick = self.plant.t
        self._u = self._idle_u
        self.plant.sensor_samples()      # samples from before the boot are lost, as on real hardware

    def reboot(self) -> None:
        """MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: the autopilot restarts; the plant keeps moving (thrusters stop)."""
        self.boot()
        for hook in self.reboot_hooks:
            hook(self)

    # ----- the clock ----------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Simulated seconds since the autopilot booted (MAVLink time_boot_ms)."""
        return self.plant.t - self.boot_t

    @property
    def t(self) -> float:
        """Simulated time since the simulation started [s]."""
        return self.plant.t

    def step(self) -> bool:
        """Advance one plant step; returns True when a control tick ran at its start."""
        return self._cycle(None, True)

    def _cycle(self, end: float | None, one_after_tick: bool) -> bool:
        """A control tick if one is due (and the control hooks), then plant steps up to the next tick or `end`
        [s] (one step if end is None, or after a tick when one_after_tick), their samples handed to the
        autopilot, then the tick hooks. Plant.advance stops after the first step at whose end a sensor falls
        due, or, with no sample hooks (samples held to the tick), where the IMU does. True when a tick ran."""
        plant = self.plant
        t = plant.t
        ticked = t + 1e-9 >= self._next_tick
        if ticked:
            autopilot = self.autopilot
            self._control_tick(t)
            self._next_tick += 1.0 / self.params["SCHED_LOOP_RATE"]
            for hook in self.control_hooks:
                hook(self)
            if self.autopilot is not autopilot:
                # a hook rebooted it (MAVLink's PREFLIGHT_REBOOT_SHUTDOWN): the new one's first tick is at
                # its boot instant (boot_t is now t), and its schedule runs from there
                self._control_tick(t)
                self._next_tick = t + 1.0 / self.params["SCHED_LOOP_RATE"]
        single = end is None or (ticked and one_after_tick)
        # without sample hooks nothing looks at the plant between a sample and the next tick: the samples
        # of the steps up to it can wait (Plant.advance hold_samples), in order and before the tick
        plant.advance(self.dt, self._u, 1 if single else self._steps_to_stop(end), not self.sample_hooks)
        samples = plant.sensor_samples()
        if samples:                      # most steps deliver nothing: the IMU comes at the loop rate
            offset, hooks, batch_hooks = self.boot_t, self.sample_hooks, self.sample_batch_hooks
            messages = [to_hal(sample, offset) for sample in samples]
            for message in messages:
                self.autopilot.handle_sample(message)
                for hook in hooks:
                    hook(self, message)
            for hook in batch_hooks:
                hook(self, messages)
        if ticked:
            for hook in self.tick_hooks:
                hook(self)
        return ticked

    def _control_tick(self, t: float) -> None:
        """The autopilot's update at plant time t; its commands drive the plant until the next tick."""
        cmd = self.autopilot.update(t - self.boot_t)
        self._u = cmd.u if cmd.armed else self._idle_u
        if self.thrust_scale is not None:
            self._u = self._u * self.thrust_scale        # a failed thruster gives a fraction of its command

    def _steps_to_stop(self, end: float) -> int:
        """How many plant steps from now until the next control tick falls due or the run's end is reached:
        the steps the loop in run() would take one by one (same clock arithmetic, t += dt), >= 1."""
        dt, next_tick = self.dt, self._next_tick
        t = self.plant.t + dt
        n = 1
        while t < end and t + 1e-9 < next_tick:
            t += dt
            n += 1
        return n

    def run(self, seconds: float, until: Callable[[SimulatedVehicle], bool] | None = None) -> bool:
        """Advance `seconds` of simulated time as fast as the CPU allows; stop early when until(self) is true.

        Returns True if `until` was met (always False without it).
        The steps between two control ticks run in as few compiled plant calls as the sensors allow (they
        stop where a sample falls due, so it reaches the autopilot before the next step, as step by step).
        The tick hooks and `until` see the state one step after their tick, as with step().
        """
        if not math.isfinite(seconds) or seconds < 0:
            raise ValueError(f"seconds must be finite and >= 0, got {seconds!r}")
        end = self.plant.t + seconds - 1e-9
        plant = self.plant
        while plant.t < end:
            # after a tick with someone to tell, one step first: they look at the state one step after it
            if self._cycle(end, until is not None or bool(self.tick_hooks)) and until is not None and until(self):
                return True
        return False

    # ----- the in-process API (same meaning as the MAVLink commands) ----------------------------
    def arm(self, force: bool = False) -> Result:
        return self.autopilot.arm(force=force)

    def disarm(self, force: bool = False) -> Result:
        return self.autopilot.disarm(force=force)

    def set_mode(self, mode: str | int) -> Result:
        return self.autopilot.set_mode(mode)

    def set_target(self, position=None, yaw: float | None = None, velocity=None, attitude=None,
                   thrust: float = 0.5) -> Result:
        """GUIDED targets: position [m NED] (+ velocity feed-forward), or velocity only [m/s NED], or attitude
        (roll, pitch, yaw) [rad] with thrust in [0, 1] (0.5 holds depth)."""
        if attitude is not None:
            q = quat_from_euler(*attitude)
            return self.autopilot.set_guided_attitude(q, thrust)
        if position is not None:
            return self.autopilot.set_guided_position(position, yaw=yaw, velocity_ned=velocity)
        if velocity is not None:
            return self.autopilot.set_guided_velocity(velocity, yaw=yaw)
        return Result(False, "no target given")

    def set_pilot(self, x: float = 0.0, y: float = 0.0, z: float = 0.0, r: float = 0.0) -> Result:
        """Joystick input, MANUAL_CONTROL style, each axis in [-1, 1] (z positive descends)."""
        return self.autopilot.set_pilot_input(hal.PilotInput(t=self.time_s, x=x, y=y, z=z, r=r))

    def gcs_heartbeat(self) -> None:
        self.autopilot.gcs_heartbeat(self.time_s)

    @property
    def truth(self):
        """The plant's true state (sim.truth.TrueState): for tests and telemetry, never for the autopilot."""
        return self.plant.truth()

    @property
    def estimate(self):
        return self.autopilot.estimate

    @property
    def mode(self) -> str:
        return self.autopilot.mode.name

    @property
    def armed(self) -> bool:
        return self.autopilot.armed

    @property
    def mission(self):
        return self.autopilot.mission


def _check_start(eta: list[float], seafloor_depth: float | None, hull_height: float) -> None:
    """ValueError with the reason when the initial pose is not in the water: above the surface, or at or below
    the sea floor (the hull's centre must clear the floor by half its height, where the plant stops it)."""
    if len(eta) != 6 or not all(math.isfinite(v) for v in eta):
        raise ValueError(f"initial pose must be six finite numbers, got {eta!r}")
    depth = eta[2]
    if depth < 0.0:
        raise ValueError(f"initial depth {depth:g} m is above the surface (depth is metres down, 0 at the surface)")
    if seafloor_depth is None:
        return
    if not (math.isfinite(seafloor_depth) and seafloor_depth > 0.0):
        raise ValueError(f"sea floor depth {seafloor_depth:g} m is above the surface (use a depth > 0 m, "
                         "or no sea floor)")
    if depth > seafloor_depth - 0.5 * hull_height:
        raise ValueError(f"initial depth {depth:g} m is at or below the sea floor at {seafloor_depth:g} m "
                         f"(the hull needs {0.5 * hull_height:g} m above it)")


# Every sim sample class must have its HAL twin: fail at import rather than mid-flight.
for _name in _HAL_TYPES:
    assert getattr(sim_samples, _name).__slots__ == _FIELDS[_name], f"sim/HAL field mismatch in {_name}"
