"""The lab's bridge (like sim/sitl/vehicle.py): the plant and the autopilot's own parts, driven the way the paper did.

The autopilot's public modes always hold every DOF. the paper's experiments need what they cannot offer:
  - only some DOFs' controllers running, the others off (paper Table 3: "with the other controllers deactivated");
  - Gaussian noise added to the controller's feedback (paper Fig. 8b);
  - no control at all (paper Fig. 8a, red);
  - many short runs quickly (paper Table 4), with the true state as feedback instead of the EKF.
`LabVehicle` composes the real parts for that: sim.Plant (+ its sensors), the autopilot's Estimator (EKF),
Controller and Allocator with their parameters; each control tick it forms the feedback (EKF estimate or true
state, plus optional noise), asks the Controller for tau with a Setpoint that leaves the switched-off DOFs nan,
allocates it, and steps the plant. `fly_helix` flies the paper's helix as an AUTO mission on SimulatedVehicle.
`plant_derivative` gives the linearisation the reference model (sim/kinetics.py) in eta, nu coordinates.

Frames: NED earth, body FRD; SI units, radians. Every random source is seeded.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from types import SimpleNamespace
from pathlib import Path

import numpy as np

from autopilot.control.allocation import Allocator
from autopilot.control.controller import Controller
from autopilot.control.setpoint import Setpoint
from autopilot.estimator import Estimator
from autopilot.mavlink.mission_protocol import item_from_message
from autopilot.mission import MissionItem
from autopilot.params import Params
from sim import Plant, VehicleModel, load_vehicle
from sim.kinematics import J, quat_from_euler, rotation_from_quat
from sim.kinetics import g_restoring, nu_dot
from sim.sitl.conditions import (DROPOUT_SENSORS, NOISE_FIELDS, VEHICLE_SCALES, EnergyMeter, FaultPlan,  # noqa: F401
                                  scaled_vehicle, sensor_suite)  # (the lab reaches the conditions through here)
from sim.sitl.vehicle import SimulatedVehicle, sitl_definitions, to_hal

DOFS = ("x", "y", "z", "roll", "pitch", "yaw")
FEEDBACKS = ("ekf", "truth")


# ----- the reference model in Fossen's coordinates (for the linearisation) ------------------------------------
def plant_derivative(model, eta, nu, tau, current_ned=(0.0, 0.0, 0.0)) -> np.ndarray:
    """[eta_dot; nu_dot] (12) of the reference model for a body wrench tau [N, N m] applied directly.

    eta_dot = J(eta) nu (paper eq. 6 / 12, Fossen 2021 eq. 2.53), nu_dot from the equation of motion
    (sim/kinetics.py, paper eq. 5 with added mass, quadratic drag and current). Fully submerged.
    """
    eta = np.asarray(eta, dtype=float)
    R = rotation_from_quat(quat_from_euler(*eta[3:]))
    return np.concatenate([J(eta) @ np.asarray(nu, dtype=float), nu_dot(model, R, nu, current_ned, tau)])


def trim_wrench(model, eta) -> np.ndarray:
    """The wrench [N, N m] that holds the vehicle at rest at pose eta: tau = g(eta) (Fossen 2021 eq. 4.6)."""
    eta = np.asarray(eta, dtype=float)
    R = rotation_from_quat(quat_from_euler(*eta[3:]))
    return g_restoring(model.W, model.B, model.r_G, model.r_B, R)


# ----- feedback --------------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Feedback:
    """What the controller reads of an estimate (the fields of autopilot.estimator.Estimate it uses)."""
    position_ned: np.ndarray
    velocity_ned: np.ndarray
    velocity_body: np.ndarray
    quaternion: np.ndarray
    euler: np.ndarray
    omega_body: np.ndarray

    @property
    def eta(self) -> np.ndarray:
        return np.concatenate((self.position_ned, self.euler))


def _feedback_with_noise(fb, noise_std: np.ndarray, rng: np.random.Generator) -> Feedback:
    """fb with additive Gaussian white noise on eta's channels (paper Fig. 8b); quaternion kept consistent."""
    n = rng.standard_normal(6) * noise_std
    euler = fb.euler + n[3:]
    return Feedback(position_ned=fb.position_ned + n[:3], velocity_ned=fb.velocity_ned,
                    velocity_body=fb.velocity_body, quaternion=quat_from_euler(*euler), euler=euler,
                    omega_body=fb.omega_body)


def _truth_feedback(plant: Plant) -> Feedback:
    q, nu = plant.quaternion, plant.nu
    eta = plant.eta
    return Feedback(position_ned=eta[:3], velocity_ned=rotation_from_quat(q) @ nu[:3], velocity_body=nu[:3],
                    quaternion=q, euler=eta[3:], omega_body=nu[3:])


# ----- the lab vehicle ---------------------------------------------------------------------------------------------
class LabVehicle:
    """A plant with the autopilot's estimator, controller and allocator, some DOFs' controllers switched off.

    vehicle: name in sim/vehicles/, TOML path or a VehicleModel (sim.sitl.conditions.scaled_vehicle);
    params: a .parm file loaded over the SITL defaults; param_values: {name: value} applied after it. feedback: "ekf" (plant sensors -> Estimator, as on the
    vehicle) or "truth" (the true state; the plant then runs without sensors, ~10x faster).
    noise_std (6): std of Gaussian noise added to the feedback's [x, y, z, roll, pitch, yaw] [m, rad].
    depth: starting depth [m]; current: NED water current [m/s]; seafloor_depth [m] (the DVL needs a bottom
    within its range to aid the EKF; None: bottomless, as SimulatedVehicle's 50 m by default); align_s: seconds with the thrusters off
    for the EKF to settle before the clock of the experiment starts (ekf only). seed seeds plant, sensors
    and noise. Campaign conditions (sim/sitl/conditions.py): current_variation (std m/s, time constant s),
    sensors (a SensorSuite in place of the default, ekf only), faults (a FaultPlan on the experiment's clock).
    `energy_wh`: energy the thrusters drew since the experiment started. Bad input raises ValueError before
    anything runs.
    """

    def __init__(self, vehicle: str | Path = "bluerov2_heavy", seed: int = 0, params: str | Path | None = None,
                 param_values: dict | None = None, feedback: str = "ekf", noise_std: Sequence[float] | None = None,
                 depth: float = 5.0, current: Sequence[float] = (0.0, 0.0, 0.0), align_s: float = 5.0,
                 seafloor_depth: float | None = 50.0, dt: float = 0.005, current_variation=None,
                 sensors=None, faults: FaultPlan | None = None) -> None:
        if feedback not in FEEDBACKS:
            raise ValueError(f"feedback must be one of {FEEDBACKS}, got {feedback!r}")
        noise = np.zeros(6) if noise_std is None else np.asarray(noise_std, dtype=float)
        if noise.shape != (6,) or not np.all(np.isfinite(noise)) or np.any(noise < 0):
            raise ValueError(f"noise_std must be 6 finite numbers >= 0, got {noise_std!r}")
        if not (math.isfinite(align_s) and align_s >= 0 and math.isfinite(depth) and dt > 0):
            raise ValueError("align_s, depth must be finite (align_s >= 0) and dt > 0")
        self.model = vehicle if isinstance(vehicle, VehicleModel) else load_vehicle(vehicle)
        self.params = Params(definitions=sitl_definitions(self.model.name))
        if params is not None:
            self.params.load_file(params)
        for name, value in (param_values or {}).items():
            self.params[name] = value
        self.allocator = Allocator(self.params)
        if self.allocator.n_thrusters != len(self.model.thrusters):
            raise ValueError(f"FRAME_CONFIG {self.params['FRAME_CONFIG']} does not match vehicle {self.model.name}")
        self.controller = Controller(self.params, self.allocator)
        self.feedback_kind = feedback
        self.estimator = Estimator(self.params) if feedback == "ekf" else None
        self.plant = Plant(self.model, seed=seed, current=current, current_variation=current_variation,
                           seafloor_depth=seafloor_depth,
                           sensors=(sensors if feedback == "ekf" else False))
        self.faults = faults or FaultPlan()
        self._energy = EnergyMeter(self.model)
        self.plant.reset(eta=[0.0, 0.0, depth, 0.0, 0.0, 0.0])
        self.noise_std = noise
        self._rng = np.random.default_rng(np.random.SeedSequence([seed, 6]))   # the noise's own stream
        self.dt = float(dt)
        self.tick_dt = 1.0 / self.params["SCHED_LOOP_RATE"]
        self.control_on = False
        self.setpoint = Setpoint()
        self._u = np.zeros(len(self.model.thrusters))
        self._next_tick = 0.0
        self.t0 = 0.0
        if self.estimator is not None and align_s > 0:
            self._advance(align_s, None)       # thrusters off: the EKF aligns
        self.t0 = self.plant.t

    # ----- references ------------------------------------------------------------------------------------
    def feedback(self):
        """The controller's feedback now (EKF estimate or truth), without the noise."""
        if self.estimator is None:
            return _truth_feedback(self.plant)
        self.estimator.predict_to(self.plant.t)
        return self.estimator.estimate

    def hold(self, reference: Sequence[float], active: Sequence[str] = DOFS) -> None:
        """Run the controllers of the `active` DOFs toward reference = [x, y, z, roll, pitch, yaw] (NED m, rad);
        the others are off (nan in the Setpoint). An empty `active` switches all control off (thrusters idle)."""
        ref = np.asarray(reference, dtype=float)
        unknown = set(active) - set(DOFS)
        if ref.shape != (6,) or not np.all(np.isfinite(ref)) or unknown:
            raise ValueError(f"reference must be 6 finite numbers and active a subset of {DOFS}, "
                             f"got {reference!r}, unknown {sorted(unknown)}")
        mask = np.array([d in active for d in DOFS])
        ref = np.where(mask, ref, np.nan)
        self.setpoint = Setpoint(position_ned=ref[:3], velocity_ned=np.where(mask[:3], 0.0, np.nan),
                                 attitude=ref[3:], rates=np.where(mask[3:], 0.0, np.nan))
        if not self.control_on and mask.any():
            self.controller.reset(self.feedback())
        self.control_on = bool(mask.any())

    @property
    def energy_wh(self) -> float:
        """Energy the thrusters drew since the experiment started [Wh] (conditions.EnergyMeter)."""
        return self._energy.wh

    # ----- the clock ---------------------------------------------------------------------------------------
    @property
    def t(self) -> float:
        """Seconds since the experiment started (after the alignment)."""
        return self.plant.t - self.t0

    def run(self, seconds: float, until: Callable[[LabVehicle], bool] | None = None) -> dict[str, np.ndarray]:
        """Advance `seconds` (stop early once until(self) is true at a control tick); returns the record of
        every control tick: t [s], eta (true), fb (feedback as the controller saw it, noise included), tau."""
        if not (math.isfinite(seconds) and seconds >= 0):
            raise ValueError(f"seconds must be finite and >= 0, got {seconds!r}")
        rec: dict[str, list] = {"t": [], "eta": [], "fb": [], "tau": []}
        self._advance(seconds, rec, until)
        return {k: np.array(v) for k, v in rec.items()}

    def _advance(self, seconds: float, rec, until=None) -> None:
        plant, est, noisy = self.plant, self.estimator, bool(np.any(self.noise_std > 0))
        end = plant.t + seconds - 1e-9
        while plant.t < end:
            if plant.t + 1e-9 >= self._next_tick:
                self._next_tick += self.tick_dt
                fb = self.feedback()        # the EKF predicts and fuses at every tick, as in Autopilot.update
                if rec is not None:
                    self.faults.apply_sensors(plant.sensors, self.t)
                    self._energy.add(plant, self.tick_dt)
                    if noisy:
                        fb = _feedback_with_noise(fb, self.noise_std, self._rng)
                    if self.control_on:
                        tau = self.controller.update(self.tick_dt, fb, self.setpoint)
                        self._u = self.faults.command(self.allocator.allocate(tau))
                    else:
                        tau = np.zeros(6)
                        self._u = np.zeros_like(self._u)
                    rec["t"].append(self.t)
                    rec["eta"].append(plant.eta)
                    rec["fb"].append(fb.eta)
                    rec["tau"].append(tau)
                    if until is not None and until(self):
                        return
            plant.step(self.dt, self._u)
            if est is not None:
                for sample in plant.sensor_samples():
                    if type(sample).__name__ not in ("BatterySample", "LeakSample"):
                        est.handle(to_hal(sample))


# ----- missions in AUTO and depth hold on SimulatedVehicle (the helix is one) ------------------------------------
class _Instruments:
    """Campaign conditions on a SimulatedVehicle: the FaultPlan at every control tick (dropouts on the clock
    from `t0`, a stuck thruster's command in place of the autopilot's), the energy the thrusters draw and the
    failsafes the autopilot announces."""

    def __init__(self, v: SimulatedVehicle, faults: FaultPlan | None, t0: float) -> None:
        self.faults, self.t0, self.energy = faults or FaultPlan(), t0, EnergyMeter(v.model)
        self.dt = 1.0 / v.params["SCHED_LOOP_RATE"]
        v.control_hooks.append(self._control)

    def _control(self, v: SimulatedVehicle) -> None:
        self.faults.apply_sensors(v.plant.sensors, v.t - self.t0)
        if v.armed:
            v._u = self.faults.command(v._u)      # the plant's command until the next tick (sim.sitl.vehicle)
        self.energy.add(v.plant, self.dt)

    @staticmethod
    def failsafes(v: SimulatedVehicle) -> int:
        return sum(1 for ev in v.autopilot.events_since(0)[0] if ev.kind == "failsafe")


def _sampler(rows: dict, sample_s: float, target: Callable[[SimulatedVehicle], np.ndarray], start: float):
    """A tick hook recording t, the true position and target(v) every sample_s from `start` into rows' lists."""
    next_sample = [start]

    def sample(veh):
        if veh.t + 1e-9 >= next_sample[0]:
            next_sample[0] += sample_s
            rows["t"].append(veh.t)
            rows["pos"].append(veh.plant.eta[:3])
            rows["ref"].append(target(veh))
    return sample


def _vehicle(vehicle, seed, params, current, eta, seafloor_depth, param_values, current_variation, sensors):
    return SimulatedVehicle(vehicle=vehicle, seed=seed, params=params, current=current, eta=eta,
                            seafloor_depth=seafloor_depth, param_values=param_values,
                            current_variation=current_variation, sensors=sensors)


def fly_mission(items: Sequence, vehicle: str | Path | VehicleModel = "bluerov2_heavy", seed: int = 0,
                params: str | Path | None = None, param_values: dict | None = None,
                current: Sequence[float] = (0.0, 0.0, 0.0), current_variation=None, sensors=None,
                faults: FaultPlan | None = None, start_eta: Sequence[float] = (0.0, 0.0, 2.0, 0.0, 0.0, 0.0),
                seafloor_depth: float | None = 50.0, sample_from: int = 0, sample_s: float = 0.1,
                timeout_s: float = 600.0, align_s: float = 5.0) -> dict:
    """Fly `items` (MissionItems, or anything with their fields, as gcs_tools.waypoints.Waypoint; item 0 is home) in AUTO with the EKF: align for align_s, GUIDED, arm, start the mission,
    then record every sample_s from when the runner reaches item `sample_from` until the mission completes (or
    timeout_s more). Returns t [s] (from the first sample), pos (n, 3) true NED position and ref (n, 3) the
    autopilot's position target [m], complete (bool), failsafes (announced), energy_wh (thrusters, whole flight).
    Conditions (sim/sitl/conditions.py): vehicle may be a scaled VehicleModel, sensors a SensorSuite, faults a
    FaultPlan on the clock from the start of the mission."""
    v = _vehicle(vehicle, seed, params, current, list(start_eta), seafloor_depth, param_values, current_variation,
                 sensors)
    v.run(align_s)
    v.mission.set_items([i if isinstance(i, MissionItem) else MissionItem(
        i.seq, i.frame, i.command, i.current, i.autocontinue, i.param1, i.param2, i.param3, i.param4, i.x, i.y, i.z)
        for i in items])
    inst = _Instruments(v, faults, v.t)
    for result in (v.set_mode("GUIDED"), v.arm(), v.autopilot.mission_start()):
        if not result.ok:
            raise RuntimeError(f"mission refused: {result.reason}")
    if sample_from > 0 and not v.run(60.0, until=lambda veh: veh.autopilot.runner.current >= sample_from):
        raise RuntimeError(f"the vehicle did not reach mission item {sample_from} within 60 s")
    rows: dict[str, list] = {"t": [], "pos": [], "ref": []}
    v.tick_hooks.append(_sampler(rows, sample_s, lambda veh: veh.autopilot.position_target.position_ned.copy(),
                               v.t))
    complete = v.run(timeout_s, until=lambda veh: veh.autopilot.runner.complete)
    t = np.array(rows["t"])
    return {"t": t - t[0], "pos": np.array(rows["pos"]), "ref": np.array(rows["ref"]), "complete": bool(complete),
            "failsafes": inst.failsafes(v), "energy_wh": inst.energy.wh}


def hold_depth(depth: float, seconds: float, vehicle: str | Path | VehicleModel = "bluerov2_heavy", seed: int = 0,
               params: str | Path | None = None, param_values: dict | None = None,
               current: Sequence[float] = (0.0, 0.0, 0.0), current_variation=None, sensors=None,
               faults: FaultPlan | None = None, seafloor_depth: float | None = 50.0, sample_s: float = 0.1,
               align_s: float = 5.0) -> dict:
    """ALT_HOLD for `seconds` with the sticks centred (the pilot away), from rest at `depth` [m]. Returns t, pos
    (true NED) and ref (the autopilot's set-point position: nan horizontally, the held depth) as fly_mission,
    failsafes, energy_wh."""
    v = _vehicle(vehicle, seed, params, current, [0.0, 0.0, depth, 0.0, 0.0, 0.0], seafloor_depth, param_values,
                 current_variation, sensors)
    v.run(align_s)
    inst = _Instruments(v, faults, v.t)
    for result in (v.set_mode("ALT_HOLD"), v.arm()):
        if not result.ok:
            raise RuntimeError(f"depth hold refused: {result.reason}")
    rows: dict[str, list] = {"t": [], "pos": [], "ref": []}
    # the depth ALT_HOLD holds is the one it found when engaged (the vehicle rises a little while it aligns)
    v.tick_hooks.append(_sampler(rows, sample_s, lambda veh: np.array(veh.autopilot.last_setpoint.position_ned), v.t))
    v.run(seconds)
    t = np.array(rows["t"])
    return {"t": t - t[0], "pos": np.array(rows["pos"]), "ref": np.array(rows["ref"]), "complete": True,
            "failsafes": inst.failsafes(v), "energy_wh": inst.energy.wh}


def mission_from_wire(fields: Sequence[dict]) -> list[MissionItem]:
    """MissionItems from the MISSION_ITEM_INT fields a ground station uploads (gcs_tools.waypoints'
    Waypoint.to_message_fields: lat/lon in 1e-7 deg, LOCAL_NED x, y in 1e-4 m), read by the MAVLink layer's own
    item_from_message: the mission an upload through rov-vehicle's endpoint would store, without the link."""
    return [item_from_message(SimpleNamespace(get_type=lambda: "MISSION_ITEM_INT", **f)) for f in fields]


def helix_items(radius: float, depth_per_rad: float, turns: float, start_depth: float = 2.0) -> list[MissionItem]:
    """The paper's eq. 16 helix as a mission: home, a waypoint at the start holding 5 s, NAV_LOITER_TURNS with its
    centre `radius` south of the start (the start is the helix's first point, the paper's t = 0), clockwise."""
    end_down = start_depth + depth_per_rad * 2.0 * math.pi * turns
    return [MissionItem.waypoint_ned(0, 0.0, 0.0, 0.0),
            MissionItem.waypoint_ned(1, 0.0, 0.0, start_depth, hold_s=5.0, radius_m=0.2),
            MissionItem.helix_ned(2, -radius, 0.0, end_down, radius_m=radius, turns=turns)]


def fly_helix(radius: float, depth_per_rad: float, turns: float, speed: float, current: Sequence[float],
              vehicle: str | Path | VehicleModel = "bluerov2_heavy", seed: int = 0, params: str | Path | None = None,
              start_depth: float = 2.0, sample_s: float = 0.1, param_values: dict | None = None,
              **conditions) -> dict:
    """Fly a NAV_LOITER_TURNS helix (centre north of the start, clockwise as paper eq. 16) in AUTO with the EKF.

    The vehicle starts on the helix's first point (x = R, y = 0 from the centre, the paper's t = 0), holds it
    for 5 s, then flies `turns` turns descending depth_per_rad * 2 pi * turns metres at WP speed `speed` [m/s]
    under `current` [m/s NED]. Returns fly_mission's record over the helix leg only: t [s], the true position
    pos (n, 3) and the autopilot's reference ref (n, 3), NED [m], complete, failsafes, energy_wh.
    conditions: fly_mission's current_variation, sensors, faults.
    """
    for name, value in (("radius", radius), ("turns", turns), ("speed", speed), ("sample_s", sample_s)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"helix {name} must be > 0, got {value!r}")
    items = helix_items(radius, depth_per_rad, turns, start_depth)
    expected = 2 * math.pi * turns * math.hypot(radius, depth_per_rad) / speed
    return fly_mission(items, vehicle, seed, params, dict(param_values or {}, WPNAV_SPEED=speed * 100.0),
                       current=current, start_eta=(0.0, 0.0, start_depth, 0.0, 0.0, 0.0),
                       seafloor_depth=items[2].z + 30.0, sample_from=2, sample_s=sample_s,
                       timeout_s=expected * 1.5 + 30.0, **conditions)


def controller_nominal(vehicle: str | Path = "bluerov2_heavy", params: str | Path | None = None,
                       param_values: dict | None = None) -> dict:
    """What the controller assumes of the vehicle, for tuning on the linear model: its nominal diagonal inertia
    M_kk [kg, kg m^2] (loops output accelerations; tau_k = M_kk a_k), whether it cancels g(eta) (CTL_RESTORE),
    each DOF's capability [N, N m] (allocator axis limits), the loop rate [Hz], the structure and all gains."""
    lab = LabVehicle(vehicle, params=params, param_values=param_values, feedback="truth", align_s=0.0)
    p = lab.params
    return {"M_diag": lab.allocator.frame.M_diag.copy(), "restore": bool(p["CTL_RESTORE"]),
            "axis_limits": lab.allocator.axis_limits.copy(), "loop_hz": float(p["SCHED_LOOP_RATE"]),
            "structure": int(p["CTL_STRUCTURE"]), "uncontrollable": lab.allocator.uncontrollable,
            "params": {name: p[name] for name in p.names()}}
