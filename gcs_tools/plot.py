"""PNG figures from a recording (gcs_tools.record), after the paper's trajectory test.

- trajectory.png: 3-D path against the reference (paper Fig. 9)
- errors.png:     per-axis position errors in time and their histograms (paper Fig. 10)
- attitude.png:   roll, pitch, yaw and depth: set-point against response
- thrusters.png:  each thruster's command u in [-1, 1]
- tracking.json:  the tracking figures (RMS, max, mean of the error per axis) the plots show

The reference is what the position loops were asked to follow (`control/x|y|z` set-points); the actual
path is the simulator's truth when the recording has it (a real vehicle has none: then the estimate).
Errors are reference minus actual, metres NED, over the samples where all three set-points are defined
and, when the recording holds AUTO (mission) samples, only those: the figures then describe the mission
(the helix), not the dive to its start (`all_modes=True` keeps everything).
Figures are built on matplotlib.figure.Figure (no pyplot state, no display needed).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from tqdm import tqdm

from gcs_tools.record import Recording

AXES = ("x", "y", "z")
AXIS_LABELS = ("north x", "east y", "down z")
AUTO = 3                     # ArduSub custom_mode of AUTO (status.mode)


def _first_index(times: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """For each of the sorted, distinct `wanted` times (all present in `times`), the index of its first sample."""
    order = np.argsort(times, kind="stable")
    return order[np.searchsorted(times[order], wanted)]


def mode_at(rec: Recording, t: np.ndarray) -> np.ndarray:
    """The vehicle's mode number at times t: the last status frame at or before each (-1 before the first)."""
    status = rec["status"]
    order = np.argsort(status["t"])
    i = np.searchsorted(status["t"][order], t, side="right") - 1
    return np.where(i >= 0, status["mode"][order][np.clip(i, 0, None)], -1)


def tracking(rec: Recording, all_modes: bool = False) -> dict:
    """Reference and actual position on the control loops' clock: {'t', 'reference' (n, 3), 'actual'
    (n, 3), 'error' (n, 3), 'source' ('truth' or 'estimate'), 'modes' ('auto' or 'all')}, samples with all
    three set-points only, and in AUTO only when there are AUTO samples (unless all_modes)."""
    loops = [rec[f"control/{a}"] for a in AXES]
    # The ticks that all three loops recorded: a recording starts and stops at any moment, between one tick's
    # control/x and control/z frames too, so the arrays are paired by time, not by position.
    t = np.intersect1d(np.intersect1d(loops[0]["t"], loops[1]["t"]), loops[2]["t"])
    at = [_first_index(loop["t"], t) for loop in loops]
    reference = np.column_stack([loop["setpoint"][i] for loop, i in zip(loops, at)])
    if "truth" in rec:
        truth = rec["truth"]
        order = np.argsort(truth["t"])
        actual = np.column_stack([np.interp(t, truth["t"][order], truth["eta"][order, i]) for i in range(3)])
        source = "truth"
    else:
        actual = np.column_stack([loop["measurement"][i] for loop, i in zip(loops, at)])
        source = "estimate"
    keep = np.all(np.isfinite(reference), axis=1)
    modes = "all"
    if not all_modes and "status" in rec:
        in_auto = mode_at(rec, t) == AUTO
        if np.any(keep & in_auto):
            keep, modes = keep & in_auto, "auto"
    return {"t": t[keep], "reference": reference[keep], "actual": actual[keep],
            "error": reference[keep] - actual[keep], "source": source, "modes": modes}


def figures_of_merit(track: dict) -> dict:
    """RMS, max |.|, mean of the position error per axis [m] and the 3-D RMS."""
    e = track["error"]
    if len(e) == 0:
        raise ValueError("the recording holds no samples with position set-points (were the loops active?)")
    out = {"source": track["source"], "modes": track["modes"], "samples": int(len(e)),
           "duration_s": float(track["t"][-1] - track["t"][0]), "rms_3d_m": float(np.sqrt(np.mean(np.sum(e**2, 1))))}
    for i, a in enumerate(AXES):
        out[f"rms_{a}_m"] = float(np.sqrt(np.mean(e[:, i] ** 2)))
        out[f"max_{a}_m"] = float(np.max(np.abs(e[:, i])))
        out[f"mean_{a}_m"] = float(np.mean(e[:, i]))
    return out


def fig_trajectory(track: dict) -> Figure:
    """3-D path against the reference, depth axis pointing down (paper Fig. 9)."""
    fig = Figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    r, p = track["reference"], track["actual"]
    ax.plot(r[:, 0], r[:, 1], r[:, 2], "--", label="reference", color="tab:red")
    ax.plot(p[:, 0], p[:, 1], p[:, 2], label=f"vehicle ({track['source']})", color="tab:blue")
    ax.set_xlabel("north x [m]")
    ax.set_ylabel("east y [m]")
    ax.set_zlabel("down z [m]")
    ax.invert_zaxis()
    ax.legend()
    ax.set_title("Trajectory against the reference")
    return fig


def fig_errors(track: dict, bins: int = 40) -> Figure:
    """Per-axis position error in time (top row) and its histogram (bottom row) (paper Fig. 10)."""
    fig = Figure(figsize=(12, 6), layout="constrained")
    axes = fig.subplots(2, 3)
    for i, label in enumerate(AXIS_LABELS):
        e = track["error"][:, i]
        axes[0, i].plot(track["t"], e, color="tab:blue")
        axes[0, i].set_title(f"{label}: RMS {math.sqrt(float(np.mean(e ** 2))):.3f} m")
        axes[0, i].set_xlabel("time [s]")
        axes[0, i].set_ylabel("error [m]")
        axes[1, i].hist(e, bins=bins, color="tab:blue")
        axes[1, i].set_xlabel("error [m]")
        axes[1, i].set_ylabel("samples")
    return fig


def fig_attitude(rec: Recording) -> Figure:
    """Roll, pitch, yaw [deg] and depth [m]: set-point against measurement."""
    fig = Figure(figsize=(10, 9), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    for ax, dof in zip(axes[:3], ("roll", "pitch", "yaw")):
        loop = rec[f"control/{dof}"]
        ax.plot(loop["t"], np.degrees(loop["setpoint"]), "--", color="tab:red", label="set-point")
        ax.plot(loop["t"], np.degrees(loop["measurement"]), color="tab:blue", label="estimate")
        ax.set_ylabel(f"{dof} [deg]")
        ax.legend(loc="upper right")
    z = rec["control/z"]
    axes[3].plot(z["t"], z["setpoint"], "--", color="tab:red", label="set-point")
    axes[3].plot(z["t"], z["measurement"], color="tab:blue", label="estimate")
    if "truth" in rec:
        axes[3].plot(rec["truth"]["t"], rec["truth"]["eta"][:, 2], color="tab:green", alpha=0.6, label="truth")
    axes[3].invert_yaxis()
    axes[3].set_ylabel("depth [m]")
    axes[3].set_xlabel("time [s]")
    axes[3].legend(loc="upper right")
    return fig


def fig_thrusters(rec: Recording) -> Figure:
    """Each thruster's normalised command u [-1, 1] against time."""
    th = rec["thrusters"]
    fig = Figure(figsize=(10, 5), layout="constrained")
    ax = fig.subplots()
    for i in range(th["u"].shape[1]):
        ax.plot(th["t"], th["u"][:, i], label=f"thruster {i + 1}", linewidth=0.8)
    ax.set_ylim(-1.05, 1.05)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("command u")
    ax.legend(loc="upper right", ncol=4, fontsize="small")
    return fig


def plot_all(rec: Recording, out_dir: str | Path, progress: bool = True, dpi: int = 100,
             all_modes: bool = False) -> dict:
    """Write the four PNGs and tracking.json into out_dir; returns {'files': [...], 'tracking': {...}}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # tqdm on stderr: rate and ETA; disable=None keeps it quiet when stderr is not a terminal (pipes, CI logs).
    with tqdm(total=6, desc="plotting", unit="step", disable=None if progress else True) as bar:
        track = tracking(rec, all_modes)
        merit = figures_of_merit(track)
        bar.set_postfix_str("tracking")
        bar.update()
        files = []
        for name, make in (("trajectory", lambda: fig_trajectory(track)), ("errors", lambda: fig_errors(track)),
                           ("attitude", lambda: fig_attitude(rec)), ("thrusters", lambda: fig_thrusters(rec))):
            path = out / f"{name}.png"
            make().savefig(path, dpi=dpi)
            files.append(str(path))
            bar.set_postfix_str(name)
            bar.update()
        (out / "tracking.json").write_text(json.dumps(merit, indent=2) + "\n")
        files.append(str(out / "tracking.json"))
        bar.set_postfix_str("tracking.json")
        bar.update()
    return {"files": files, "tracking": merit}
