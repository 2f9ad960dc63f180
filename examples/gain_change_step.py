"""A gain change from a parameter file followed by a depth step response.

    python examples/gain_change_step.py --params stiff.parm --step 2

Loads the file (every line applied and verified), holds depth in GUIDED, steps the depth target by
--step metres and prints the step response figures (rise time 10-90 %, overshoot, 2 % settling time) in
seconds of the vehicle's clock. Without --params it writes and loads a file raising the vertical
position gain (PSC_POSZ_P) to show the effect; run once with and once without to compare.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

from gcs_tools.client import DEFAULT_URL, GcsError, Vehicle
from gcs_tools.lab.metrics import step_info


def step_response(v: Vehicle, target: float, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """(t [s], depth [m]) from VFR_HUD for `seconds` of vehicle time after setting the depth target."""
    v.set_depth(target)
    t0 = v.latest["ATTITUDE"].time_boot_ms / 1000.0
    ts, ds, last = [], [], v.latest.get("VFR_HUD")
    while not ts or ts[-1] < seconds:
        v.wait_for(lambda s: s.get("VFR_HUD") is not last, timeout=5, what="VFR_HUD")
        last = v.latest["VFR_HUD"]
        ts.append(v.latest["ATTITUDE"].time_boot_ms / 1000.0 - t0)
        ds.append(-last.alt)
    return np.array(ts), np.array(ds)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", default=DEFAULT_URL)
    p.add_argument("--params", help=".parm or .params file with the new gains")
    p.add_argument("--depth", type=float, default=2.0)
    p.add_argument("--step", type=float, default=2.0)
    p.add_argument("--seconds", type=float, default=40.0, help="vehicle seconds to record after the step")
    args = p.parse_args()
    path = args.params
    if path is None:
        path = str(Path(tempfile.mkdtemp()) / "stiff_depth.parm")
        Path(path).write_text("PSC_POSZ_P 2.5\n")
        print(f"no --params: loading {path} (PSC_POSZ_P 2.5)")
    try:
        with Vehicle(args.connect, timeout=30) as v:
            v.wait_ready(timeout=60)
            print("loaded:", v.param_load(path)["changed"] or "nothing changed")
            v.set_mode("GUIDED")
            v.arm()
            v.set_depth(args.depth)
            v.wait_depth(args.depth, tol=0.05, timeout=300)
            t, d = step_response(v, args.depth + args.step, args.seconds)
            v.disarm()
    except GcsError as err:
        print(f"gain_change_step: {err}", file=sys.stderr)
        return 1
    fig = step_info(t, d, args.depth, args.depth + args.step, settle_pct=2.0)
    print(f"step {args.depth:g} -> {args.depth + args.step:g} m: rise {fig.rise_time_s:.1f} s, "
          f"overshoot {fig.overshoot_pct:.1f} %, settling {fig.settling_time_s:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
