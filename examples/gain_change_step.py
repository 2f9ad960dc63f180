"""A gain change from a parameter file, judged by a depth step before and after it.

    rov-vehicle --speedup 10 &        # sends MAVLink to udp 127.0.0.1:14550
    python examples/gain_change_step.py --params stiff.parm --step 2

Holds depth in GUIDED, steps the depth target by --step metres with the vehicle's current gains, loads the
file (every line applied and verified), returns to the start depth, makes the same step again, and prints the
figures of both steps (rise 10-90 %,
overshoot, settling time within 5 % of the step: gcs_tools/lab/metrics.py, as every report of this project)
in seconds of the vehicle's clock. Without --params it loads a built-in file lowering the vertical position
gain PSC_POSZ_P to 0.5 (1/s): below the default the depth loop no longer runs at its 0.8 m/s speed limit
(CTL_VELZ_MAX), so the rise is visibly slower; above it the rise barely changes, the speed limit binds. The parameters the file changed are set back to their old values at the end (also on
an error), so the vehicle's store is left as it was.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from gcs_tools import paramfile
from gcs_tools.client import DEFAULT_URL, GcsError, Vehicle
from gcs_tools.lab.metrics import SETTLE_PCT, step_info

SOFT_DEPTH = "PSC_POSZ_P 0.5\n"


def vehicle_time(v: Vehicle) -> float:
    return v.latest["ATTITUDE"].time_boot_ms / 1000.0


def hold_at(v: Vehicle, depth: float, seconds: float = 5.0) -> None:
    """Go to `depth` [m] and stay there `seconds` of vehicle time, so the step starts from rest."""
    v.set_depth(depth)
    v.wait_depth(depth, tol=0.05, timeout=300)
    t_end = vehicle_time(v) + seconds
    v.wait_for(lambda s: s["ATTITUDE"].time_boot_ms / 1000.0 >= t_end, timeout=60, what="the hold")


def step_response(v: Vehicle, target: float, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], depth [m]) from VFR_HUD for `seconds` of vehicle time after setting the depth target; the
    first sample is the depth just before."""
    last = v.latest["VFR_HUD"]
    t0 = vehicle_time(v)
    ts, ds = [0.0], [-last.alt]
    v.set_depth(target)
    while ts[-1] < seconds:
        v.wait_for(lambda s: s.get("VFR_HUD") is not last, timeout=5, what="VFR_HUD")
        last = v.latest["VFR_HUD"]
        ts.append(vehicle_time(v) - t0)
        ds.append(-last.alt)
    return np.array(ts), np.array(ds)


def describe(label: str, start: float, target: float, t: np.ndarray, d: np.ndarray) -> str:
    info = step_info(t, d, start, target)
    settling = f"{info.settling_time_s:.1f} s" if info.settled else "not settled"
    return (f"{label}: step {start:g} -> {target:g} m: rise {info.rise_time_s:.1f} s, overshoot "
            f"{info.overshoot_pct:.1f} %, settling ({SETTLE_PCT:g} %) {settling}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", default=DEFAULT_URL)
    p.add_argument("--params", help=".parm or .params file with the new gains (default: PSC_POSZ_P 0.5)")
    p.add_argument("--depth", type=float, default=2.0, help="start depth [m]")
    p.add_argument("--step", type=float, default=2.0, help="depth step [m]")
    p.add_argument("--seconds", type=float, default=40.0, help="vehicle seconds to record after each step")
    args = p.parse_args()
    path = args.params
    if path is None:
        path = str(Path(tempfile.mkdtemp()) / "soft_depth.parm")
        Path(path).write_text(SOFT_DEPTH)
        print(f"no --params: loading {path} ({SOFT_DEPTH.strip()})")
    try:
        entries = paramfile.read(path)             # a missing or malformed file: one line, nothing changed
    except paramfile.ParamFileError as err:
        print(f"gain_change_step: {err}", file=sys.stderr)
        return 2
    lines, old = [], {}
    try:
        with Vehicle(args.connect, timeout=30) as v:
            v.wait_ready(timeout=60)
            try:
                v.set_mode("GUIDED")
                v.arm()
                hold_at(v, args.depth)
                target = args.depth + args.step
                lines.append(describe("before", args.depth, target, *step_response(v, target, args.seconds)))
                old = {e.name: v.param_get(e.name) for e in entries}
                print("loaded:", v.param_load(path)["changed"] or "nothing changed")
                hold_at(v, args.depth)
                lines.append(describe("after", args.depth, target, *step_response(v, target, args.seconds)))
                v.disarm()
            finally:
                for name, value in old.items():    # leave the store as it was
                    v.param_set(name, value)
    except GcsError as err:
        print(f"gain_change_step: {err}", file=sys.stderr)
        return 1
    print("\n".join(lines))
    if old:
        print("restored: " + ", ".join(f"{n} {value:g}" for n, value in old.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
