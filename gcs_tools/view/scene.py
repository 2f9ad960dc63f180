"""The 3-D world of `rov-gcs view`: earth frame NED shown upright, one entity tree per vehicle (sysid).

Frames: the root `world` is NED (x north, y east, z down) declared RIGHT_HAND_Z_DOWN, so the viewer draws
down as down: the surface on top, the sea floor below. A vehicle's pose entities (`truth`, `estimate`,
`setpoint`) carry Transform3D from body FRD to NED (translation eta[0:3], rotation from the zyx Euler angles
eta[3:6], Fossen's J1); what they hold (hull, thrusters) is drawn in body FRD.

Per vehicle N, under `world/rov<N>`:
    truth                 true pose (simulation only); truth/hull solid box, truth/thrusters arrows
    estimate              EKF pose; estimate/hull wire box; estimate_std the 1-sigma position ellipsoid (NED)
    setpoint              the pose the loops are asked to hold, a translucent ghost of the hull
    trail                 the true path of the last TRAIL_S simulated seconds
    reference             the set-point path since the view started (the mission or helix being flown)
and `world/mission` (with --mission FILE): the planned path of a mission file and its numbered waypoints.
    current               the water current at the vehicle, arrow of ARROW_S_PER_M_S metres per m/s
The vehicle is drawn from its TOML file (sim/vehicles/*.toml, read as data): hull box of the thrusters'
horizontal extent by [body] hull_height, each thruster at its position, its arrow along its direction scaled
by its command u (THRUSTER_ARROW_M at |u| = 1).
"""
from __future__ import annotations

import importlib.util
import math
import tomllib
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr

from gcs_tools.view.columns import TIMELINE, Columns

TRAIL_S = 60.0            # s of simulated time the trail keeps
TRAIL_STEP_S = 0.1        # s between trail points
SLOW_S = 0.1              # s of simulated time between redraws of the arrows, ellipsoid and paths
HULL_MARGIN_M = 0.05      # m the hull box extends past the outermost thruster
THRUSTER_ARROW_M = 0.25   # m of arrow at full command
ARROW_S_PER_M_S = 2.0     # m of current arrow per m/s of current
PLANE_HALF_M = 10.0       # m: half side of the surface and sea-floor planes drawn about the start point

TRUTH_RGB = (255, 120, 0)          # the vehicle: orange (the browser test looks for it)
ESTIMATE_RGB = (0, 200, 255)
SETPOINT_RGBA = (60, 220, 60, 90)
TRAIL_RGB = (170, 170, 255)
REFERENCE_RGB = (220, 40, 40)
MISSION_RGB = (255, 220, 0)
CURRENT_RGB = (120, 160, 255)
SURFACE_RGBA = (80, 150, 255, 40)
FLOOR_RGBA = (140, 110, 70, 120)


@dataclass(frozen=True)
class VehicleShape:
    """What the view draws of a vehicle, body FRD [m]: hull half sizes, thruster positions and unit directions."""
    name: str
    hull_half: tuple[float, float, float]
    thruster_names: tuple[str, ...]
    positions: np.ndarray      # (n, 3)
    directions: np.ndarray     # (n, 3)


def vehicle_file(name_or_path: str) -> Path:
    """A TOML path, or a vehicle name looked up in the installed sim/vehicles/ folder (read as data: no import)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        return path
    spec = importlib.util.find_spec("sim")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        candidate = Path(folder) / "vehicles" / f"{name_or_path}.toml"
        if candidate.exists():
            return candidate
    raise ValueError(f"no vehicle {name_or_path!r}: give a TOML path or a name in sim/vehicles/")


def load_shape(name_or_path: str) -> VehicleShape:
    path = vehicle_file(name_or_path)
    try:
        data = tomllib.loads(path.read_text())
        thrusters = data["thrusters"]
        positions = np.array([t["position"] for t in thrusters], dtype=float).reshape(-1, 3)
        directions = np.array([t["direction"] for t in thrusters], dtype=float).reshape(-1, 3)
        height = float(data.get("body", {}).get("hull_height", 0.254))
    except (OSError, tomllib.TOMLDecodeError, KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{path}: not a vehicle file: {e}") from None
    half_x, half_y = np.max(np.abs(positions[:, :2]), axis=0) + HULL_MARGIN_M
    names = tuple(t.get("name", f"T{i + 1}") for i, t in enumerate(thrusters))
    return VehicleShape(data.get("name", path.stem), (float(half_x), float(half_y), height / 2), names,
                        positions, directions)


def quaternion_xyzw(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of the zyx Euler angles [rad]: body FRD to NED, Rz(psi) Ry(theta) Rx(phi)."""
    cr, sr = math.cos(phi / 2), math.sin(phi / 2)
    cp, sp = math.cos(theta / 2), math.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def log_world(recording: rr.RecordingStream) -> None:
    """The static world: NED axes declared z-down (drawn upright) and the surface plane."""
    rr.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True, recording=recording)
    rr.log("world/surface", rr.Boxes3D(centers=[[0, 0, 0]], half_sizes=[[PLANE_HALF_M, PLANE_HALF_M, 0.001]],
                                       colors=[SURFACE_RGBA], fill_mode="solid"), static=True, recording=recording)


def log_mission(recording: rr.RecordingStream, path: np.ndarray, waypoints: np.ndarray, name: str) -> None:
    """A mission's planned path (NED [m], gcs_tools/view/mission.py) and its waypoints, numbered from 1."""
    rr.log("world/mission", rr.LineStrips3D([path], colors=[MISSION_RGB], labels=[name]), static=True,
           recording=recording)
    rr.log("world/mission/waypoints", rr.Points3D(waypoints, colors=[MISSION_RGB], radii=[0.08],
                                                  labels=[str(k + 1) for k in range(len(waypoints))]),
           static=True, recording=recording)


class VehicleScene:
    """Draws one vehicle's telemetry (gcs_tools.telemetry.Message) into `world/rov<sysid>`."""

    def __init__(self, sysid: int, shape: VehicleShape, columns: Columns):
        self.sysid, self.shape, self.columns = sysid, shape, columns
        self.rec = columns.recording
        self.root = f"world/rov{sysid}"
        self._trail: deque = deque()
        self._reference: list = []
        self._setpoint = [math.nan] * 6                  # x, y, z, roll, pitch, yaw of the loops
        self._last: dict[str, float] = {}
        self._floor_depth = None
        self._static()

    def _static(self) -> None:
        s, rec = self.shape, self.rec
        hull = dict(half_sizes=[s.hull_half], centers=[[0, 0, 0]])
        rr.log(f"{self.root}/truth/hull", rr.Boxes3D(**hull, colors=[TRUTH_RGB], fill_mode="solid",
                                                     labels=[f"rov{self.sysid}"]), static=True, recording=rec)
        rr.log(f"{self.root}/estimate/hull", rr.Boxes3D(**hull, colors=[ESTIMATE_RGB], fill_mode="MajorWireframe"),
               static=True, recording=rec)
        rr.log(f"{self.root}/setpoint/hull", rr.Boxes3D(**hull, colors=[SETPOINT_RGBA], fill_mode="solid"),
               static=True, recording=rec)

    def _due(self, what: str, t: float, period: float) -> bool:
        last = self._last.get(what)
        if last is None or t - last >= period or t < last:
            self._last[what] = t
            return True
        return False

    def _at(self, t: float) -> None:
        rr.set_time(TIMELINE, duration=t, recording=self.rec)

    def on_message(self, m) -> None:
        f, t = m.fields, m.time_s
        if m.topic == "truth":
            eta = f["eta"]
            self.columns.transform(f"{self.root}/truth", t, eta[:3], quaternion_xyzw(*eta[3:6]))
            if self._due("trail", t, TRAIL_STEP_S):
                self._trail.append((t, np.array(eta[:3])))
                while self._trail and self._trail[0][0] < t - TRAIL_S:
                    self._trail.popleft()
                self._at(t)
                rr.log(f"{self.root}/trail", rr.LineStrips3D([[p for _, p in self._trail]], colors=[TRAIL_RGB]),
                       recording=self.rec)
                rr.log(f"{self.root}/current", rr.Arrows3D(origins=[eta[:3]], vectors=[np.asarray(f["current_ned"]) *
                                                           ARROW_S_PER_M_S], colors=[CURRENT_RGB]), recording=self.rec)
        elif m.topic == "estimate":
            eta = f["eta"]
            self.columns.transform(f"{self.root}/estimate", t, eta[:3], quaternion_xyzw(*eta[3:6]))
            if self._due("estimate_std", t, SLOW_S):
                self._at(t)
                rr.log(f"{self.root}/estimate_std", rr.Ellipsoids3D(centers=[eta[:3]], half_sizes=[f["position_std"]],
                                                                    colors=[ESTIMATE_RGB]), recording=self.rec)
        elif m.topic == "thrusters":
            if self._due("thrusters", t, SLOW_S):
                u = np.nan_to_num(np.asarray(f["u"], dtype=float))[:len(self.shape.positions)]
                self._at(t)
                rr.log(f"{self.root}/truth/thrusters",
                       rr.Arrows3D(origins=self.shape.positions[:len(u)], colors=[TRUTH_RGB],
                                   vectors=self.shape.directions[:len(u)] * u[:, None] * THRUSTER_ARROW_M),
                       recording=self.rec)
        elif m.topic.startswith("control/") and m.topic != "control/tau":
            self._on_loop(m.topic[8:], t, f["setpoint"])
        elif m.topic == "sensors/dvl" and f["valid"] and math.isfinite(f["altitude_m"]):
            self._on_altitude(t, f["altitude_m"])

    def _on_loop(self, dof: str, t: float, setpoint: float) -> None:
        i = ("x", "y", "z", "roll", "pitch", "yaw").index(dof)
        self._setpoint[i] = setpoint
        if dof != "yaw":          # the six loops report each tick; the ghost moves once per tick, on the last
            return
        sp = np.array(self._setpoint)
        if not np.all(np.isfinite(sp[:3])):
            return
        self.columns.transform(f"{self.root}/setpoint", t, sp[:3], quaternion_xyzw(*np.nan_to_num(sp[3:])))
        if self._due("reference", t, TRAIL_STEP_S):
            if not self._reference or np.linalg.norm(self._reference[-1] - sp[:3]) > 1e-3:
                self._reference.append(sp[:3].copy())
                self._at(t)
                rr.log(f"{self.root}/reference", rr.LineStrips3D([self._reference], colors=[REFERENCE_RGB]),
                       recording=self.rec)

    def _on_altitude(self, t: float, altitude: float) -> None:
        """The sea floor at the depth the DVL sees it (vehicle depth + altitude), redrawn when it moves 0.5 m."""
        last = self._trail[-1][1] if self._trail else None
        if last is None:
            return
        depth = float(last[2] + altitude)
        if self._floor_depth is None or abs(depth - self._floor_depth) > 0.5:
            self._floor_depth = depth
            self._at(t)
            rr.log("world/floor", rr.Boxes3D(centers=[[last[0], last[1], depth]],
                                             half_sizes=[[PLANE_HALF_M, PLANE_HALF_M, 0.001]],
                                             colors=[FLOOR_RGBA], fill_mode="solid"), recording=self.rec)
