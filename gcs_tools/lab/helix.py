"""`rov-lab helix`: paper eq. 16 and Fig. 9-10, the helix against a water current.

the paper's helix, x = 100 cos t, y = 100 sin t, z = -2 t, is 100 m in radius with 2 m of depth per radian; it
is flown here as the autopilot flies helices, a NAV_LOITER_TURNS mission in AUTO with the EKF in the loop
(sim.sitl.lab.fly_helix), at a speed an ROV holds. The full size takes 628 m a turn (21 min at 0.5 m/s), so the
default is the paper's helix scaled by 1/10 (radius 10 m, 0.2 m per radian: the same shape) for one turn;
`--radius 100 --depth-per-rad 2` flies the paper's own.
Current: the paper's is "equivalent to a 10 m displacement in all the directions". We read it as the current
that would carry an uncontrolled vehicle `displacement` metres along each of x, y and z over the helix's
duration: v_c = displacement / duration on each NED axis (0.079 m/s each for the default).
Figures: the error e = true position - the autopilot's reference at the same time, sampled every 0.1 s along
the helix; per axis its RMS and standard deviation, and the paper's "path correction", 100 (1 - std / displacement)
(the paper's 76.5 % = 1 - 2.35 m / 10 m); histogram as Fig. 10.
"""
from __future__ import annotations

import math

import numpy as np

from gcs_tools.lab.report import Report, write_json
from gcs_tools.mcapfile import lab as lab_files
from gcs_tools.lab.paper import HELIX_PATH_CORRECTION_PCT, HELIX_STD_M, fmt
from sim.sitl.lab import fly_helix

AXES = ("x", "y", "z")


def helix_current(radius: float, depth_per_rad: float, turns: float, speed: float, displacement: float):
    duration = 2 * math.pi * turns * math.hypot(radius, depth_per_rad) / speed
    c = displacement / duration
    return (c, c, c), duration


def run(args) -> dict:
    current, duration = helix_current(args.radius, args.depth_per_rad, args.turns, args.speed, args.displacement)
    if args.current is not None:
        current = tuple(args.current)
    if not args.quiet:
        print(f"helix: {duration:.0f} s of flight at {args.speed:g} m/s, current {np.round(current, 3).tolist()} m/s")
    r = fly_helix(args.radius, args.depth_per_rad, args.turns, args.speed, current, vehicle=args.vehicle,
                  seed=args.seed, params=args.params)
    lab_files.write_requested(args, r["t"], r["pos"], r["ref"])
    err = r["pos"] - r["ref"]
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    std = np.std(err, axis=0)
    data = {"rms_m": dict(zip(AXES, rms.tolist())), "std_m": dict(zip(AXES, std.tolist())),
            "mean_m": dict(zip(AXES, err.mean(axis=0).tolist())),
            "path_correction_pct": {a: 100.0 * (1.0 - s / args.displacement) for a, s in zip(AXES, std.tolist())},
            "settings": {"radius_m": args.radius, "depth_per_rad_m": args.depth_per_rad, "turns": args.turns,
                         "speed_m_s": args.speed, "displacement_m": args.displacement, "current_ned_m_s": list(current),
                         "duration_s": float(r["t"][-1]), "seed": args.seed}}
    _report(args, data, r, err)
    write_json(args.json, data)
    return data


def _report(args, data, r, err) -> None:
    import matplotlib.pyplot as plt
    rep = Report(args.out, "Helix under current (paper eq. 16, Fig. 9-10)")
    rep.text(__doc__.split("\n", 1)[1].strip())
    s = data["settings"]
    rep.text(f"This run: radius {s['radius_m']:g} m, {s['depth_per_rad_m']:g} m per radian, {s['turns']:g} turns at "
             f"{s['speed_m_s']:g} m/s ({s['duration_s']:.0f} s), current {np.round(s['current_ned_m_s'], 3).tolist()} "
             f"m/s NED, seed {s['seed']}.")
    rep.table(["axis", "RMS error m", "std m (ours)", "std m (paper)", "path correction % (ours)", "paper %"],
              [[a, fmt(data["rms_m"][a]), fmt(data["std_m"][a]), fmt(HELIX_STD_M[a]),
                fmt(data["path_correction_pct"][a]), fmt(HELIX_PATH_CORRECTION_PCT[a])] for a in AXES])
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(r["ref"][:, 1], r["ref"][:, 0], -r["ref"][:, 2], "k--", lw=1, label="reference")
    ax.plot(r["pos"][:, 1], r["pos"][:, 0], -r["pos"][:, 2], lw=1, label="vehicle (true)")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_zlabel("up [m]")
    ax.legend()
    rep.figure(fig, "helix_trajectory", "Fig. 9: the helix and the vehicle's true path")
    fig, axes = plt.subplots(1, 3, figsize=(11, 3))
    for k, (ax, a) in enumerate(zip(axes, AXES)):
        ax.hist(err[:, k], bins=30)
        ax.set_title(f"{a} error [m]")
        ax.grid(alpha=0.3)
    rep.figure(fig, "helix_errors", "Fig. 10: histogram of the position errors")
    rep.write()
