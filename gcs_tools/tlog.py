"""A MAVLink telemetry log (.tlog, pymavlink's: 8-byte big-endian arrival time [us] before each frame) read
back as arrays, and its figures: what a ground station recorded, for `rov-gcs plot FILE.tlog`.

A tlog holds what the vehicle sent over MAVLink, not the simulator's truth: ATTITUDE (roll, pitch, yaw
[rad]), LOCAL_POSITION_NED (the EKF position [m NED]), POSITION_TARGET_LOCAL_NED (the position set-point
[m NED]), HEARTBEAT (mode, armed) and STATUSTEXT (events). Times are the vehicle's clock (time_boot_ms) [s],
so a run at --speedup 10 plots in vehicle seconds. Tracking figures are the project's one error, estimate minus
set-point (actual - reference, gcs_tools/lab/metrics.py), over the segment a recording's plot uses (plot.tracking:
armed in AUTO, else armed in GUIDED, else armed; every sample with --all-modes).
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gcs_tools.angles import unwrap
from gcs_tools.lab.metrics import ERROR_SIGN, tracking_error
from gcs_tools.plot import WARNING, mode_marks, mode_name, segment

os.environ.setdefault("MAVLINK20", "1")      # before pymavlink loads its dialect (as gcs_tools.client)
from pymavlink import mavutil  # noqa: E402

ARMED_FLAG = 128                # MAV_MODE_FLAG_SAFETY_ARMED


class TlogError(ValueError):
    """A file that is not a tlog this module can read, or one without the vehicle's messages."""


def read(path: str | Path, sysid: int | None = None) -> dict[str, np.ndarray]:
    """The vehicle's telemetry of a tlog as arrays: 'attitude' (n, 4: t, roll, pitch, yaw), 'position'
    (n, 4: t, x, y, z), 'target' (n, 4: t, x, y, z), 'mode' (n, 3: t, custom_mode, armed), 'events'
    [(t, text, severity)], 'sysid'. sysid: the vehicle's (None: the first autopilot heard)."""
    path = Path(path)
    if not path.is_file():
        raise TlogError(f"{path}: cannot read: no such file")
    try:
        log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    except Exception as e:          # pymavlink raises many kinds for an unreadable file
        raise TlogError(f"{path}: not a readable tlog: {e}") from None
    rows: dict[str, list] = {"attitude": [], "position": [], "target": [], "mode": []}
    events: list[tuple[float, str, int]] = []
    last_t = math.nan
    try:
        while (msg := log.recv_match(type=["HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED",
                                           "POSITION_TARGET_LOCAL_NED", "STATUSTEXT"])) is not None:
            kind = msg.get_type()
            if sysid is None and kind == "HEARTBEAT" and msg.autopilot != mavutil.mavlink.MAV_AUTOPILOT_INVALID \
                    and msg.type != mavutil.mavlink.MAV_TYPE_GCS:
                sysid = msg.get_srcSystem()
            if sysid is None or msg.get_srcSystem() != sysid or msg.get_srcComponent() != 1:
                continue
            t = msg.time_boot_ms / 1000.0 if hasattr(msg, "time_boot_ms") else last_t
            if kind != "HEARTBEAT" and kind != "STATUSTEXT":
                last_t = t
            if kind == "ATTITUDE":
                rows["attitude"].append((t, msg.roll, msg.pitch, msg.yaw))
            elif kind == "LOCAL_POSITION_NED":
                rows["position"].append((t, msg.x, msg.y, msg.z))
            elif kind == "POSITION_TARGET_LOCAL_NED":
                rows["target"].append((t, msg.x, msg.y, msg.z))
            elif kind == "HEARTBEAT" and math.isfinite(t):
                rows["mode"].append((t, msg.custom_mode, 1.0 if msg.base_mode & ARMED_FLAG else 0.0))
            elif kind == "STATUSTEXT" and math.isfinite(t):
                events.append((t, msg.text, int(msg.severity)))
    finally:
        log.close()
    if sysid is None or not rows["attitude"]:
        raise TlogError(f"{path}: no vehicle telemetry (ATTITUDE from an autopilot) in the log")
    out = {k: np.array(v, dtype=float).reshape(-1, 3 if k == "mode" else 4) for k, v in rows.items()}
    out["events"] = events
    out["sysid"] = sysid
    return out


def timeline(log: dict) -> list[dict]:
    """What happened when, as plot.timeline gives it for a recording: [{'t' [s], 'kind' ('mode', 'arm', 'disarm',
    'event'), 'text'}], every mode change, arming and disarming the HEARTBEATs show, and every STATUSTEXT of severity
    warning or worse, in time order."""
    m = log["mode"]
    marks = mode_marks(m[:, 0], m[:, 1].astype(int), m[:, 2] > 0.5)
    marks += [{"t": float(t), "kind": "event", "text": text} for t, text, severity in log["events"] if severity <= WARNING]
    return sorted(marks, key=lambda mark: mark["t"])


def tracking(log: dict, all_modes: bool = False) -> dict:
    """Estimate minus set-point (actual - reference) [m NED] at each POSITION_TARGET_LOCAL_NED sample (the
    estimate interpolated to its time), over the tracking segment of a recording's plot (plot.segment: armed in
    AUTO, else armed in GUIDED, else armed; `all_modes` keeps every sample): {'t', 'error' (n, 3), 'modes',
    'segment' (its words)}."""
    target, pos = log["target"], log["position"]
    if len(target) == 0 or len(pos) < 2:
        raise TlogError("the log holds no position set-points (POSITION_TARGET_LOCAL_NED): nothing to track")
    t = target[:, 0]
    inside = (t >= pos[0, 0]) & (t <= pos[-1, 0]) & np.all(np.isfinite(target[:, 1:]), axis=1)
    estimate = np.column_stack([np.interp(t, pos[:, 0], pos[:, i]) for i in (1, 2, 3)])
    if not all_modes and len(log["mode"]):
        m = log["mode"]
        i = np.searchsorted(m[:, 0], t, side="right") - 1
        known = i >= 0
        mode = np.where(known, m[np.clip(i, 0, None), 1], -1)
        armed = known & (m[np.clip(i, 0, None), 2] > 0.5)
        inside, modes, words = segment(t, inside, armed, mode)
    else:
        inside, modes, words = segment(t, inside)
    return {"t": t[inside], "error": tracking_error(estimate[inside], target[inside, 1:]), "modes": modes,
            "segment": words}


def figures_of_merit(track: dict) -> dict:
    e = track["error"]
    if len(e) == 0:
        raise TlogError("the log's set-points do not overlap its positions: nothing to track")
    out = {"source": "tlog estimate", "modes": track["modes"], "segment": track["segment"], "error_sign": ERROR_SIGN,
           "samples": int(len(e)),
           "duration_s": float(track["t"][-1] - track["t"][0]), "rms_3d_m": float(np.sqrt(np.mean(np.sum(e**2, 1))))}
    for i, a in enumerate("xyz"):
        out[f"rms_{a}_m"] = float(np.sqrt(np.mean(e[:, i] ** 2)))
        out[f"max_{a}_m"] = float(np.max(np.abs(e[:, i])))
    return out


def _mode_changes(ax, log: dict) -> None:
    """Mode changes and arming as labelled vertical lines on a time axis."""
    m = log["mode"]
    if not len(m):
        return
    change = np.flatnonzero(np.diff(m[:, 1]) != 0) + 1
    for k in change:
        ax.axvline(m[k, 0], color="grey", linewidth=0.6, linestyle=":")
        ax.annotate(mode_name(m[k, 1]), (m[k, 0], 1.0), xycoords=("data", "axes fraction"),
                    fontsize="x-small", rotation=90, va="top", ha="right", color="grey")
    for k in np.flatnonzero(np.diff(m[:, 2]) != 0) + 1:
        ax.axvline(m[k, 0], color="tab:red" if m[k, 2] == 0 else "tab:green", linewidth=0.8)


def fig_attitude(log: dict) -> Figure:
    """Roll, pitch, yaw [deg] against the vehicle's clock, with mode changes and arming marked; unwrapped, so a
    turn through +-180 deg is drawn continuous (gcs_tools/angles.py)."""
    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    a = log["attitude"]
    for ax, i, name in zip(axes, (1, 2, 3), ("roll", "pitch", "yaw")):
        ax.plot(a[:, 0], np.degrees(unwrap(a[:, i])), color="tab:blue", label="estimate (ATTITUDE)")
        ax.set_ylabel(f"{name} [deg, unwrapped]")
        _mode_changes(ax, log)
    axes[0].legend(loc="upper right")
    axes[0].set_title(f"Attitude of vehicle {log['sysid']} (from the tlog; green line armed, red disarmed)")
    axes[-1].set_xlabel("vehicle time [s]")
    return fig


def fig_position(log: dict) -> Figure:
    """North, east and depth [m] against time: the estimate and the set-point, mode changes marked."""
    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    p, s = log["position"], log["target"]
    for ax, i, name in zip(axes, (1, 2, 3), ("north x [m]", "east y [m]", "depth z [m]")):
        if len(s):
            ax.plot(s[:, 0], s[:, i], "--", color="tab:red", label="set-point (POSITION_TARGET_LOCAL_NED)")
        ax.plot(p[:, 0], p[:, i], color="tab:blue", label="estimate (LOCAL_POSITION_NED)")
        ax.set_ylabel(name)
        _mode_changes(ax, log)
    axes[2].invert_yaxis()
    axes[0].legend(loc="best", fontsize="small")
    axes[0].set_title(f"Position of vehicle {log['sysid']} (from the tlog; green line armed, red disarmed)")
    axes[-1].set_xlabel("vehicle time [s]")
    return fig


def fig_track(log: dict) -> Figure:
    """The path seen from above (east right, north up), against the set-points."""
    fig = Figure(figsize=(7, 6), layout="constrained")
    ax = fig.subplots()
    p, s = log["position"], log["target"]
    if len(s):
        ax.plot(s[:, 2], s[:, 1], "--", color="tab:red", label="set-point")
    ax.plot(p[:, 2], p[:, 1], color="tab:blue", label="estimate")
    ax.set_xlabel("east y [m]")
    ax.set_ylabel("north x [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper right")
    ax.set_title("Path seen from above")
    return fig


def plot_all(path: str | Path, out_dir: str | Path, sysid: int | None = None, dpi: int = 100,
             all_modes: bool = False) -> dict:
    """attitude.png, position.png, track.png and (with set-points) tracking.json from a tlog."""
    log = read(path, sysid)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    for name, make in (("attitude", fig_attitude), ("position", fig_position), ("track", fig_track)):
        make(log).savefig(out / f"{name}.png", dpi=dpi)
        files.append(str(out / f"{name}.png"))
    result = {"files": files, "sysid": log["sysid"], "events": len(log["events"])}
    try:
        merit = figures_of_merit(tracking(log, all_modes))
    except TlogError as e:               # no set-points to track (a dive in MANUAL): the figures above stand
        result["tracking"], result["no_tracking"] = None, str(e)
        return result
    merit["timeline"] = [dict(mark, t=round(mark["t"], 3)) for mark in timeline(log)]
    (out / "tracking.json").write_text(json.dumps(merit, indent=2) + "\n")
    files.append(str(out / "tracking.json"))
    result["tracking"] = merit
    return result
