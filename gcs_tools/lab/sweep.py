"""`rov-lab sweep`: the paper's Table 4, the average settling error over many set points per axis.

Set points as the paper: -90..+90 deg in 5 deg steps for roll, pitch and yaw (0 is no step and is left out),
10..90 m in 5 m steps for x, y and z: 36 x 3 + 17 x 3 = 159 runs. Each run holds all six DOFs (the stepped
one moves; the paper does not say whether the others were on for Table 4) and stops once the response has stayed
within +-`band` % of the step for `tail_s` (or after the time a run that long could need: such a run has
not settled, is flagged "not settled" and counted apart); the settling error is |mean of the last tail_s -
target| in percent of the step (metrics.step_info's steady error), the settling time metrics.step_info's with
the sweep's band (+-`band` %, not the 5 % of the step tables).
Feedback: by default the EKF's estimate, the autopilot as it flies (159 runs in about 45 s on 2 workers);
`--feedback truth` runs the real Controller and Allocator on the true state of a sensorless plant, ~3x faster,
to separate control from estimation.
"""
from __future__ import annotations

import math

import numpy as np

from gcs_tools.angles import angle_error
from gcs_tools.lab.report import Report, param_set, run_all, write_json
from gcs_tools.lab.paper import ANGLES, DOFS, TABLE4, fmt
from gcs_tools.lab.steps import step_run
from gcs_tools.mcapfile import lab as lab_files

ANGLE_SET_DEG = [a for a in range(-90, 95, 5) if a != 0]
LINEAR_SET_M = list(range(10, 95, 5))


class _Settled:
    """until(): True once the stepped DOF k has stayed within +-band_pct % of the step `delta` [m, rad] around
    its target for tail_s. The target is the LabVehicle's set-point, read at the first call (a picklable callable)."""

    def __init__(self, k: int, delta: float, band_pct: float, tail_s: float):
        self.k, self.band, self.tail_s = k, abs(delta) * band_pct / 100.0, tail_s
        self.target, self.inside_since, self.settled = None, None, False

    def __call__(self, v) -> bool:
        if self.target is None:
            sp = v.setpoint
            self.target = float(sp.position_ned[self.k] if self.k < 3 else sp.attitude[self.k - 3])
        e = v.plant.eta[self.k] - self.target
        if self.k >= 3:                              # an angle: the short way round (179 vs -179 deg is 2 deg)
            e = float(angle_error(v.plant.eta[self.k], self.target))
        if abs(e) > self.band:
            self.inside_since = None
            return False
        if self.inside_since is None:
            self.inside_since = v.t
        self.settled = v.t - self.inside_since >= self.tail_s
        return self.settled


def sweep_run(job: dict) -> dict:
    """One set point; job as steps.step_run plus band_pct and tail_s."""
    d, size = job["dof"], job["size"]
    k = DOFS.index(d)
    job = dict(job, steps={d: size}, pre_s=job.get("pre_s", 2.0), depth=5.0,
               seafloor_depth=(5.0 + size + 30.0) if d == "z" else 50.0)
    until = _Settled(k, size if k < 3 else math.radians(size), job["band_pct"], job["tail_s"])
    job["until"] = until
    job["seconds"] = job.get("seconds") or ((abs(size) / 0.5 + 30.0) if k < 3 else 30.0)
    job["settle_pct"] = job["band_pct"]
    r = step_run(job)
    out = {"dof": d, "size": size, "error_pct": r["info"]["steady_error_pct"], "settled": bool(until.settled),
           "settling_time_s": r["info"]["settling_time_s"], "duration_s": float(r["t"][-1])}
    if "track" in r:
        out["track"] = r["track"]
    return out


def run_name(result: dict) -> str:
    """A run's name in the --mcap/--rrd files: sweep_<dof>_<signed size>, e.g. sweep_yaw_-45."""
    return f"sweep_{result['dof']}_{result['size']:+g}"


def jobs_for(args) -> list[dict]:
    base = dict(vehicle=str(args.vehicle), params=args.params, seed=args.seed, feedback=args.feedback,
                band_pct=args.band, tail_s=args.tail, active=DOFS, keep_track=lab_files.requested(args))
    axes = args.axes or DOFS
    return [dict(base, dof=d, size=float(s)) for d in axes for s in (ANGLE_SET_DEG if d in ANGLES else LINEAR_SET_M)]


def summary(by_dof: dict) -> dict:
    """Per axis: average and max settling error [%] over all its runs, average settling time [s] over the
    runs that settled, and the set points that did not settle."""
    out = {"avg_error_pct": {}, "max_error_pct": {}, "avg_settling_time_s": {}, "not_settled": {}}
    for d, rs in by_dof.items():
        out["avg_error_pct"][d] = float(np.mean([r["error_pct"] for r in rs]))
        out["max_error_pct"][d] = float(np.max([r["error_pct"] for r in rs]))
        settled = [r["settling_time_s"] for r in rs if r["settled"]]
        out["avg_settling_time_s"][d] = float(np.mean(settled)) if settled else math.inf
        out["not_settled"][d] = [r["size"] for r in rs if not r["settled"]]
    return out


def run(args) -> dict:
    flown = param_set(args.params)
    jobs = jobs_for(args)
    results = run_all(sweep_run, jobs, args.workers, "sweep", args.quiet)
    lab_files.write_requested(args, [lab_files.LabRun.of(run_name(r), *r.pop("track")) for r in results
                                     if "track" in r])
    by_dof = {d: [r for r in results if r["dof"] == d] for d in DOFS if any(r["dof"] == d for r in results)}
    data = dict(summary(by_dof), params=flown, runs=results,
                settings={"feedback": args.feedback, "band_pct": args.band, "tail_s": args.tail, "seed": args.seed})
    _report(args, data, by_dof)
    write_json(args.json, data)
    return data


def _report(args, data, by_dof) -> None:
    import matplotlib.pyplot as plt
    rep = Report(args.out, "Set-point sweep (paper Table 4)", params=data["params"])
    rep.text(__doc__.split("\n", 1)[1].strip(), f"This run: feedback {args.feedback}, band {args.band:g} %, "
             f"tail {args.tail:g} s, seed {args.seed}, {len(data['runs'])} runs.")
    rep.table(["axis", "average error % (ours)", "max error %", f"average settling time s (+-{args.band:g} %)",
               "not settled", "paper % (Table 4)"],
              [[d, fmt(data["avg_error_pct"][d]), fmt(data["max_error_pct"][d]), fmt(data["avg_settling_time_s"][d]),
                not_settled_cell(data["not_settled"][d], len(by_dof[d]), "deg" if d in ANGLES else "m"),
                fmt(TABLE4[d])] for d in by_dof])
    panels = [(name, unit, [d for d in by_dof if (d in ANGLES) == angles])
              for name, unit, angles in (("attitude", "deg", True), ("position", "m", False))]
    panels = [p for p in panels if p[2]]
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 4.6), layout="constrained", squeeze=False)
    axes = axes[0]
    for ax, (name, unit, dofs) in zip(axes, panels):
        for d in dofs:
            rs = by_dof[d]
            line, = ax.plot([r["size"] for r in rs], [r["error_pct"] for r in rs], "o-", ms=3, label=d)
            bad = [r for r in rs if not r["settled"]]
            if bad:                # a cross in the axis' own colour: two axes' crosses are told apart
                ax.plot([r["size"] for r in bad], [r["error_pct"] for r in bad], "x", color=line.get_color(), ms=9,
                        mew=2, label=f"{d}: not settled")
        ax.set_xlabel(f"set point (step size) [{unit}]")
        ax.set_title(name)
    for ax in axes:
        ax.axhline(args.band, color="black", ls="--", lw=1,
                   label=f"{args.band:g} % (the ±{args.band:g} % band's edge: stop criterion)")
        ax.set_ylabel("settling error [% of the step]")
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
        if len(ax.lines) > 1:      # below the axes: inside, it hid the largest errors (the crosses)
            ax.legend(fontsize="small", loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=3)
    fig.suptitle(f"Settling error per set point (mean of the last {args.tail:g} s)")
    rep.figure(fig, "sweep", "Settling error per set point; a cross (in the axis' colour) marks a run that did not settle")
    rep.write()


def not_settled_cell(sizes: list, n: int, unit: str) -> str:
    if not sizes:
        return f"0 of {n}"
    return f"{len(sizes)} of {n} ({', '.join(f'{s:g}' for s in sizes)} {unit})"
