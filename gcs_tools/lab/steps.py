"""`rov-lab step`: the paper's Table 3, the combined attitude step of Fig. 8a and the noisy feedback of Fig. 8b.

One run (`step_run`): a LabVehicle (sim.sitl.lab) at 5 m with the EKF aligned, the `active` DOFs' controllers
holding the start for `pre_s`, then a step `delta` [m, rad] on some DOFs, recorded for `seconds` on the true
motion. Table 3: one DOF at a time with the other five controllers off, as the paper did (section 3). Fig. 8a:
(roll, pitch, yaw) = (10, 10, -10) deg with all six on, and with none (the "not activated" curve). Fig. 8b:
the same step with Gaussian noise on the controller's feedback at the three angles and at all six channels.
"""
from __future__ import annotations

import math

import numpy as np

from gcs_tools.angles import angle_error, unwrap
from gcs_tools.lab.metrics import SETTLE_PCT, step_info
from gcs_tools.lab.report import Report, param_set, run_all, step_band, write_json
from gcs_tools.mcapfile import lab as lab_files
from gcs_tools.lab.paper import DOFS, FIG8A_OVERSHOOT_PCT, FIG8A_STEP_DEG, FIG8B_DIFF_PCT, TABLE3, TARGETS, fmt
from sim.sitl.lab import LabVehicle

STEP_M, STEP_DEG = 1.0, 10.0
KEYS = ("rise_time_s", "peak", "peak_time_s", "overshoot_pct", "settling_time_s", "steady_error_pct")


def delta_for(dofs_deg: dict) -> np.ndarray:
    """{dof: size} (m or deg) -> the 6-vector step [m, rad]."""
    delta = np.zeros(6)
    for d, size in dofs_deg.items():
        k = DOFS.index(d)
        delta[k] = size if k < 3 else math.radians(size)
    return delta


def step_run(job: dict) -> dict:
    """One step experiment (module docstring). job keys: vehicle, params, seed, dof (a DOF name, or `steps`:
    {dof: size m or deg}), active (DOF names), feedback, noise_std (6) [m, rad], pre_s, seconds, settle_pct
    (metrics.step_info's band, default 5 %), keep_track (also return track = (t, true eta, set-point)), measure ("truth": the true motion, the default; "feedback": the
    signal the loop closes on, for x and y under the EKF, whose acoustic-fix wander of a few cm is the size of
    a 1 m step's 5 % band; the true end error is then returned as truth_error_m)."""
    steps = job.get("steps") or {job["dof"]: STEP_M if DOFS.index(job["dof"]) < 3 else STEP_DEG}
    delta = delta_for(steps)
    v = LabVehicle(job.get("vehicle", "bluerov2_heavy"), seed=job.get("seed", 1), params=job.get("params"),
                   feedback=job.get("feedback", "ekf"), noise_std=job.get("noise_std"),
                   depth=job.get("depth", 5.0), seafloor_depth=job.get("seafloor_depth", 50.0))
    on_feedback = job.get("measure", "truth") == "feedback"
    start = np.asarray(v.feedback().eta, dtype=float).copy()
    start[3:5] = 0.0                                  # level
    active = tuple(job.get("active", DOFS))
    if active:
        v.hold(start, active)
    v.run(job.get("pre_s", 5.0))
    initial = np.asarray(v.feedback().eta if on_feedback else v.plant.eta, dtype=float).copy()
    v.hold(start + delta, active)
    rec = v.run(job.get("seconds", 15.0), until=job.get("until"))
    t = rec["t"] - rec["t"][0]
    infos, ys = {}, {}
    for d in steps:
        k = DOFS.index(d)
        y = rec["fb" if on_feedback else "eta"][:, k]
        if k == 5:                                    # yaw: continuous through +-180 deg from where it started
            y = initial[5] + unwrap(angle_error(y, initial[5]))
        infos[d] = step_info(t, y, initial[k], start[k] + delta[k],
                             settle_pct=job.get("settle_pct", SETTLE_PCT)).as_dict()
        ys[d] = (y - initial[k]) / (start[k] + delta[k] - initial[k])
    first = next(iter(steps))
    end_error = rec["eta"][-1] - (start + delta)
    end_error[3:] = angle_error(rec["eta"][-1, 3:], (start + delta)[3:])      # angles: the short way round
    truth_error = {d: float(end_error[DOFS.index(d)]) for d in steps}
    out = {"t": t, "y": ys[first], "ys": ys, "info": infos[first], "infos": infos, "truth_error": truth_error}
    if job.get("keep_track"):            # for --mcap/--rrd: the true pose and the set-point it was given
        out["track"] = (t, rec["eta"], start + delta)
    return out


def jobs_for(args) -> dict:
    base = dict(vehicle=str(args.vehicle), params=args.params, seed=args.seed, feedback=args.feedback,
                keep_track=lab_files.requested(args))
    att = dict(FIG8A_STEP_DEG)
    noise = np.array([args.noise_m] * 3 + [math.radians(args.noise_deg)] * 3)
    # With the EKF, x and y are judged on the position the loop closes on, after 20 s for the estimate to
    # converge on the 1 Hz fixes (their few cm of wander is the size of a 1 m step's 5 % band; step_run).
    horizontal = dict(measure="feedback", pre_s=20.0) if args.feedback == "ekf" else {}
    jobs = {f"table3_{d}": dict(base, dof=d, active=(d,), **(horizontal if d in ("x", "y") else {}))
            for d in DOFS}
    jobs["fig8a_on"] = dict(base, steps=att, active=DOFS)
    jobs["fig8a_off"] = dict(base, steps=att, active=())
    jobs["fig8b_3"] = dict(base, steps=att, active=DOFS, noise_std=np.where(np.arange(6) >= 3, noise, 0.0))
    jobs["fig8b_6"] = dict(base, steps=att, active=DOFS, noise_std=noise)
    return jobs


def run(args) -> dict:
    flown = param_set(args.params)
    jobs = jobs_for(args)
    results = dict(zip(jobs, run_all(step_run, list(jobs.values()), args.workers, "step", args.quiet)))
    lab_files.write_requested(args, [lab_files.LabRun.of(name, *r["track"]) for name, r in results.items()
                                     if "track" in r])
    data = {d: dict(results[f"table3_{d}"]["info"], truth_end_error_m=results[f"table3_{d}"]["truth_error"][d])
            for d in DOFS}
    data["fig8a"] = {"on": results["fig8a_on"]["infos"], "off": results["fig8a_off"]["infos"]}
    data["fig8b"] = {"3": results["fig8b_3"]["infos"], "6": results["fig8b_6"]["infos"]}
    diff = {d: abs(results["fig8b_3"]["ys"][d][-200:].mean() - results["fig8b_6"]["ys"][d][-200:].mean()) * 100
            for d in FIG8A_STEP_DEG}
    data["fig8b"]["final_difference_pct"] = diff
    data["params"] = flown
    data["settings"] = {"feedback": args.feedback, "noise_m": args.noise_m, "noise_deg": args.noise_deg,
                        "seed": args.seed, "step_m": STEP_M, "step_deg": STEP_DEG}
    _report(args, data, results)
    write_json(args.json, data)
    return data


PEAK_NONE = "none (no overshoot)"
# Legends in words for the runs of jobs_for.
RUN_LABELS = {"fig8a_on": "all six controllers on", "fig8a_off": "controllers off",
              "fig8b_3": "noise on the 3 angles", "fig8b_6": "noise on all 6 channels"}


def cell(info: dict, key: str) -> str:
    """One figure of a step_info dict as a table cell: peak time None reads 'none (no overshoot)', a settling
    time of inf 'not settled'."""
    if key == "peak_time_s" and info[key] is None:
        return PEAK_NONE
    if key == "settling_time_s" and not math.isfinite(info[key]):
        return "not settled"
    return fmt(info[key])


def _report(args, data, results) -> None:
    import matplotlib.pyplot as plt
    rep = Report(args.out, "Step responses (paper Table 3, Fig. 8)", params=data["params"])
    rep.text(__doc__.split("\n", 1)[1].strip(),
             f"Feedback: {args.feedback}; steps {STEP_M:g} m and {STEP_DEG:g} deg; seed {args.seed}; figures on "
             "the true motion, except x and y with the EKF: those on the EKF position the loop closes on, after "
             "20 s of convergence, with the true end error in the JSON (`truth_end_error_m`). "
             "The paper's Table 3 is shown as printed (its 'settling time (ms)' row is seconds).")
    rep.heading("Table 3: each DOF alone (ours / paper / target)")
    rows = []
    for key in KEYS:
        rows.append([key] + [f"{cell(data[d], key)} / {fmt(TABLE3.get(key, {}).get(d, '-'))}"
                             f" / {fmt(TARGETS.get(key, '-'))}" for d in DOFS])
    rep.table(["figure", *DOFS], rows)
    rep.heading("Fig. 8a: attitude step (roll 10, pitch 10, yaw -10 deg), all controllers on")
    rep.table(["angle", "overshoot % (ours)", "overshoot % (paper)", "rise s", "peak time s", "settling s",
               "steady error %", "steady error % without control"],
              [[d, fmt(data["fig8a"]["on"][d]["overshoot_pct"]), fmt(FIG8A_OVERSHOOT_PCT[d]),
                cell(data["fig8a"]["on"][d], "rise_time_s"), cell(data["fig8a"]["on"][d], "peak_time_s"),
                cell(data["fig8a"]["on"][d], "settling_time_s"),
                fmt(data["fig8a"]["on"][d]["steady_error_pct"]), fmt(data["fig8a"]["off"][d]["steady_error_pct"])]
               for d in FIG8A_STEP_DEG])
    rep.heading("Fig. 8b: the same step with noisy feedback")
    rep.text(f"Gaussian white noise on the controller's feedback: {args.noise_m:g} m on x, y, z and "
             f"{args.noise_deg:g} deg on the angles, a fresh draw every control tick (seeded).")
    rep.table(["angle", "steady error % (3 noisy)", "steady error % (6 noisy)", "final difference % (ours)",
               "difference % (paper)"],
              [[d, fmt(data["fig8b"]["3"][d]["steady_error_pct"]), fmt(data["fig8b"]["6"][d]["steady_error_pct"]),
                fmt(data["fig8b"]["final_difference_pct"][d]), f"< {FIG8B_DIFF_PCT:g}"] for d in FIG8A_STEP_DEG])
    band = f"±{SETTLE_PCT:g} % settling band"
    fig, axes = plt.subplots(2, 3, figsize=(11, 6), layout="constrained", sharex=True)
    for ax, d in zip(axes.flat, DOFS):
        r = results[f"table3_{d}"]
        step_band(ax, 1.0, SETTLE_PCT / 100.0, band)
        ax.plot(r["t"], r["y"], label="response")
        size = f"{STEP_M:g} m" if DOFS.index(d) < 3 else f"{STEP_DEG:g} deg"
        ax.set_title(f"{d}: {size} step, others off")
        ax.set_ylabel(f"{d} / step size [-]")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time from the step [s]")
    axes.flat[0].legend(loc="lower right", fontsize="small")
    rep.figure(fig, "table3_steps", "Table 3: normalised step of each DOF with the other controllers off")
    for name, keys, title in (("fig8a", ("fig8a_on", "fig8a_off"), "Fig. 8a: controllers on and off"),
                              ("fig8b", ("fig8b_3", "fig8b_6"), "Fig. 8b: 3 and 6 noisy channels")):
        fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), layout="constrained")
        for ax, d in zip(axes, FIG8A_STEP_DEG):
            size = FIG8A_STEP_DEG[d]
            step_band(ax, size, abs(size) * SETTLE_PCT / 100.0, band)
            for key in keys:
                r = results[key]
                ax.plot(r["t"], np.degrees(r["ys"][d] * math.radians(size)), label=RUN_LABELS[key])
            ax.set_title(f"{d}: {size:+g} deg step")
            ax.set_xlabel("time from the step [s]")
            ax.set_ylabel(f"{d} change [deg]")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="best", fontsize="small")
        fig.suptitle(title)
        rep.figure(fig, name, title)
    rep.write()
