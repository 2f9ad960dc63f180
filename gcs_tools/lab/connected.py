"""`rov-lab step --connect URL` and `rov-lab helix --connect URL`: the lab's flights on any MAVLink vehicle.

The vehicle is flown only through MAVLink (modes, arming, targets: gcs_tools.lab.remote) and scored on the
plant's truth from Zenoh (rov/<sysid>/truth), so our autopilot (`rov-vehicle`) and ArduSub's
(`rov-vehicle --ardupilot-json` under a real ArduSub SITL) are measured the same way on the same water.
`--in-process` flies the same code on our SimulatedVehicle in this process (gcs_tools.lab.local), the
like-for-like reference of a connected run of our own rov-vehicle.

Steps (the in-process lab's sizes, gcs_tools/lab/steps.py): from a hold at DEPTH_M, depth +1 m in ALT_HOLD
(the depth target streamed), then in GUIDED yaw +10 deg and north +1 m (position targets with yaw); each
recorded for STEP_S on the truth and scored with MATLAB's stepinfo (gcs_tools/lab/metrics.py).
Helix: the lab's helix (radius, depth per radian, turns) as a waypoint mission in AUTO, WAYPOINTS_PER_TURN
points along it at its true depth (GLOBAL_RELATIVE_ALT, altitude = minus the true depth: both autopilots
put home at the true surface), started where the vehicle
holds; scored by the distance from the true path to the helix (closest point, per axis), since two
autopilots do not keep the same timing along a waypoint path.
The vehicle's frame (its EKF origin and its depth zero) is tied to the truth once at the start: the offset
between its estimate and the truth is measured there and taken out of every target.
With --mcap/--rrd each recorded flight is written as a lab run (gcs_tools/mcapfile/lab.py) on the vehicle's simulated
time: `step_z`, `step_yaw`, `step_x` (time from the step; the reference is the pose at the step with the stepped
DOF at its target, in the truth's frame) and `helix` (the reference is the helix's point nearest the truth).
"""
from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from gcs_tools.angles import angle_error, unwrap
from gcs_tools.lab.metrics import step_info
from gcs_tools.lab.remote import RemoteVehicle
from gcs_tools.lab.report import Report, write_json
from gcs_tools.mcapfile.lab import DOFS, LabRun, requested, write_requested

DEPTH_M, STEP_S, HOLD_S = 5.0, 30.0, 15.0
STEPS = {"z": 1.0, "yaw": math.radians(10.0), "x": 1.0}
WAYPOINTS_PER_TURN = 24
M_PER_DEG = 111318.84502145034          # ArduPilot's metres per degree of latitude
SERIES_HZ = 10.0                        # time series kept in the JSON, per simulated second


def prepare(r, depth: float = DEPTH_M, hold_s: float = HOLD_S) -> dict:
    """Arm in MANUAL, dive in ALT_HOLD to `depth` (true) and hold hold_s; returns the vehicle-to-truth offsets.
    r: a RemoteVehicle (gcs_tools/lab/remote.py) or a LocalVehicle (gcs_tools/lab/local.py)."""
    r.wait_ready(180.0)
    start = r.time_s()              # the vehicle's clock at the start (an in-process twin idles until then)
    r.set_mode("MANUAL")
    r.arm()
    r.set_mode("ALT_HOLD")
    dz = r.depth_offset()
    r.wait_until(lambda: abs(r.truth.latest()[1][2] - depth) < 0.1, 120.0,
                 every=lambda: r.send_depth_target(depth - dz), what=f"{depth:g} m")
    r.run_for(hold_s, every=lambda: r.send_depth_target(depth - dz))
    e, true, _ = r.estimate_and_truth()
    return {"depth_offset_m": dz, "position_offset_m": (true[:3] - np.array(e["position"])).tolist(),
            "start_time_s": start}


def _record(r, seconds: float, every) -> tuple[np.ndarray, np.ndarray]:
    start = r.time_s()
    r.run_for(seconds, every=every)
    t, rows = r.truth.since(start)
    return t - start, rows


def _series(t, y, target) -> dict:
    keep = np.unique(np.searchsorted(t, np.arange(0.0, t[-1], 1.0 / SERIES_HZ)))
    keep = keep[keep < len(t)]
    return {"t": t[keep].tolist(), "y": np.asarray(y)[keep].tolist(), "target": float(target)}


def _step_run(runs, dof: str, t, rows, target) -> None:
    """A step's lab run (module docstring) appended to runs (None: not recording)."""
    if runs is not None and len(t):
        reference = np.array(rows[0, :6], dtype=float)
        reference[DOFS.index(dof)] = target
        runs.append(LabRun.of(f"step_{dof}", t, rows[:, :6], reference))


def fly_steps(r, dofs=tuple(STEPS), step_s: float = STEP_S, hold_s: float = HOLD_S, depth: float = DEPTH_M,
              runs: list | None = None) -> dict:
    """The steps of `dofs` (module docstring; in the order z, yaw, x, each recorded step_s after the holds of
    hold_s); {dof: {stepinfo..., series}} plus the offsets and settings. runs: a list to append each step's
    LabRun to (--mcap/--rrd), or None."""
    unknown = set(dofs) - set(STEPS)
    if unknown or not dofs:
        raise ValueError(f"steps must be some of {', '.join(STEPS)}, got {', '.join(dofs) or 'none'}")
    offsets = prepare(r, depth, hold_s)
    dz = offsets["depth_offset_m"]
    out = {"offsets": offsets, "settings": {"steps": [d for d in STEPS if d in dofs], "step_s": step_s,
                                            "hold_s": hold_s, "depth_m": depth}}
    if "z" in dofs:
        z0 = float(r.truth.latest()[1][2])
        t, rows = _record(r, step_s, lambda: r.send_depth_target(z0 + STEPS["z"] - dz))
        out["z"] = _score(t, rows[:, 2], z0, z0 + STEPS["z"])
        _step_run(runs, "z", t, rows, z0 + STEPS["z"])
    if "yaw" not in dofs and "x" not in dofs:
        return out
    r.set_mode("GUIDED")
    e = r.estimate()
    hold, yaw = list(e["position"]), float(e["attitude"][2])
    r.run_for(hold_s, every=lambda: r.send_position_target(*hold, yaw=yaw))
    if "yaw" in dofs:
        psi0 = float(r.truth.latest()[1][5])
        yaw += STEPS["yaw"]
        t, rows = _record(r, step_s, lambda: r.send_position_target(*hold, yaw=yaw))
        psi = psi0 + unwrap(angle_error(rows[:, 5], psi0))
        out["yaw"] = _score(t, np.degrees(psi), math.degrees(psi0), math.degrees(psi0 + STEPS["yaw"]))
        _step_run(runs, "yaw", t, rows, float(rows[0, 5]) + float(angle_error(psi0 + STEPS["yaw"], rows[0, 5])))
    if "x" in dofs:
        x0 = float(r.truth.latest()[1][0])
        goal = [hold[0] + STEPS["x"], hold[1], hold[2]]
        t, rows = _record(r, step_s, lambda: r.send_position_target(*goal, yaw=yaw))
        out["x"] = _score(t, rows[:, 0], x0, x0 + STEPS["x"])
        _step_run(runs, "x", t, rows, x0 + STEPS["x"])
    return out


def _score(t, y, initial, target) -> dict:
    info = step_info(t, y, initial, target).as_dict()
    return {**info, "initial": float(initial), "series": _series(t, y, target)}


def helix_points(radius: float, depth_per_rad: float, turns: float, n: int) -> np.ndarray:
    """(n, 3) NED points of the lab's helix from its start (north = R cos s, east = R sin s, down = c s),
    relative to the centre, for s from 0 to 2 pi turns."""
    s = np.linspace(0.0, 2 * math.pi * turns, n)
    return np.column_stack([radius * np.cos(s), radius * np.sin(s), depth_per_rad * s])


def fly_helix(r, radius: float, depth_per_rad: float, turns: float, speed: float, hold_s: float = HOLD_S,
              depth: float = DEPTH_M, runs: list | None = None) -> dict:
    """The helix as a waypoint mission (module docstring); errors against the dense helix on the truth.
    runs: a list to append the flight's LabRun to (--mcap/--rrd), or None."""
    from gcs_tools.client import M
    from gcs_tools.waypoints import Waypoint
    offsets = prepare(r, depth, hold_s)
    lat0, lon0, at = r.global_position()
    start_true = r.truth_at(at)
    start_true = (start_true if start_true is not None else r.truth.latest()[1])[:3]
    centre_true = start_true - np.array([radius, 0.0, 0.0])
    path = centre_true + helix_points(radius, depth_per_rad, turns, int(WAYPOINTS_PER_TURN * turns) + 1)
    items = [r.home_item(),
             Waypoint(1, M.MAV_FRAME_MISSION, M.MAV_CMD_DO_CHANGE_SPEED, param1=1, param2=speed, param3=-1)]
    for k, p in enumerate(path[1:]):
        north, east = p[:2] - start_true[:2]          # from where the vehicle is: its GLOBAL_POSITION_INT
        lat = lat0 + north / M_PER_DEG
        lon = lon0 + east / (M_PER_DEG * math.cos(math.radians(lat0)))
        # altitude above home = minus the true depth: both autopilots put home at the true surface (ArduSub
        # takes home's altitude from its GPS, which SITL models at the true altitude), while ArduSub's
        # barometer depth (ALT_HOLD, LOCAL_POSITION_NED) is zeroed where the vehicle was at boot
        items.append(Waypoint(k + 2, M.MAV_FRAME_GLOBAL_RELATIVE_ALT, M.MAV_CMD_NAV_WAYPOINT, x=lat, y=lon,
                              z=-p[2]))
    r.upload_mission(items)
    start = r.time_s()
    r.set_mode("AUTO")
    duration = 2 * math.pi * turns * math.hypot(radius, depth_per_rad) / speed
    r.wait_mission_complete(4.0 * duration + 30.0)
    t, rows = r.truth.since(start)
    dense = centre_true + helix_points(radius, depth_per_rad, turns, 20000)
    pos = rows[:, :3]
    nearest = dense[cKDTree(dense).query(pos)[1]]
    err = pos - nearest
    if runs is not None:
        runs.append(LabRun.of("helix", t, pos, nearest))
    rms, std = np.sqrt(np.mean(err ** 2, axis=0)), np.std(err, axis=0)
    axes = ("x", "y", "z")
    keep = np.unique(np.searchsorted(t, np.arange(t[0], t[-1], 1.0 / SERIES_HZ)))
    keep = keep[keep < len(t)]
    return {"offsets": offsets,
            "rms_m": dict(zip(axes, rms.tolist())), "std_m": dict(zip(axes, std.tolist())),
            "max_distance_m": float(np.linalg.norm(err, axis=1).max()), "duration_s": float(t[-1] - t[0]),
            "path": (pos[keep] - centre_true).tolist(), "reference": (dense[::100] - centre_true).tolist(),
            "settings": {"radius_m": radius, "depth_per_rad_m": depth_per_rad, "turns": turns, "speed_m_s": speed,
                         "waypoints": len(path) - 1}}


def vehicle_for(args):
    """The vehicle a run flies: args.connect's over MAVLink and Zenoh, or with args.in_process our
    SimulatedVehicle in this process on rov-vehicle's world options (gcs_tools/lab/local.py)."""
    if getattr(args, "in_process", False):
        from gcs_tools.lab.local import LocalVehicle
        return LocalVehicle(args.vehicle, seed=args.seed, current=args.current or (0.0, 0.0, 0.0),
                            params=args.params, depth=args.start_depth, start_time=args.start_time)
    return RemoteVehicle(args.connect, args.zenoh, sysid=args.sysid, timeout=args.timeout)


def run(args, what: str) -> dict:
    """rov-lab step|helix --connect (or --in-process): fly it, write args.json and a short report in args.out."""
    where = "in-process" if getattr(args, "in_process", False) else "connected"
    checks = [("--hold-s", args.hold_s, ">= 0", args.hold_s >= 0), ("--dive-depth", args.dive_depth, "> 0",
                                                                       args.dive_depth > 0)]
    if what == "step":
        checks.append(("--step-s", args.step_s, "> 0", args.step_s > 0))
    for name, value, rule, ok in checks:
        if not (ok and math.isfinite(value)):
            raise ValueError(f"{name} must be finite and {rule}, got {value:g}")
    runs = [] if requested(args) else None
    with vehicle_for(args) as r:
        if what == "step":
            data = fly_steps(r, args.steps or tuple(STEPS), args.step_s, args.hold_s, args.dive_depth, runs)
        else:
            data = fly_helix(r, args.radius, args.depth_per_rad, args.turns, args.speed, args.hold_s,
                             args.dive_depth, runs)
        data["label"] = args.label or (args.connect if where == "connected" else "in-process")
        data["experiment"] = what
        data["flown"] = where
        data["autopilot"] = r.autopilot_id()
    write_json(args.json, data)
    if runs is not None:
        write_requested(args, runs)
    rep = Report(args.out, f"{what} on {data['label']} ({where}, scored on the plant's truth)")
    rep.text(__doc__.split("\n", 1)[1].strip())
    if what == "step":
        rep.table(["step", "rise s", "overshoot %", "settling s", "steady error %"],
                  [[d, f"{data[d]['rise_time_s']:.2f}", f"{data[d]['overshoot_pct']:.1f}",
                    f"{data[d]['settling_time_s']:.2f}", f"{data[d]['steady_error_pct']:.2f}"]
                   for d in STEPS if d in data])
    else:
        rep.table(["axis", "RMS m", "std m"], [[a, f"{data['rms_m'][a]:.3f}", f"{data['std_m'][a]:.3f}"]
                                               for a in ("x", "y", "z")])
    rep.write()
    return data
