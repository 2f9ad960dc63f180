"""the paper's helix (paper eq. 16: x = 100 cos t, y = 100 sin t, z = -2 t), flown as a
NAV_LOITER_TURNS mission at a path speed the vehicle holds, and the tracking error reported.

    python examples/paper_helix.py                 # the paper's 100 m radius: 1257 s of vehicle time a turn
    python examples/paper_helix.py --scale 0.1     # the same shape at a tenth of the size

Tracking error, from the vehicle's estimated position (LOCAL_POSITION_NED) against the helix itself, with the
project's one sign, actual - reference (gcs_tools/lab/metrics.py): radial = distance from the helix's axis -
radius (positive: outside the circle), depth = depth - the helix's depth at the bearing travelled (positive:
below it); RMS and worst over the mission, and where it ended.

Record it alongside with `rov-gcs record helix.npz` and plot it with `rov-gcs plot helix.npz --out plots`.
"""
from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from pymavlink import mavutil

from gcs_tools.client import DEFAULT_URL, PAPER_DEPTH_PER_TURN_M, PAPER_RADIUS_M, GcsError, Vehicle

MISSION_STATE_COMPLETE = mavutil.mavlink.MISSION_STATE_COMPLETE


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", default=DEFAULT_URL)
    p.add_argument("--scale", type=float, default=1.0, help="shrinks radius and pitch alike")
    p.add_argument("--turns", type=float, default=1.0)
    p.add_argument("--speed", type=float, default=0.5, help="path speed [m/s]")
    p.add_argument("--depth", type=float, default=2.0, help="start depth [m]")
    args = p.parse_args()
    radius, pitch = PAPER_RADIUS_M * args.scale, PAPER_DEPTH_PER_TURN_M * args.scale
    try:
        with Vehicle(args.connect, timeout=30) as v:
            v.wait_ready(timeout=60)
            v.set_mode("GUIDED")
            v.arm()
            v.set_depth(args.depth)
            v.wait_depth(args.depth, tol=0.1, timeout=300)
            h = v.helix(radius=radius, depth_per_turn=pitch, turns=args.turns, speed=args.speed)
            print(f"helix: radius {radius:g} m, {pitch:.3f} m a turn, {h['path_length_m']:.0f} m of path, "
                  f"about {h['duration_s']:.0f} s of vehicle time")
            path = fly_and_sample(v, timeout=max(120.0, 3.0 * h["duration_s"] / max(v.speedup or 1.0, 0.1)))
            n, e, d = v.position()
            v.disarm()
    except GcsError as err:
        print(f"paper_helix: {err}", file=sys.stderr)
        return 1
    radial, depth = helix_error(path, h)
    print(f"tracking error (actual - reference, {len(path)} samples): radial RMS {rms(radial):.3f} m, worst "
          f"{np.abs(radial).max():.3f} m; depth RMS {rms(depth):.3f} m, worst {np.abs(depth).max():.3f} m")
    off_circle = math.hypot(n - h["centre_ne"][0], e - h["centre_ne"][1]) - radius
    print(f"ended {off_circle:+.3f} m off the circle, {d - h['end_depth']:+.3f} m off the final depth")
    return 0


def fly_and_sample(v: Vehicle, timeout: float) -> np.ndarray:
    """Every LOCAL_POSITION_NED (north, east, down) [m] heard until the mission completes, as (n, 3)."""
    samples, last = [], [v.latest.get("LOCAL_POSITION_NED")]

    def complete(s) -> bool:                      # re-checked on every message: collects each new position
        p = s.get("LOCAL_POSITION_NED")
        if p is not last[0]:
            samples.append((p.x, p.y, p.z))
            last[0] = p
        mc = s.get("MISSION_CURRENT")
        return mc is not None and getattr(mc, "mission_state", 0) == MISSION_STATE_COMPLETE

    v.wait_for(complete, timeout, "mission complete")
    return np.array(samples, dtype=float)


def helix_error(path: np.ndarray, h: dict) -> tuple[np.ndarray, np.ndarray]:
    """(radial, depth) error [m] of each sample against the helix of Vehicle.helix's answer h (module
    docstring); the bearing travelled is unwrapped from the start (clockwise seen from above: N -> E)."""
    dn, de = path[:, 0] - h["centre_ne"][0], path[:, 1] - h["centre_ne"][1]
    radial = np.hypot(dn, de) - h["radius"]
    travelled = np.unwrap(np.arctan2(de, dn))
    travelled = np.clip(np.abs(travelled - travelled[0]), 0.0, 2 * math.pi * h["turns"])
    depth = path[:, 2] - (h["start_depth"] + h["depth_per_turn"] * travelled / (2 * math.pi))
    return radial, depth


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


if __name__ == "__main__":
    sys.exit(main())
