"""Waypoint survey: a lawn-mower pattern of NAV_WAYPOINTs at a fixed depth, saved as a QGC WPL 110 file,
uploaded, flown in AUTO, and the mission read back.

    python examples/waypoint_survey.py --width 10 --length 20 --spacing 5 --depth 4 --out survey.waypoints

Coordinates are metres NED from home (LOCAL_NED items); the file opens in QGroundControl and MAVProxy.
"""
from __future__ import annotations

import argparse
import sys

from pymavlink import mavutil

from gcs_tools import waypoints
from gcs_tools.client import DEFAULT_URL, GcsError, Vehicle
from gcs_tools.waypoints import Waypoint

M = mavutil.mavlink


def lawn_mower(width: float, length: float, spacing: float, depth: float) -> list[tuple[float, float, float]]:
    """Legs north along `length`, stepping east by `spacing` across `width` [m]."""
    points, east, north_end = [], 0.0, True
    while east <= width + 1e-9:
        points += [(0.0, east, depth), (length, east, depth)] if north_end else [(length, east, depth), (0.0, east, depth)]
        north_end, east = not north_end, east + spacing
    return points


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", default=DEFAULT_URL)
    p.add_argument("--width", type=float, default=10.0)
    p.add_argument("--length", type=float, default=20.0)
    p.add_argument("--spacing", type=float, default=5.0)
    p.add_argument("--depth", type=float, default=4.0)
    p.add_argument("--out", default="survey.waypoints")
    args = p.parse_args()
    try:
        with Vehicle(args.connect, timeout=30) as v:
            v.wait_ready(timeout=60)
            legs = [Waypoint(0, M.MAV_FRAME_LOCAL_NED, M.MAV_CMD_NAV_WAYPOINT, x=n, y=e, z=d)
                    for n, e, d in lawn_mower(args.width, args.length, args.spacing, args.depth)]
            plan = waypoints.renumbered([v.home_item(), *legs])
            waypoints.write(args.out, plan)
            v.mission_upload(waypoints.read(args.out))
            v.set_mode("GUIDED")
            v.arm()
            v.mission_start()
            v.wait_mission_complete(timeout=3600)
            n, e, d = v.position()
            back = v.mission_download()
            v.disarm()
    except GcsError as err:
        print(f"waypoint_survey: {err}", file=sys.stderr)
        return 1
    last = legs[-1]
    print(f"{len(legs)} waypoints flown ({args.out}); ended at {n:.2f} {e:.2f} {d:.2f} m, "
          f"last waypoint {last.x:g} {last.y:g} {last.z:g}; {len(back)} items read back")
    return 0


if __name__ == "__main__":
    sys.exit(main())
