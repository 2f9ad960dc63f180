"""One campaign run: its inputs (a row of spec.Spec.runs()) -> its metrics, on the lab's bridge (sim.sitl.lab).

The experiments: `step` (one DOF stepped by `size`, 0 for 1 m / 10 deg, the others held or off), `setpoint`
(a Table-4 set point: all six held, stopped once within band_pct for tail_s, as rov-lab sweep), `helix` (paper
eq. 16 in AUTO), `mission` (a QGC WPL 110 file flown in AUTO), `depth_hold` (ALT_HOLD, sticks centred).
The conditions: the water current (speed toward direction_deg from north, plus down) with its Gauss-Markov
variation; the plant's VehicleModel scaled (the autopilot keeps its nominal parameters); sensor noise scales,
DVL / position-fix dropouts and a stuck thruster (sim.sitl.conditions); autopilot parameters over a .parm.
Metrics (NaN where an experiment has none): step figures (metrics.step_info: rise 10-90 %, settling 5 %, overshoot,
steady error, % of the step), RMS and max path error [m] (3-D for missions, depth for depth_hold), energy the
thrusters drew [Wh], failsafes the autopilot announced, success. A run that raises is a row with status
"failed" and its traceback's last lines: the campaign goes on.
"""
from __future__ import annotations

import math
import traceback

import numpy as np

from gcs_tools.angles import angle_error, unwrap
from gcs_tools.lab.metrics import step_info
from gcs_tools.lab.paper import TARGETS
from gcs_tools.lab.sweep import _Settled
from gcs_tools.waypoints import read as read_waypoints
from sim.sitl.lab import (DOFS, FaultPlan, LabVehicle, fly_helix, fly_mission, hold_depth, scaled_vehicle,
                          sensor_suite)

METRICS = ("rise_time_s", "settling_time_s", "overshoot_pct", "steady_error_pct", "rms_path_error_m",
           "max_path_error_m", "energy_wh", "failsafes", "success", "status", "error")
STEP_METRICS = METRICS[:4]


def _section(inputs: dict, section: str) -> dict:
    n = len(section) + 1
    return {k[n:]: v for k, v in inputs.items() if k.startswith(section + ".")}


def conditions(inputs: dict) -> dict:
    """The keyword arguments every experiment takes from a run's inputs (see the module docstring)."""
    w, veh, sen, ap = (_section(inputs, s) for s in ("water", "vehicle", "sensors", "autopilot"))
    model = scaled_vehicle(inputs["campaign.vehicle"], **veh)
    d = math.radians(w["current_direction_deg"])
    current = (w["current_speed"] * math.cos(d), w["current_speed"] * math.sin(d), w["current_down"])
    variation = (w["variation_std"], w["variation_tau_s"]) if w["variation_std"] > 0 else None
    noise = {k[:-len("_noise")]: v for k, v in sen.items() if k.endswith("_noise")}
    sensors = None
    if any(v != 1.0 for v in noise.values()):
        sensors = sensor_suite(model, inputs["seed"], **noise)
    dropouts = {s: (sen[f"{s}_dropout_start_s"], sen[f"{s}_dropout_s"]) for s in ("dvl", "position")
                if sen[f"{s}_dropout_s"] > 0}
    stuck = (int(sen["stuck_thruster"]), float(sen["stuck_command"])) if sen["stuck_thruster"] >= 0 else None
    params = {k: v for k, v in ap.items() if k not in ("feedback", "parm")}
    return dict(vehicle=model, seed=int(inputs["seed"]), params=ap["parm"] or None, param_values=params or None,
                current=current, current_variation=variation, sensors=sensors,
                faults=FaultPlan(dropouts=dropouts, stuck_thruster=stuck)), ap["feedback"]


def _step(e: dict, kw: dict, feedback: str, setpoint: bool) -> tuple[dict, dict]:
    dof = e["dof"]
    k = DOFS.index(dof)
    size = e["size"] or (1.0 if k < 3 else 10.0)
    delta = np.zeros(6)
    delta[k] = size if k < 3 else math.radians(size)
    floor = (5.0 + size + 30.0) if k == 2 and size > 0 else 50.0
    v = LabVehicle(kw["vehicle"], seed=kw["seed"], params=kw["params"], param_values=kw["param_values"],
                   feedback=feedback, current=kw["current"], current_variation=kw["current_variation"],
                   sensors=kw["sensors"], faults=kw["faults"], depth=5.0, seafloor_depth=floor)
    start = np.asarray(v.feedback().eta, dtype=float).copy()
    start[3:5] = 0.0                                   # level
    active = DOFS if (setpoint or e["active"] == "all") else (dof,)
    v.hold(start, active)
    v.run(2.0 if setpoint else e["pre_s"])
    initial = v.plant.eta.copy()
    v.hold(start + delta, active)
    if setpoint:
        seconds = (abs(size) / 0.5 + 30.0) if k < 3 else 30.0
        until = _Settled(k, delta[k], e["band_pct"], e["tail_s"])
    else:
        seconds, until = e["seconds"], None
    rec = v.run(seconds, until=until)
    t = rec["t"] - rec["t"][0]
    y = rec["eta"][:, k]
    if k == 5:                                        # yaw: continuous through +-180 deg from where it started
        y = initial[5] + unwrap(angle_error(y, initial[5]))
    info = step_info(t, y, initial[k], start[k] + delta[k])
    m = {key: getattr(info, key) for key in STEP_METRICS}
    m.update(energy_wh=v.energy_wh, failsafes=0,
             success=bool(info.meets() if not setpoint else info.steady_error_pct <= TARGETS["steady_error_pct"]))
    return m, {"t": t, "y": y, "target": start[k] + delta[k], "dof": dof}


def _path(r: dict, max_error_m: float, depth_only: bool = False) -> tuple[dict, dict]:
    err = r["pos"] - r["ref"]
    dist = np.abs(err[:, 2]) if depth_only else np.linalg.norm(err, axis=1)
    m = {"rms_path_error_m": float(np.sqrt(np.mean(dist ** 2))), "max_path_error_m": float(np.max(dist)),
         "energy_wh": float(r["energy_wh"]), "failsafes": int(r["failsafes"])}
    m["success"] = bool(r["complete"] and m["failsafes"] == 0 and m["max_path_error_m"] <= max_error_m)
    return m, {"t": r["t"], "pos": r["pos"], "ref": r["ref"]}


def _helix(e, kw, feedback):
    kw = dict(kw)
    current = kw.pop("current")
    r = fly_helix(e["radius"], e["depth_per_rad"], e["turns"], e["speed"], current, **kw)
    return _path(r, e["max_error_m"])


def _mission(e, kw, feedback):
    kw = dict(kw, param_values=dict(kw["param_values"] or {}, WPNAV_SPEED=e["speed"] * 100.0))
    r = fly_mission(read_waypoints(e["file"]), timeout_s=e["timeout_s"], **kw)
    return _path(r, e["max_error_m"])


def _depth_hold(e, kw, feedback):
    r = hold_depth(e["depth"], e["seconds"], **kw)
    return _path(r, e["max_error_m"], depth_only=True)


EXPERIMENT_RUNS = {"step": lambda e, kw, fb: _step(e, kw, fb, False),
                   "setpoint": lambda e, kw, fb: _step(e, kw, fb, True),
                   "helix": _helix, "mission": _mission, "depth_hold": _depth_hold}


def _traceback_summary(exc: BaseException, lines: int = 3) -> str:
    frames = traceback.extract_tb(exc.__traceback__)[-lines:]
    where = " <- ".join(f"{f.filename.rsplit('/', 1)[-1]}:{f.lineno} {f.name}" for f in reversed(frames))
    return f"{type(exc).__name__}: {exc} ({where})"[:500]


def empty_metrics() -> dict:
    return {k: (math.nan if k not in ("failsafes", "success", "status", "error") else None) for k in METRICS} | {
        "failsafes": -1, "success": False, "status": "failed", "error": ""}


def run(inputs: dict, trace: bool = False) -> dict:
    """The row of one run: its inputs and every metric (METRICS). trace: also the time series under "trace"."""
    row = dict(inputs)
    row.update(empty_metrics())
    try:
        kw, feedback = conditions(inputs)
        m, series = EXPERIMENT_RUNS[inputs["campaign.experiment"]](_section(inputs, "experiment"), kw, feedback)
    except Exception as exc:                  # recorded, not lost: the campaign goes on
        row["error"] = _traceback_summary(exc)
        return row
    row.update({k: float(v) if isinstance(v, (float, np.floating)) else v for k, v in m.items()})
    row["status"], row["error"] = "ok", ""
    if trace:
        row["trace"] = series
    return row
