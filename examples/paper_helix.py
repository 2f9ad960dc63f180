"""the paper's helix (paper eq. 16: x = 100 cos t, y = 100 sin t, z = -2 t), flown as a
NAV_LOITER_TURNS mission at a path speed the vehicle holds, and the tracking error reported.

    python examples/paper_helix.py                 # the paper's 100 m radius: 1257 s of vehicle time a turn
    python examples/paper_helix.py --scale 0.1     # the same shape at a tenth of the size

Record it alongside with `rov-gcs record helix.npz` and plot it with `rov-gcs plot helix.npz --out plots`.
"""
from __future__ import annotations

import argparse
import math
import sys

from gcs_tools.client import DEFAULT_URL, PAPER_DEPTH_PER_TURN_M, PAPER_RADIUS_M, GcsError, Vehicle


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
            v.wait_mission_complete(timeout=max(120.0, 3.0 * h["duration_s"] / max(v.speedup or 1.0, 0.1)))
            n, e, d = v.position()
            v.disarm()
    except GcsError as err:
        print(f"paper_helix: {err}", file=sys.stderr)
        return 1
    off_circle = math.hypot(n - h["centre_ne"][0], e - h["centre_ne"][1]) - radius
    print(f"ended {off_circle:+.3f} m off the circle, {d - h['end_depth']:+.3f} m off the final depth")
    return 0


if __name__ == "__main__":
    sys.exit(main())
