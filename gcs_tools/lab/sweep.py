"""`rov-lab sweep`: the paper's Table 4, the average settling error over many set points per axis.

Set points as the paper: -90..+90 deg in 5 deg steps for roll, pitch and yaw (0 is no step and is left out),
10..90 m in 5 m steps for x, y and z: 36 x 3 + 17 x 3 = 159 runs. Each run holds all six DOFs (the stepped
one moves; the paper does not say whether the others were on for Table 4) and stops once the response has stayed
within +-`band` % of the step for `tail_s` (or after the time a run that long could need); the settling
error is |mean of the last tail_s - target| in percent of the step (metrics.step_info's steady error).
Feedback: by default the EKF's estimate, the autopilot as it flies (159 runs in about 45 s on 2 workers);
`--feedback truth` runs the real Controller and Allocator on the true state of a sensorless plant, ~3x faster,
to separate control from estimation.
"""
from __future__ import annotations

import math

import numpy as np

from gcs_tools.lab.report import Report, run_all, write_json
from gcs_tools.lab.paper import ANGLES, DOFS, TABLE4, fmt
from gcs_tools.lab.steps import step_run

ANGLE_SET_DEG = [a for a in range(-90, 95, 5) if a != 0]
LINEAR_SET_M = list(range(10, 95, 5))


class _Settled:
    """until(): True once the stepped DOF k has stayed within +-band_pct % of the step `delta` [m, rad] around
    its target for tail_s. The target is the LabVehicle's set-point, read at the first call (a picklable callable)."""

    def __init__(self, k: int, delta: float, band_pct: float, tail_s: float):
        self.k, self.band, self.tail_s = k, abs(delta) * band_pct / 100.0, tail_s
        self.target, self.inside_since = None, None

    def __call__(self, v) -> bool:
        if self.target is None:
            sp = v.setpoint
            self.target = float(sp.position_ned[self.k] if self.k < 3 else sp.attitude[self.k - 3])
        e = v.plant.eta[self.k] - self.target
        if self.k == 5:
            e = (e + math.pi) % (2 * math.pi) - math.pi
        if abs(e) > self.band:
            self.inside_since = None
            return False
        if self.inside_since is None:
            self.inside_since = v.t
        return v.t - self.inside_since >= self.tail_s


def sweep_run(job: dict) -> dict:
    """One set point; job as steps.step_run plus band_pct and tail_s."""
    d, size = job["dof"], job["size"]
    k = DOFS.index(d)
    job = dict(job, steps={d: size}, pre_s=job.get("pre_s", 2.0), depth=5.0,
               seafloor_depth=(5.0 + size + 30.0) if d == "z" else 50.0)
    job["until"] = _Settled(k, size if k < 3 else math.radians(size), job["band_pct"], job["tail_s"])
    job["seconds"] = (abs(size) / 0.5 + 30.0) if k < 3 else 30.0
    r = step_run(job)
    return {"dof": d, "size": size, "error_pct": r["info"]["steady_error_pct"],
            "settling_time_s": r["info"]["settling_time_s"], "duration_s": float(r["t"][-1])}


def jobs_for(args) -> list[dict]:
    base = dict(vehicle=str(args.vehicle), params=args.params, seed=args.seed, feedback=args.feedback,
                band_pct=args.band, tail_s=args.tail, active=DOFS)
    axes = args.axes or DOFS
    return [dict(base, dof=d, size=float(s)) for d in axes for s in (ANGLE_SET_DEG if d in ANGLES else LINEAR_SET_M)]


def run(args) -> dict:
    jobs = jobs_for(args)
    results = run_all(sweep_run, jobs, args.workers, "sweep", args.quiet)
    by_dof = {d: [r for r in results if r["dof"] == d] for d in DOFS if any(r["dof"] == d for r in results)}
    data = {"avg_error_pct": {d: float(np.mean([r["error_pct"] for r in rs])) for d, rs in by_dof.items()},
            "max_error_pct": {d: float(np.max([r["error_pct"] for r in rs])) for d, rs in by_dof.items()},
            "avg_settling_time_s": {d: float(np.mean([r["settling_time_s"] for r in rs])) for d, rs in by_dof.items()},
            "runs": results, "settings": {"feedback": args.feedback, "band_pct": args.band, "tail_s": args.tail,
                                          "seed": args.seed}}
    _report(args, data, by_dof)
    write_json(args.json, data)
    return data


def _report(args, data, by_dof) -> None:
    import matplotlib.pyplot as plt
    rep = Report(args.out, "Set-point sweep (paper Table 4)")
    rep.text(__doc__.split("\n", 1)[1].strip(), f"This run: feedback {args.feedback}, band {args.band:g} %, "
             f"tail {args.tail:g} s, seed {args.seed}, {len(data['runs'])} runs.")
    rep.table(["axis", "average error % (ours)", "max error %", "average settling time s", "paper % (Table 4)"],
              [[d, fmt(data["avg_error_pct"][d]), fmt(data["max_error_pct"][d]),
                fmt(data["avg_settling_time_s"][d]), fmt(TABLE4[d])] for d in by_dof])
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.5))
    for d, rs in by_dof.items():
        ax = axes[0] if d in ANGLES else axes[1]
        ax.plot([r["size"] for r in rs], [r["error_pct"] for r in rs], "o-", ms=3, label=d)
    axes[0].set_xlabel("set point [deg]")
    axes[1].set_xlabel("set point [m]")
    for ax in axes:
        ax.set_ylabel("settling error [%]")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend()
    rep.figure(fig, "sweep", "Settling error per set point")
    rep.write()
