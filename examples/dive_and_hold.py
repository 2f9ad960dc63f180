"""Dive and hold: dive to a depth in GUIDED, then hold it in ALT_HOLD and report how well it held.

    rov-vehicle --speedup 10 &        # sends MAVLink to udp 127.0.0.1:14550
    python examples/dive_and_hold.py --depth 5 --hold 30

ALT_HOLD holds the depth it has on entry (as ArduSub's), which is within the GUIDED tolerance (0.1 m) of
--depth, not --depth itself: the hold is judged against the depth at the switch. Printed: that entry depth,
then the hold's own figures, the deviation from it (depth - entry depth, positive = deeper): mean, standard
deviation, worst and the drift over the hold (last - first second's mean). Depth is metres down (VFR_HUD,
the estimate); the hold time is seconds of the vehicle's clock.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from gcs_tools.client import DEFAULT_URL, GcsError, Vehicle


SETTLED_M = 0.02    # depth span [m] over one vehicle second that counts as settled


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
            # The first reading inside the tolerance can come while the vehicle still descends (at --speedup 10
            # on a loaded machine it went on to 0.13 m past it): let GUIDED settle, at most 30 vehicle seconds.
            for _ in range(30):
                recent = sample_depth(v, 1.0)
                if np.ptp(recent) <= SETTLED_M and abs(recent[-1] - args.depth) <= 0.1:
                    break
            entry = -v.latest["VFR_HUD"].alt       # the depth ALT_HOLD will hold
            v.set_mode("ALT_HOLD")                 # holds the depth it has on entry
            d = sample_depth(v, args.hold)
            v.disarm()
    except GcsError as e:
        print(f"dive_and_hold: {e}", file=sys.stderr)
        return 1
    print(hold_report(entry, d, args.depth, args.hold))
    return 0


def hold_report(entry: float, d: np.ndarray, asked: float, hold_s: float) -> str:
    """One line: the entry depth and the hold's deviation from it (module docstring)."""
    dev = d - entry
    second = max(1, len(d) // max(int(round(hold_s)), 1))          # samples in one second of the hold
    drift = float(np.mean(dev[-second:]) - np.mean(dev[:second]))
    return (f"ALT_HOLD entered at {entry:.3f} m (asked {asked:g} m), held for {hold_s:g} s: deviation mean "
            f"{dev.mean():+.3f} m, std {dev.std():.3f} m, worst {np.abs(dev).max():.3f} m, drift {drift:+.3f} m "
            f"({len(d)} samples)")


if __name__ == "__main__":
    sys.exit(main())
