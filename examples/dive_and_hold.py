"""Dive and hold: dive to a depth in GUIDED, then hold it in ALT_HOLD and report how well it held.

    rov-vehicle --speedup 10 &        # sends MAVLink to udp 127.0.0.1:14550
    python examples/dive_and_hold.py --depth 5 --hold 30

Depth is metres down; the hold time is seconds of the vehicle's clock.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from gcs_tools.client import DEFAULT_URL, GcsError, Vehicle


def sample_depth(v: Vehicle, seconds: float) -> np.ndarray:
    """Depth [m] from VFR_HUD (10 Hz of vehicle time: alt = -depth) for `seconds` of vehicle time."""
    v.wait_for(lambda s: "VFR_HUD" in s and "ATTITUDE" in s, what="telemetry")
    t_end = v.latest["ATTITUDE"].time_boot_ms / 1000.0 + seconds
    depths, last = [], None
    while v.latest["ATTITUDE"].time_boot_ms / 1000.0 < t_end:
        hud = v.latest["VFR_HUD"]
        if hud is not last:
            depths.append(-hud.alt)
            last = hud
        v.wait_for(lambda s: s["VFR_HUD"] is not last, timeout=5, what="VFR_HUD")
    return np.array(depths)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", default=DEFAULT_URL)
    p.add_argument("--depth", type=float, default=5.0)
    p.add_argument("--hold", type=float, default=30.0, help="vehicle seconds of ALT_HOLD")
    args = p.parse_args()
    try:
        with Vehicle(args.connect, timeout=30) as v:
            v.wait_ready(timeout=60)
            v.set_mode("GUIDED")
            v.arm()
            v.set_depth(args.depth)
            v.wait_depth(args.depth, tol=0.1, timeout=300)
            v.set_mode("ALT_HOLD")                 # holds the depth it has on entry
            d = sample_depth(v, args.hold)
            v.disarm()
    except GcsError as e:
        print(f"dive_and_hold: {e}", file=sys.stderr)
        return 1
    err = d - args.depth
    print(f"held {args.depth:g} m for {args.hold:g} s: mean error {err.mean():+.3f} m, "
          f"std {err.std():.3f} m, worst {np.abs(err).max():.3f} m ({len(d)} samples)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
