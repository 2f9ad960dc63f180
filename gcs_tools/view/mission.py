"""The planned path of a mission file, in the vehicle's NED frame, for `rov-gcs view --mission FILE`.

Reads QGroundControl's files: a QGC WPL 110 `.waypoints` (MAVProxy's too; gcs_tools.waypoints) or a `.plan`
(JSON: mission.items of SimpleItems, mission.plannedHomePosition). The NED origin is the file's home (item 0 of
a .waypoints, plannedHomePosition of a .plan) unless `home` (lat, lon [deg]) is given: it must be the vehicle's
own origin (rov-vehicle --home) for the path to lie where the vehicle flies it.

The path follows the mission as autopilot/mission/runner.py flies it: straight legs between the navigation
items' points (x = y = 0 in a global frame: the point before it), a NAV_LOITER_TURNS as a lead-in to the
circle's nearest point at the entry depth, then its param1 turns of radius |param3| (clockwise seen from above
when param3 > 0) changing depth to the item's. Geodetic to NED as ArduPilot's Location::get_distance_NED
(1e-7 degree = LATLON_TO_M metres, east scaled by the cosine of the mean latitude); depth = -altitude in the
relative frames (3, 6), home altitude - altitude in the absolute ones (0, 5), z itself in LOCAL_NED (1).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from gcs_tools.waypoints import LOCAL_NED, Waypoint, WaypointFileError, read

LATLON_TO_M = 0.011131884502145034      # m per 1e-7 degree (ArduPilot's LOCATION_SCALING_FACTOR)
RELATIVE_FRAMES = frozenset({3, 6})
NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME, NAV_SPLINE_WAYPOINT = 16, 17, 18, 19, 82
NAV_POINTS = frozenset({NAV_WAYPOINT, NAV_LOITER_UNLIM, NAV_LOITER_TURNS, NAV_LOITER_TIME, NAV_SPLINE_WAYPOINT})
POINTS_PER_TURN = 72


def read_plan(path: str | Path) -> tuple[list[Waypoint], tuple[float, float, float]]:
    """(items with item 0 = home, home (lat, lon, alt)) of a QGC .plan file; WaypointFileError when malformed."""
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        mission = data["mission"]
        home = tuple(float(v) for v in mission["plannedHomePosition"][:3])
        raw = mission["items"]
    except (OSError, UnicodeDecodeError) as e:
        raise WaypointFileError(f"{path}: cannot read: {getattr(e, 'strerror', None) or e}") from None
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as e:
        raise WaypointFileError(f"{path}: not a QGC .plan file (mission.items, mission.plannedHomePosition): "
                                f"{e}") from None
    items = [Waypoint(0, 0, NAV_WAYPOINT, x=home[0], y=home[1], z=home[2])]
    for k, item in enumerate(raw, start=1):
        if not isinstance(item, dict) or item.get("type") != "SimpleItem":
            raise WaypointFileError(f"{path}: mission item {k}: only SimpleItems are read (survey and other "
                                    f"complex items: export the mission as .waypoints from QGroundControl)")
        try:
            p = [0.0 if v is None else float(v) for v in item["params"]]       # QGC writes NaN as null
            items.append(Waypoint(k, int(item["frame"]), int(item["command"]), param1=p[0], param2=p[1],
                                  param3=p[2], param4=p[3], x=p[4], y=p[5], z=p[6]))
        except (KeyError, TypeError, ValueError, IndexError) as e:
            raise WaypointFileError(f"{path}: mission item {k}: needs command, frame and 7 params: {e}") from None
    return items, home


def read_mission(path: str | Path) -> tuple[list[Waypoint], tuple[float, float, float]]:
    """(items, home (lat, lon, alt)) of a .plan or .waypoints file (item 0 of a .waypoints is home)."""
    if str(path).lower().endswith(".plan"):
        return read_plan(path)
    items = read(path)
    return items, (items[0].x, items[0].y, items[0].z)


def ned_of(item: Waypoint, origin: tuple[float, float, float], previous: np.ndarray) -> np.ndarray:
    """An item's point in NED [m] about origin (lat, lon [deg], alt [m]); previous: the point before it."""
    if item.frame == LOCAL_NED:
        return np.array([item.x, item.y, item.z], dtype=float)
    if item.x == 0 and item.y == 0:
        north, east = previous[0], previous[1]
    else:
        lat0, lon0 = origin[0], origin[1]
        north = (item.x - lat0) * 1e7 * LATLON_TO_M
        east = (item.y - lon0) * 1e7 * LATLON_TO_M * math.cos(math.radians(0.5 * (item.x + lat0)))
    down = -item.z if item.frame in RELATIVE_FRAMES else origin[2] - item.z
    return np.array([north, east, down], dtype=float)


def _turns(entry: np.ndarray, item: Waypoint, centre: np.ndarray) -> np.ndarray:
    """The lead-in and the turns of a NAV_LOITER_TURNS entered from `entry` (runner._helix_phases)."""
    radius = abs(item.param3)
    dn, de = entry[0] - centre[0], entry[1] - centre[1]
    start = math.atan2(de, dn) if math.hypot(dn, de) > 1e-6 else 0.0
    turns = max(item.param1, 0.0)
    n = max(int(POINTS_PER_TURN * turns), 1) + 1
    s = np.linspace(0.0, 1.0, n)
    angle = start + (1.0 if item.param3 > 0 else -1.0) * 2 * math.pi * turns * s
    return np.column_stack([centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle),
                            entry[2] + (centre[2] - entry[2]) * s])


def planned_path(items: list[Waypoint], home: tuple[float, float, float],
                 origin: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(path (n, 3), waypoints (m, 3)) in NED [m]: the polyline the mission flies from home at the surface,
    and each navigation item's own point. origin (lat, lon): the vehicle's NED origin (default: home)."""
    where = (home[0], home[1], home[2]) if origin is None else (origin[0], origin[1], home[2])
    path, points = [ned_of(Waypoint(0, 3, NAV_WAYPOINT, x=home[0], y=home[1]), where, np.zeros(3))], []
    for item in items[1:]:
        if item.command not in NAV_POINTS:
            continue
        target = ned_of(item, where, path[-1])
        points.append(target)
        if item.command == NAV_LOITER_TURNS and abs(item.param3) > 0:
            path.extend(_turns(path[-1], item, target))
        else:
            path.append(target)
    return np.array(path), np.array(points).reshape(-1, 3)
