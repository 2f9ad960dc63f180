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
from pathlib import Path

import numpy as np

from autopilot.control.allocation import Allocator
from autopilot.control.controller import Controller
from autopilot.control.setpoint import Setpoint
from autopilot.estimator import Estimator
from autopilot.mission import MissionItem
from autopilot.params import Params
from sim import Plant, load_vehicle
from sim.kinematics import J, quat_from_euler, rotation_from_quat
from sim.kinetics import g_restoring, nu_dot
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

    vehicle: name in sim/vehicles/ or TOML path; params: a .parm file loaded over the SITL defaults;
    param_values: {name: value} applied after it. feedback: "ekf" (plant sensors -> Estimator, as on the
    vehicle) or "truth" (the true state; the plant then runs without sensors, ~10x faster).
    noise_std (6): std of Gaussian noise added to the feedback's [x, y, z, roll, pitch, yaw] [m, rad].
    depth: starting depth [m]; current: NED water current [m/s]; seafloor_depth [m] (the DVL needs a bottom
    within its range to aid the EKF; None: bottomless, as SimulatedVehicle's 50 m by default); align_s: seconds with the thrusters off
    for the EKF to settle before the clock of the experiment starts (ekf only). seed seeds plant, sensors
    and noise. Bad input raises ValueError before anything runs.
    """

    def __init__(self, vehicle: str | Path = "bluerov2_heavy", seed: int = 0, params: str | Path | None = None,
                 param_values: dict | None = None, feedback: str = "ekf", noise_std: Sequence[float] | None = None,
                 depth: float = 5.0, current: Sequence[float] = (0.0, 0.0, 0.0), align_s: float = 5.0,
                 seafloor_depth: float | None = 50.0, dt: float = 0.005) -> None:
        if feedback not in FEEDBACKS:
            raise ValueError(f"feedback must be one of {FEEDBACKS}, got {feedback!r}")
        noise = np.zeros(6) if noise_std is None else np.asarray(noise_std, dtype=float)
        if noise.shape != (6,) or not np.all(np.isfinite(noise)) or np.any(noise < 0):
            raise ValueError(f"noise_std must be 6 finite numbers >= 0, got {noise_std!r}")
        if not (math.isfinite(align_s) and align_s >= 0 and math.isfinite(depth) and dt > 0):
            raise ValueError("align_s, depth must be finite (align_s >= 0) and dt > 0")
        self.model = load_vehicle(vehicle)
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
        self.plant = Plant(self.model, seed=seed, current=current, seafloor_depth=seafloor_depth,
                           sensors=None if feedback == "ekf" else False)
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
                    if noisy:
                        fb = _feedback_with_noise(fb, self.noise_std, self._rng)
                    if self.control_on:
                        tau = self.controller.update(self.tick_dt, fb, self.setpoint)
                        self._u = self.allocator.allocate(tau)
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


# ----- the helix (paper eq. 16) as an AUTO mission --------------------------------------------------------------
def fly_helix(radius: float, depth_per_rad: float, turns: float, speed: float, current: Sequence[float],
              vehicle: str | Path = "bluerov2_heavy", seed: int = 0, params: str | Path | None = None,
              start_depth: float = 2.0, sample_s: float = 0.1) -> dict[str, np.ndarray]:
    """Fly a NAV_LOITER_TURNS helix (centre north of the start, clockwise as paper eq. 16) in AUTO with the EKF.

    The vehicle starts on the helix's first point (x = R, y = 0 from the centre, the paper's t = 0), holds it
    for 5 s, then flies `turns` turns descending depth_per_rad * 2 pi * turns metres at WP speed `speed` [m/s]
    under `current` [m/s NED]. Returns samples every sample_s of t [s], the true position pos (n, 3) and the
    autopilot's reference ref (n, 3), NED [m], over the helix leg only.
    """
    for name, value in (("radius", radius), ("turns", turns), ("speed", speed), ("sample_s", sample_s)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"helix {name} must be > 0, got {value!r}")
    centre = (-radius, 0.0)                                 # start point at the origin, due north of the centre
    end_down = start_depth + depth_per_rad * 2.0 * math.pi * turns
    v = SimulatedVehicle(vehicle=vehicle, seed=seed, params=params, current=current,
                         eta=[0.0, 0.0, start_depth, 0.0, 0.0, 0.0], seafloor_depth=end_down + 30.0,
                         param_values={"WPNAV_SPEED": speed * 100.0})
    v.run(5.0)
    v.mission.set_items([MissionItem.waypoint_ned(0, 0.0, 0.0, 0.0),
                         MissionItem.waypoint_ned(1, 0.0, 0.0, start_depth, hold_s=5.0, radius_m=0.2),
                         MissionItem.helix_ned(2, centre[0], centre[1], end_down, radius_m=radius, turns=turns)])
    for result in (v.set_mode("GUIDED"), v.arm(), v.autopilot.mission_start()):
        if not result.ok:
            raise RuntimeError(f"helix mission refused: {result.reason}")
    if not v.run(60.0, until=lambda veh: veh.autopilot.runner.current == 2):
        raise RuntimeError("the vehicle did not reach the helix's start within 60 s")
    rows_t, rows_p, rows_r = [], [], []
    next_sample = [v.t]

    def sample(veh):
        if veh.t + 1e-9 >= next_sample[0]:
            next_sample[0] += sample_s
            rows_t.append(veh.t)
            rows_p.append(veh.plant.eta[:3])
            rows_r.append(veh.autopilot.position_target.position_ned.copy())
    v.tick_hooks.append(sample)
    expected = 2 * math.pi * turns * math.hypot(radius, depth_per_rad) / speed
    v.run(expected * 1.5 + 30.0, until=lambda veh: veh.autopilot.runner.complete)
    t = np.array(rows_t)
    return {"t": t - t[0], "pos": np.array(rows_p), "ref": np.array(rows_r)}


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
