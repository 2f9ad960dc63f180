"""`rov-lab helix`: paper eq. 16 and Fig. 9-10, the helix against a water current.

the paper's helix, x = 100 cos t, y = 100 sin t, z = -2 t, is 100 m in radius with 2 m of depth per radian; it
is flown here as the autopilot flies helices, a NAV_LOITER_TURNS mission in AUTO with the EKF in the loop
(sim.sitl.lab.fly_helix), at a speed an ROV holds. The full size takes 628 m a turn (21 min at 0.5 m/s), so the
default is the paper's helix scaled by 1/10 (radius 10 m, 0.2 m per radian: the same shape) for one turn;
`--radius 100 --depth-per-rad 2` flies the paper's own.
Current: the paper's is "equivalent to a 10 m displacement in all the directions". We read it as the current
that would carry an uncontrolled vehicle `displacement` metres along each of x, y and z over the helix's
duration: v_c = displacement / duration on each NED axis (0.079 m/s each for the default).
Figures: the tracking error e = true position - the autopilot's reference at the same time (metrics.tracking_error:
actual - reference, the sign `rov-gcs plot` uses too), sampled every 0.1 s along
the helix; per axis its RMS and standard deviation, and the paper's "path correction", 100 (1 - std / displacement)
(the paper's 76.5 % = 1 - 2.35 m / 10 m); histogram as Fig. 10.
"""
from __future__ import annotations

import math

import numpy as np

from gcs_tools.lab.metrics import ERROR_SIGN, tracking_error, tracking_stats
from gcs_tools.lab.report import Report, param_set, write_json
from gcs_tools.mcapfile import lab as lab_files
from gcs_tools.lab.paper import HELIX_PATH_CORRECTION_PCT, HELIX_STD_M, fmt
from sim.sitl.lab import fly_helix

AXES = ("x", "y", "z")


def helix_current(radius: float, depth_per_rad: float, turns: float, speed: float, displacement: float):
    duration = 2 * math.pi * turns * math.hypot(radius, depth_per_rad) / speed
    c = displacement / duration
    return (c, c, c), duration


def run(args) -> dict:
    flown = param_set(args.params)
    current, duration = helix_current(args.radius, args.depth_per_rad, args.turns, args.speed, args.displacement)
    if args.current is not None:
        current = tuple(args.current)
    if not args.quiet:
        print(f"helix: {duration:.0f} s of flight at {args.speed:g} m/s, current {np.round(current, 3).tolist()} m/s")
    r = fly_helix(args.radius, args.depth_per_rad, args.turns, args.speed, current, vehicle=args.vehicle,
                  seed=args.seed, params=args.params)
    lab_files.write_requested(args, [lab_files.LabRun.of("helix", r["t"], r["pos"], r["ref"])])
    err = tracking_error(r["pos"], r["ref"])
    stats = tracking_stats(err, AXES)
    data = dict(stats, error_sign=ERROR_SIGN, params=flown,
                path_correction_pct={a: 100.0 * (1.0 - s / args.displacement) for a, s in stats["std_m"].items()},
                settings={"radius_m": args.radius, "depth_per_rad_m": args.depth_per_rad, "turns": args.turns,
                          "speed_m_s": args.speed, "displacement_m": args.displacement,
                          "current_ned_m_s": list(current), "duration_s": float(r["t"][-1]), "seed": args.seed})
    _report(args, data, r, err)
    write_json(args.json, data)
    return data


def _report(args, data, r, err) -> None:
    import matplotlib.pyplot as plt
    rep = Report(args.out, "Helix under current (paper eq. 16, Fig. 9-10)", params=data["params"])
    rep.text(__doc__.split("\n", 1)[1].strip())
    s = data["settings"]
    rep.text(f"This run: radius {s['radius_m']:g} m, {s['depth_per_rad_m']:g} m per radian, {s['turns']:g} turns at "
             f"{s['speed_m_s']:g} m/s ({s['duration_s']:.0f} s), current {np.round(s['current_ned_m_s'], 3).tolist()} "
             f"m/s NED, seed {s['seed']}.")
    rep.table(["axis", "RMS error m", "mean error m", "max abs error m", "std m (ours)", "std m (paper)",
               "path correction % (ours)", "paper %"],
              [[a, fmt(data["rms_m"][a]), fmt(data["mean_m"][a]), fmt(data["max_abs_m"][a]), fmt(data["std_m"][a]),
                fmt(HELIX_STD_M[a]), fmt(data["path_correction_pct"][a]), fmt(HELIX_PATH_CORRECTION_PCT[a])]
               for a in AXES])
    fig = plt.figure(figsize=(6, 5), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.plot(r["ref"][:, 1], r["ref"][:, 0], -r["ref"][:, 2], "k--", lw=1, label="reference")
    ax.plot(r["pos"][:, 1], r["pos"][:, 0], -r["pos"][:, 2], lw=1, label="vehicle (true)")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_zlabel("up [m]")
    ax.legend()
    ax.set_title("Helix: reference and true path")
    rep.figure(fig, "helix_trajectory", "Fig. 9: the helix and the vehicle's true path")
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4), layout="constrained")
    for k, (ax, a, name) in enumerate(zip(axes, AXES, ("north x", "east y", "down z"))):
        ax.hist(err[:, k], bins=30, color="tab:blue")
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set_title(f"{name}: RMS {data['rms_m'][a]:.3f} m")
        ax.set_xlabel(f"{a} error, {ERROR_SIGN} [m]")
        ax.set_ylabel("samples (0.1 s each)")
        ax.grid(alpha=0.3)
    rep.figure(fig, "helix_errors", "Fig. 10: histogram of the position errors")
    rep.write()
