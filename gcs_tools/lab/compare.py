"""`rov-lab compare A.json B.json ...`: connected runs side by side, one report (tables and overlaid plots).

Inputs are the JSON files of `rov-lab step --connect` and `rov-lab helix --connect` (gcs_tools/lab/connected.py),
each labelled by its --label; runs of both kinds may be mixed, each kind gets its section.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gcs_tools.lab.connected import STEPS
from gcs_tools.lab.report import Report

STEP_UNITS = {"z": ("depth", "m"), "yaw": ("yaw", "deg"), "x": ("north", "m")}


def load(paths) -> list[dict]:
    runs = []
    for p in paths:
        try:
            data = json.loads(Path(p).read_text())
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"{p}: not a run's JSON ({e})") from None
        if data.get("experiment") not in ("step", "helix"):
            raise ValueError(f"{p}: not a rov-lab step/helix --connect run (no 'experiment')")
        data.setdefault("label", Path(p).stem)
        runs.append(data)
    return runs


def _f(v, digits=2) -> str:
    return "inf" if v is None or not np.isfinite(v) else f"{v:.{digits}f}"


def _steps(rep: Report, runs: list[dict]) -> None:
    import matplotlib.pyplot as plt
    rep.heading("Steps")
    rep.text("Depth +1 m in ALT_HOLD, then yaw +10 deg and north +1 m in GUIDED, each from a hold, on the truth "
             "(stepinfo: rise 10-90 %, settling to +-5 %, overshoot and steady error in % of the step).")
    flown = [d for d in STEPS if any(d in r for r in runs)]      # a run may have flown only some (--steps)
    for dof in flown:
        name, unit = STEP_UNITS[dof]
        rep.table([f"{name} step", "rise s", "overshoot %", "settling s", "steady error %"],
                  [[r["label"], _f(r[dof]["rise_time_s"]), _f(r[dof]["overshoot_pct"], 1),
                    _f(r[dof]["settling_time_s"]), _f(r[dof]["steady_error_pct"])] for r in runs if dof in r])
    fig, axes = plt.subplots(1, len(flown), figsize=(4 * len(flown), 3.4), squeeze=False)
    axes = axes[0]
    for ax, dof in zip(axes, flown):
        name, unit = STEP_UNITS[dof]
        have = [r for r in runs if dof in r]
        for r in have:
            s = r[dof]["series"]
            ax.plot(s["t"], np.asarray(s["y"]) - r[dof]["initial"], lw=1.2, label=r["label"])
        size = have[0][dof]["series"]["target"] - have[0][dof]["initial"]
        ax.axhline(size, color="k", ls="--", lw=0.8)
        ax.set_title(f"{name} step [{unit}]")
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    rep.figure(fig, "compare_steps", "True response to each step, every run overlaid (dashed: the step)")


def _helices(rep: Report, runs: list[dict]) -> None:
    import matplotlib.pyplot as plt
    rep.heading("Helix")
    s = runs[0]["settings"]
    rep.text(f"Radius {s['radius_m']:g} m, {s['depth_per_rad_m']:g} m per radian, {s['turns']:g} turns at "
             f"{s['speed_m_s']:g} m/s as {s['waypoints']} waypoints in AUTO; error = true position minus the "
             "closest point of the helix.")
    rep.table(["run", "RMS x m", "RMS y m", "RMS z m", "std x m", "std y m", "std z m", "max m", "duration s"],
              [[r["label"], *(_f(r["rms_m"][a], 3) for a in "xyz"), *(_f(r["std_m"][a], 3) for a in "xyz"),
                _f(r["max_distance_m"], 3), _f(r["duration_s"], 0)] for r in runs])
    fig = plt.figure(figsize=(11, 4.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    ref = np.asarray(runs[0]["reference"])
    ax3.plot(ref[:, 1], ref[:, 0], -ref[:, 2], "k--", lw=0.8, label="helix")
    ax2.plot(ref[:, 1], ref[:, 0], "k--", lw=0.8, label="helix")
    for r in runs:
        p = np.asarray(r["path"])
        ax3.plot(p[:, 1], p[:, 0], -p[:, 2], lw=1.0, label=r["label"])
        ax2.plot(p[:, 1], p[:, 0], lw=1.0, label=r["label"])
    ax3.set_xlabel("east [m]")
    ax3.set_ylabel("north [m]")
    ax3.set_zlabel("up [m]")
    ax2.set_xlabel("east [m]")
    ax2.set_ylabel("north [m]")
    ax2.set_aspect("equal")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    rep.figure(fig, "compare_helix", "True paths around the helix, every run overlaid (from its centre)")


def run(args) -> None:
    runs = load(args.runs)
    rep = Report(args.out, "Runs compared")
    rep.text("Runs: " + ", ".join(f"{r['label']} ({r['experiment']})" for r in runs) + ".")
    steps = [r for r in runs if r["experiment"] == "step"]
    helices = [r for r in runs if r["experiment"] == "helix"]
    if steps:
        _steps(rep, steps)
    if helices:
        _helices(rep, helices)
    rep.write()
