"""PNG figures from a recording (gcs_tools.record), after the paper's trajectory test.

- trajectory.png: 3-D path against the reference (paper Fig. 9)
- errors.png:     per-axis position errors in time and their histograms (paper Fig. 10)
- attitude.png:   roll, pitch, yaw and depth: set-point against response, over the whole recording (angles
                  unwrapped: a turn through +-180 deg is drawn continuous, gcs_tools/angles.py)
- thrusters.png:  each thruster's command u in [-1, 1]
- tracking.json:  the tracking figures (RMS, std, max, mean of the error per axis) the plots show

The reference is what the position loops were asked to follow (`control/x|y|z` set-points); the actual
path is the simulator's truth when the recording has it (a real vehicle has none: then the estimate).
Errors are the project's one sign, actual - reference (gcs_tools/lab/metrics.py), metres NED, over the
tracking segment: the samples where all three set-points are defined, the vehicle is armed and in AUTO
(the mission, e.g. the helix, not the dive to its start); without AUTO samples, armed in GUIDED; without
those, armed in any mode (`all_modes=True` keeps every sample). A failsafe that disarms or changes the mode
ends the segment there. Every time axis marks the mode changes, arming and disarming, failsafes and the
warnings of the events topic (`timeline`), and shades the tracking segment.
Figures are built on matplotlib.figure.Figure (no pyplot state, no display needed).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from tqdm import tqdm

from gcs_tools.angles import unwrap, unwrap_beside
from gcs_tools.lab.metrics import ERROR_SIGN, tracking_error, tracking_stats
from gcs_tools.record import Recording

AXES = ("x", "y", "z")
AXIS_LABELS = ("north x", "east y", "down z")
AUTO, GUIDED = 3, 4          # ArduSub custom_mode numbers (status.mode)
MODE_NAMES = {0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 7: "CIRCLE", 9: "SURFACE",
              16: "POSHOLD", 19: "MANUAL", 20: "MOTOR_DETECT", 21: "SURFTRAK"}     # ArduSub's mode numbers
FAILSAFE_BITS = ("GCS lost", "EKF", "depth sensor", "leak", "battery")             # status.failsafe, bit 0 up
WARNING = 4                  # MAV_SEVERITY_WARNING: events at or above it (numerically at or below) are marked
# Segment choices, first that has samples wins: (mode numbers or None for any, name in tracking.json).
SEGMENTS = (((AUTO,), "auto"), ((GUIDED,), "guided"), (None, "armed"))


def _first_index(times: np.ndarray, wanted: np.ndarray) -> np.ndarray:
    """For each of the sorted, distinct `wanted` times (all present in `times`), the index of its first sample."""
    order = np.argsort(times, kind="stable")
    return order[np.searchsorted(times[order], wanted)]


def status_at(rec: Recording, field: str, t: np.ndarray) -> np.ndarray:
    """status.<field> (mode, armed, failsafe) at times t: the last status frame at or before each (-1 before
    the first)."""
    status = rec["status"]
    order = np.argsort(status["t"])
    i = np.searchsorted(status["t"][order], t, side="right") - 1
    return np.where(i >= 0, status[field][order][np.clip(i, 0, None)], -1)


def mode_at(rec: Recording, t: np.ndarray) -> np.ndarray:
    """The vehicle's mode number at times t (-1 before the first status frame)."""
    return status_at(rec, "mode", t)


def mode_name(number) -> str:
    return MODE_NAMES.get(int(number), f"mode {int(number)}")


def mode_marks(t: np.ndarray, mode: np.ndarray, armed: np.ndarray) -> list[dict]:
    """The marks of a status series in time order (t [s], mode numbers, armed flags): each mode change, arming and
    disarming, as timeline() gives them."""
    marks = []
    for i in range(1, len(t)):
        if mode[i] != mode[i - 1]:
            marks.append({"t": float(t[i]), "kind": "mode", "text": mode_name(mode[i])})
        if armed[i] != armed[i - 1]:
            marks.append({"t": float(t[i]), "kind": "arm" if armed[i] else "disarm",
                          "text": "armed" if armed[i] else "disarmed"})
    return marks


def timeline(rec: Recording) -> list[dict]:
    """What happened when, from the status and events topics, in time order: [{'t' [s], 'kind' ('mode',
    'arm', 'disarm', 'failsafe', 'event'), 'text'}]: every mode change, arming, disarming, failsafe bit that
    rises, and every event of severity warning or worse (MAV_SEVERITY <= 4)."""
    marks = []
    if "status" in rec:
        st = rec["status"]
        order = np.argsort(st["t"], kind="stable")
        t, mode, armed = st["t"][order], st["mode"][order].astype(int), st["armed"][order] > 0.5
        fs = st["failsafe"][order].astype(int) if "failsafe" in st else np.zeros(len(t), int)
        marks += mode_marks(t, mode, armed)
        for i in range(1, len(t)):
            for bit, name in enumerate(FAILSAFE_BITS):
                if fs[i] >> bit & 1 and not fs[i - 1] >> bit & 1:
                    marks.append({"t": float(t[i]), "kind": "failsafe", "text": f"failsafe: {name}"})
    if "events" in rec:
        ev = rec["events"]
        for t, sev, text in zip(ev["t"], ev["severity"], ev["text"]):
            if sev <= WARNING:
                marks.append({"t": float(t), "kind": "event", "text": str(text)})
    return sorted(marks, key=lambda m: m["t"])


def segment(t: np.ndarray, keep: np.ndarray, armed: np.ndarray | None = None,
            mode: np.ndarray | None = None) -> tuple[np.ndarray, str, str]:
    """The tracking segment (module docstring) of samples at times t [s]: of those `keep` marks usable, the ones
    armed in AUTO, else in GUIDED, else armed (SEGMENTS); every kept one without armed and mode (each sample's
    armed flag and mode number, -1 unknown), or when no sample is armed. Returns (the samples, its name in
    tracking.json, its words with its time span). One rule for a recording's plot and a tlog's (gcs_tools.tlog)."""
    modes, words = "all", "every sample with position set-points"
    if armed is not None:
        for numbers, name in SEGMENTS:
            inside = keep & armed & (np.isin(mode, numbers) if numbers else True)
            if np.any(inside):
                keep, modes = inside, name
                words = f"{'/'.join(mode_name(n) for n in numbers)} and armed" if numbers else "armed"
                break
    if np.any(keep):
        words += f", {t[keep][0]:.1f}-{t[keep][-1]:.1f} s"
    return keep, modes, words


def tracking(rec: Recording, all_modes: bool = False) -> dict:
    """Reference and actual position on the control loops' clock over the tracking segment (module
    docstring): {'t', 'reference' (n, 3), 'actual' (n, 3), 'error' (n, 3) = actual - reference, 'source'
    ('truth' or 'estimate'), 'modes' ('auto', 'guided', 'armed' or 'all'), 'segment' (its words)}."""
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
    if not all_modes and "status" in rec:
        keep, modes, words = segment(t, keep, status_at(rec, "armed", t) > 0.5, mode_at(rec, t))
    else:
        keep, modes, words = segment(t, keep)
    return {"t": t[keep], "reference": reference[keep], "actual": actual[keep],
            "error": tracking_error(actual[keep], reference[keep]), "source": source, "modes": modes,
            "segment": words}


def figures_of_merit(track: dict) -> dict:
    """RMS, std, max |.|, mean of the position error (actual - reference) per axis [m] and the 3-D RMS."""
    e = track["error"]
    if len(e) == 0:
        raise ValueError("the recording holds no samples with position set-points (were the loops active?)")
    stats = tracking_stats(e, AXES)
    out = {"source": track["source"], "modes": track["modes"], "segment": track["segment"],
           "error_sign": ERROR_SIGN, "samples": int(len(e)), "duration_s": float(track["t"][-1] - track["t"][0]),
           "rms_3d_m": stats["rms_3d_m"]}
    for a in AXES:
        out[f"rms_{a}_m"] = stats["rms_m"][a]
        out[f"std_{a}_m"] = stats["std_m"][a]
        out[f"max_{a}_m"] = stats["max_abs_m"][a]
        out[f"mean_{a}_m"] = stats["mean_m"][a]
    return out


MARK_STYLE = {"mode": ("tab:purple", "--"), "arm": ("tab:green", "-"), "disarm": ("tab:red", "-"),
              "failsafe": ("tab:red", ":"), "event": ("tab:orange", ":")}


KIND_WORDS = {"mode": "mode change", "arm": "armed", "disarm": "disarmed", "failsafe": "failsafe",
              "event": "warning event"}


def mark_timeline(axes, marks: list[dict], segment: tuple[float, float] | None, texts: bool = True) -> None:
    """Vertical lines at each mark on every axis (time on x), the tracking segment shaded, and the marks'
    texts above the first axis (texts=False: each kind named once in the axes' legend instead)."""
    axes = list(axes)
    for ax in axes:
        if segment is not None:
            ax.axvspan(*segment, color="tab:blue", alpha=0.06, lw=0)
        named = set()
        for m in marks:
            colour, style = MARK_STYLE[m["kind"]]
            label = None if texts or m["kind"] in named else KIND_WORDS[m["kind"]]
            named.add(m["kind"])
            ax.axvline(m["t"], color=colour, ls=style, lw=1.0, label=label)
    if not texts or not axes:
        return
    label_axis = axes[0]
    trans = label_axis.get_xaxis_transform()
    for k, m in enumerate(marks):
        label_axis.text(m["t"], 1.02 + 0.11 * (k % 3), m["text"][:28], transform=trans, fontsize=7, rotation=0,
                        color=MARK_STYLE[m["kind"]][0], ha="left", va="bottom", clip_on=False)


def _segment_span(track: dict) -> tuple[float, float] | None:
    return (float(track["t"][0]), float(track["t"][-1])) if len(track["t"]) else None


def fig_trajectory(track: dict) -> Figure:
    """3-D path against the reference over the tracking segment, depth axis pointing down (paper Fig. 9)."""
    fig = Figure(figsize=(7, 6), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    r, p = track["reference"], track["actual"]
    ax.plot(r[:, 0], r[:, 1], r[:, 2], "--", label="reference (position set-points)", color="tab:red")
    ax.plot(p[:, 0], p[:, 1], p[:, 2], label=f"vehicle ({SOURCE_WORDS[track['source']]})", color="tab:blue")
    ax.set_xlabel("north x [m]")
    ax.set_ylabel("east y [m]")
    ax.set_zlabel("down z [m]")
    ax.invert_zaxis()
    ax.legend(loc="upper left", fontsize="small")
    fig.suptitle(f"Trajectory against the reference ({track['segment']})")
    return fig


SOURCE_WORDS = {"truth": "true position, simulator", "estimate": "EKF estimate"}


def fig_errors(track: dict, marks: list[dict] = (), bins: int = 40) -> Figure:
    """Per-axis tracking error (actual - reference) in time (top row, with the timeline's marks) and its
    histogram (bottom row) over the tracking segment (paper Fig. 10); the +-RMS band shaded."""
    fig = Figure(figsize=(12, 6.5), layout="constrained")
    axes = fig.subplots(2, 3)
    span = _segment_span(track)
    inside = [m for m in marks if span and span[0] <= m["t"] <= span[1] + 1.0]
    for i, label in enumerate(AXIS_LABELS):
        e = track["error"][:, i]
        rms = math.sqrt(float(np.mean(e ** 2)))
        top, bottom = axes[0, i], axes[1, i]
        top.axhspan(-rms, rms, color="tab:green", alpha=0.15, lw=0, label=f"±RMS ({rms:.3f} m)")
        top.axhline(0.0, color="k", lw=0.6)
        top.plot(track["t"], e, color="tab:blue", lw=0.8, label="error")
        mark_timeline([top], inside, None, texts=False)
        top.set_title(f"{label}: RMS {rms:.3f} m")
        top.set_xlabel("time [s, vehicle clock]")
        top.set_ylabel(f"{label[-1]} error [m]")
        if i == 0:
            top.legend(loc="best", fontsize="x-small")
        top.grid(alpha=0.3)
        bottom.hist(e, bins=bins, color="tab:blue")
        bottom.axvline(0.0, color="k", lw=0.6)
        bottom.set_xlabel(f"{label[-1]} error, {ERROR_SIGN} [m]")
        bottom.set_ylabel("samples")
        bottom.grid(alpha=0.3)
    fig.suptitle(f"Tracking error, {ERROR_SIGN} ({SOURCE_WORDS[track['source']]}; {track['segment']})")
    return fig


def fig_attitude(rec: Recording, marks: list[dict] = (), segment: tuple[float, float] | None = None) -> Figure:
    """Roll, pitch, yaw [deg] and depth [m]: set-point against measurement over the whole recording, with the
    timeline's marks (mode changes, arming, failsafes, warnings) and the tracking segment shaded. Angles are
    unwrapped (continuous through +-180 deg) and each set-point drawn on the turn nearest the estimate, so the
    gap between the curves is the wrapped error."""
    fig = Figure(figsize=(10, 9.5), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    for ax, dof in zip(axes[:3], ("roll", "pitch", "yaw")):
        loop = rec[f"control/{dof}"]
        order = np.argsort(loop["t"], kind="stable")          # unwrapping needs time order
        t, measured = loop["t"][order], unwrap(loop["measurement"][order])
        ax.plot(t, np.degrees(unwrap_beside(loop["setpoint"][order], measured)), "--", color="tab:red",
                label="set-point")
        ax.plot(t, np.degrees(measured), color="tab:blue", label="EKF estimate")
        ax.set_ylabel(f"{dof} [deg, unwrapped]")
        ax.legend(loc="upper right", fontsize="small")
        ax.grid(alpha=0.3)
    z = rec["control/z"]
    axes[3].plot(z["t"], z["setpoint"], "--", color="tab:red", label="set-point")
    axes[3].plot(z["t"], z["measurement"], color="tab:blue", label="EKF estimate")
    if "truth" in rec:
        axes[3].plot(rec["truth"]["t"], rec["truth"]["eta"][:, 2], color="tab:green", alpha=0.6,
                     label="true depth (simulator)")
    axes[3].invert_yaxis()
    axes[3].set_ylabel("depth [m]")
    axes[3].set_xlabel("time [s, vehicle clock]")
    axes[3].legend(loc="upper right", fontsize="small")
    axes[3].grid(alpha=0.3)
    mark_timeline(axes, marks, segment)
    fig.suptitle("Attitude and depth: set-point and response (shaded: the tracking segment)")
    return fig


def fig_thrusters(rec: Recording, marks: list[dict] = ()) -> Figure:
    """Each thruster's normalised command u [-1, 1] against time, with the timeline's marks."""
    th = rec["thrusters"]
    fig = Figure(figsize=(10, 5), layout="constrained")
    ax = fig.subplots()
    for i in range(th["u"].shape[1]):
        ax.plot(th["t"], th["u"][:, i], label=f"thruster {i + 1}", linewidth=0.8)
    ax.set_ylim(-1.05, 1.05)
    ax.set_xlabel("time [s, vehicle clock]")
    ax.set_ylabel("command u [-1, 1] (PWM 1100-1900 us)")
    ax.legend(loc="lower right", ncol=4, fontsize="small")
    ax.grid(alpha=0.3)
    mark_timeline([ax], marks, None)
    fig.suptitle("Thruster commands")
    return fig


def plot_all(rec: Recording, out_dir: str | Path, progress: bool = True, dpi: int = 100,
             all_modes: bool = False) -> dict:
    """Write the four PNGs and tracking.json into out_dir; returns {'files': [...], 'tracking': {...}}.

    A recording without position set-points (no loop ran: a dive in MANUAL) still gets the attitude and thrusters
    figures; 'tracking' is then None and 'no_tracking' says why."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    # tqdm on stderr: rate and ETA; disable=None keeps it quiet when stderr is not a terminal (pipes, CI logs).
    with tqdm(total=6, desc="plotting", unit="step", disable=None if progress else True) as bar:
        marks = timeline(rec)
        try:
            track = tracking(rec, all_modes)
            merit, why = figures_of_merit(track), None
        except (ValueError, KeyError) as e:        # (KeyError: no control topic recorded at all)
            track, merit, why = None, None, str(e).strip("'\"")
        else:
            merit["timeline"] = [dict(m, t=round(m["t"], 3)) for m in marks]
        bar.set_postfix_str("tracking")
        bar.update()
        files = []
        tracked = () if track is None else (("trajectory", lambda: fig_trajectory(track)),
                                             ("errors", lambda: fig_errors(track, marks)))
        for name, make in (*tracked,
                           ("attitude", lambda: fig_attitude(rec, marks, None if track is None else _segment_span(track))),
                           ("thrusters", lambda: fig_thrusters(rec, marks))):
            path = out / f"{name}.png"
            make().savefig(path, dpi=dpi)
            files.append(str(path))
            bar.set_postfix_str(name)
            bar.update()
        if merit is not None:
            (out / "tracking.json").write_text(json.dumps(merit, indent=2) + "\n")
            files.append(str(out / "tracking.json"))
        bar.set_postfix_str("tracking.json")
        bar.update()
    result = {"files": files, "tracking": merit}
    if why is not None:
        result["no_tracking"] = why
    return result
