"""`rov-lab tune`: PID gains per DOF on the linearised model, verified on the nonlinear plant with the EKF.

Method (least effort that meets the specs with a margin, at pidtune's phase margin):
  per DOF the loop is the linear model of linearize.py, G_k = b / ((s^2 + d s + c)(T s + 1)(s / w_s + 1)),
  with the thruster lag T and the control loop's sample-and-hold as a lag of one period 1 / w_s. The
  controller is the autopilot's own structure (CTL_STRUCTURE; autopilot/control/controller.py), whose loops
  output accelerations scaled by the nominal inertia M_kk and cancel c when CTL_RESTORE is on:
      cascade:  tau = M (P + I / s) (Kp (r - x) - s x) - c_n x      single:  tau = M ((P + I / s)(r - x) - D s x)
  The gains (in log space) minimise, by Nelder-Mead (scipy.optimize.minimize),
      J = (w_c / w_ref)^2 + 100 sum_i max(0, m_i / (margin * target_i) - 1)^2 + 100 max(0, 1 - PM / PM_min)^2
  where m_i are the linear step's rise, settling, steady error and overshoot (metrics.step_info), w_c the
  gain crossover frequency, PM its phase margin. The first term asks for the slowest loop (least thrust and
  noise) that still meets every target with `margin` (default 0.5: half the allowed rise and settling time,
  because on the vehicle a 1 m step saturates the thrusters and the speed limit); PM_min = 60 deg is what
  MATLAB's pidtune aims for by default (it picks a crossover from the plant and then places the PID zeros
  for 60 deg). So the result is close to pidtune's design philosophy with the crossover chosen by the specs.
  x and y share PSC_POSXY_P / PSC_VELXY_* and are tuned together (the worse DOF's cost counts).
Verification: each DOF stepped on the nonlinear plant with the EKF in the loop and all six controllers on
(sim.sitl.lab.LabVehicle), 1 m or 10 deg, figures on the true motion. It flies the .parm tune writes: the tuned
gains, and with --params BASE every other entry of BASE too (the file is BASE with the gains replaced), so the
verification, `rov-lab all` and `rov-vehicle --params` fly what was tuned from, not the built-in defaults.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import scipy.optimize
import scipy.signal

from gcs_tools import paramfile
from gcs_tools.lab import linearize as lz
from gcs_tools.lab.metrics import SETTLE_PCT, step_info
from gcs_tools.lab.report import Report, param_set, run_all, step_band, write_json
from gcs_tools.lab.paper import DOFS, TARGETS, fmt
from gcs_tools.lab.steps import STEP_DEG, STEP_M, step_run
from sim.sitl.lab import controller_nominal

# Parameter names per DOF group: cascade (outer P, inner P, inner I), single loop (P, I, D).
GROUPS = {"xy": ("x", "y"), "z": ("z",), "roll": ("roll",), "pitch": ("pitch",), "yaw": ("yaw",)}
CASCADE_NAMES = {"xy": ("PSC_POSXY_P", "PSC_VELXY_P", "PSC_VELXY_I"), "z": ("PSC_POSZ_P", "PSC_VELZ_P", "PSC_VELZ_I"),
                 "roll": ("ATC_ANG_RLL_P", "ATC_RAT_RLL_P", "ATC_RAT_RLL_I"),
                 "pitch": ("ATC_ANG_PIT_P", "ATC_RAT_PIT_P", "ATC_RAT_PIT_I"),
                 "yaw": ("ATC_ANG_YAW_P", "ATC_RAT_YAW_P", "ATC_RAT_YAW_I")}
_AXIS = {"x": "X", "y": "Y", "z": "Z", "roll": "RLL", "pitch": "PIT", "yaw": "YAW"}
SINGLE_NAMES = {g: tuple(f"CTL_{_AXIS[dofs[0]]}_{k}" for k in "PID") for g, dofs in GROUPS.items()}
PM_MIN_DEG = 60.0
T_END = 20.0


def loop(model: dict, gains, structure: int, M: float, restore: bool, loop_hz: float):
    """(closed-loop r -> x, open loop L) as (num, den) polynomials for one DOF (module docstring)."""
    b, d, c = model["b"], model["d"], model["c"]
    # Plant tau -> x: b / den_g, den_g = (s^2 + d s + c)(T s + 1)(s / w_s + 1).
    den_g = np.polymul(np.polymul([1.0, d, c], [model["lag"], 1.0]), [1.0 / loop_hz, 1.0])
    c_n = c / b if restore else 0.0                       # the controller's g(eta) cancellation [N m / rad]
    if structure == 1:
        kp, p, i = gains
        ctrl_fb = np.polysub(M * np.polymul([p, i], [1.0, kp]), [c_n, 0.0])    # s * (feedback law on x)
        ctrl_r = M * kp * np.array([p, i])                                      # s * (law on r)
    else:
        p, i, dd = gains
        ctrl_fb = np.polysub(M * np.array([dd, p, i]), [c_n, 0.0])
        ctrl_r = M * np.array([p, i])
    den_cl = np.polyadd(np.polymul([1.0, 0.0], den_g), b * ctrl_fb)
    return (b * ctrl_r, den_cl), (b * ctrl_fb, np.polymul([1.0, 0.0], den_g))


def margins(L) -> tuple[float, float]:
    """Gain crossover frequency [rad/s] (the last |L| = 1 crossing) and phase margin [deg, in -180..180) of
    L = num / den, read off a 400-point log grid over 0.01..316 rad/s.

    This is what python-control's stability_margins computes exactly (from polynomial roots). Measured on 606
    loops like those the tuner's search visits (bench/lab_margins.py): the grid's crossover is up to 2.6 % low
    (1.3 % median) and its phase margin within 1.0 deg (0.12 deg median) of the exact one; with python-control in
    its place `rov-lab tune` gives P gains within 2.5 % of these, is ~15x dearer a call (4.3 ms against 0.26 ms)
    and takes 38 s instead of 20 s. The crossover only shapes the search's cost and the reported figures, not the
    step specs the gains are checked against, so python-control does not earn a dependency here.
    """
    w = np.logspace(-2, 2.5, 400)
    _, h = scipy.signal.freqs(L[0], L[1], worN=w)
    mag = np.abs(h)
    above = np.flatnonzero(mag >= 1.0)
    if len(above) == 0 or above[-1] == len(w) - 1:
        return (math.nan, -180.0)
    k = above[-1]
    phase_deg = math.degrees(np.angle(h[k]))
    return float(w[k]), float((phase_deg + 360.0) % 360.0 - 180.0)       # 180 + phase, wrapped into -180..180


def limited_step(model, gains, structure, M, restore, limits, step: float, dt: float = 0.01):
    """(t, y) of a `step` [m, rad] on the linear plant with the controller's limits: its speed (rate) limit
    on the outer loop's output and the DOF's thrust capability on tau, the integrator held while tau
    saturates (a stand-in for the autopilot's back-calculation), and the quadratic drag dq |v| v (zero in the
    linearisation at rest, but what the integrator must carry while cruising at the speed limit). Semi-implicit
    Euler at dt [s], thruster lag exact; y normalised to the step. The linear maths alone ignores all three,
    which a 1 m step meets."""
    b, d, c, lag, dq = model["b"], model["d"], model["c"], model["lag"], model.get("dq", 0.0)
    v_max, tau_max = limits
    c_n = c / b if restore else 0.0
    n = int(round(T_END / dt)) + 1
    y = np.empty(n)
    x = v = f = integ = 0.0
    alpha = 1.0 - math.exp(-dt / lag)
    for j in range(n):
        y[j] = x
        if structure == 1:
            kp, p, i = gains
            e = max(-v_max, min(v_max, kp * (step - x))) - v
            a_pd = p * e
        else:
            p, i, dd = gains
            e = step - x
            a_pd = p * e - dd * v
        tau = M * (a_pd + integ) + c_n * x        # + the controller's g(eta) cancellation
        if abs(tau) < tau_max:
            integ += i * e * dt
        tau = max(-tau_max, min(tau_max, tau))
        f += alpha * (tau - f)
        v += dt * (b * f - d * v - dq * abs(v) * v - c * x)    # x'' = b tau - d x' - c x (dof_models) - drag
        x += dt * v
    return np.arange(n) * dt, y / step


def linear_step(model, gains, structure, M, restore, loop_hz, limits=None, step=1.0):
    """Step metrics of the closed loop (with the limits if given), its crossover and phase margin."""
    cl, L = loop(model, gains, structure, M, restore, loop_hz)
    if np.any(np.real(np.roots(cl[1])) >= 0):
        return None, math.nan, -180.0, None, None
    if limits is None:
        t, y = scipy.signal.step(cl, T=np.linspace(0.0, T_END, 801))
    else:
        t, y = limited_step(model, gains, structure, M, restore, limits, step)
    wc, pm = margins(L)
    return step_info(t, y, 0.0, 1.0), wc, pm, t, y


def cost(log_gains, models, structure, Ms, restore, loop_hz, targets, margin, w_ref, limits, steps) -> float:
    gains = np.exp(log_gains)
    worst = 0.0
    for model, M, lim, size in zip(models, Ms, limits, steps):
        info, wc, pm, _, _ = linear_step(model, gains, structure, M, restore, loop_hz, lim, size)
        if info is None or not math.isfinite(wc):
            return 1e6
        m = info.as_dict()
        j = (wc / w_ref) ** 2 + 100.0 * max(0.0, 1.0 - pm / PM_MIN_DEG) ** 2
        for key, target in targets.items():
            limit = target * (margin if key in ("rise_time_s", "settling_time_s") else 1.0)
            j += 100.0 * max(0.0, min(m[key], 1e3) / limit - 1.0) ** 2
        worst = max(worst, j)
    return worst


def tune(vehicle="bluerov2_heavy", params=None, targets=None, margin: float = 0.5, depth: float = 5.0,
         groups=tuple(GROUPS)) -> dict:
    """Tuned gains per group (of GROUPS: "xy", "z", "roll", "pitch", "yaw") with their linear-model metrics."""
    targets = dict(TARGETS, **(targets or {}))
    lin = lz.linearize(vehicle, depth=depth)
    models = lz.dof_models(lin)
    nominal = controller_nominal(vehicle, params)
    structure, names = nominal["structure"], (CASCADE_NAMES if nominal["structure"] == 1 else SINGLE_NAMES)
    out = {}
    for group, dofs in GROUPS.items():
        if group not in groups:
            continue
        ks = [DOFS.index(d) for d in dofs]
        if any(DOFS[k] in nominal["uncontrollable"] for k in ks):
            continue
        ms = [dict(models[d], lag=lin["thruster_lag_s"],
                   dq=float(np.linalg.solve(lin["model"].M, np.diag(lin["model"].D_quad))[DOFS.index(d), DOFS.index(d)]))
              for d in dofs]
        Ms = [float(nominal["M_diag"][k]) for k in ks]
        start = np.log([max(nominal["params"][n], 1e-3) for n in names[group]])
        w_ref = 2.0 / (margin * targets["rise_time_s"])        # a 2nd-order loop with that rise: w ~ 2 / rise
        limits = [_limits(nominal, k) for k in ks]
        sizes = [STEP_M if k < 3 else math.radians(STEP_DEG) for k in ks]
        res = scipy.optimize.minimize(cost, start, args=(ms, structure, Ms, nominal["restore"], nominal["loop_hz"],
                                                         targets, margin, w_ref, limits, sizes),
                                      method="Nelder-Mead", options={"xatol": 1e-3, "fatol": 1e-6, "maxiter": 300})
        gains = [float(f"{g:.3g}") for g in np.exp(res.x)]
        lin_metrics = {}
        for d, model, M, lim, size in zip(dofs, ms, Ms, limits, sizes):
            info, wc, pm, t, y = linear_step(model, gains, structure, M, nominal["restore"], nominal["loop_hz"],
                                             lim, size)
            lin_metrics[d] = dict(info.as_dict(), crossover_rad_s=wc, phase_margin_deg=pm, t=t, y=y,
                                  meets=info.meets(targets["rise_time_s"], targets["settling_time_s"],
                                                   targets["steady_error_pct"], targets["overshoot_pct"]))
        out[group] = {"gains": dict(zip(names[group], gains)), "linear": lin_metrics, "cost": float(res.fun)}
    return {"structure": structure, "groups": out, "targets": targets, "margin": margin}


def _limits(nominal: dict, k: int) -> tuple[float, float]:
    """(speed or rate limit of the outer loop [m/s, rad/s], thrust capability [N, N m]) of DOF k."""
    p = nominal["params"]
    if nominal["structure"] != 1:
        v_max = math.inf
    elif k < 3:
        v_max = (p["CTL_VELZ_MAX"] if k == 2 else p["CTL_VELXY_MAX"]) or math.inf
    else:
        v_max = math.radians(p[("ATC_RATE_R_MAX", "ATC_RATE_P_MAX", "ATC_RATE_Y_MAX")[k - 3]]) or math.inf
    return v_max, float(nominal["axis_limits"][k])


def write_parm(path: str | Path, result: dict, vehicle: str, base: str | Path | None = None) -> Path:
    """A .parm of the tuned gains (load it over the defaults: rov-vehicle --params FILE). With base (the
    --params file tuned from): base's entries in its order, the tuned gains in place of base's values, then the
    gains base did not hold, so the file alone is the parameter set that was tuned and is flown."""
    path = Path(path)
    gains = {name: value for g in result["groups"].values() for name, value in g["gains"].items()}
    lines = [f"# PID gains tuned by `rov-lab tune` for {vehicle} (CTL_STRUCTURE {result['structure']}) on the",
             "# linearised plant; see docs/lab.md. Load over the defaults."]
    if base is not None:
        entries = paramfile.read(base)               # the file the tuning read: a bad one failed there already
        lines.append(f"# Tuned from {base} (sha256 {param_set(base)['sha256'][:12]}): its entries, with the "
                     "tuned gains in place of its values.")
        lines += [f"{e.name:<16} {gains[e.name]:.6g}" if e.name in gains else
                  f"{e.name:<16} {paramfile.format_value(e.value, e.type)}" for e in entries]
        gains = {name: value for name, value in gains.items() if name not in {e.name for e in entries}}
    lines += [f"{name:<16} {value:.6g}" for name, value in gains.items()]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")        # atomic: a reader never sees half a tuning
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)
    return path


def run(args) -> dict:
    targets = {k: v for k, v in (("rise_time_s", args.rise), ("settling_time_s", args.settle),
                                 ("steady_error_pct", args.steady), ("overshoot_pct", args.overshoot)) if v is not None}
    vehicle = str(args.vehicle)
    base = param_set(args.params)           # a missing file: one line before anything runs
    result = tune(vehicle, args.params, targets, margin=args.margin)
    # Into the report's folder, never over the committed params/tuned_<vehicle>.parm: installing a tuning is
    # the user's decision (install_hint says how).
    parm = write_parm(args.parm or Path(args.out) / f"tuned_{Path(vehicle).stem}.parm", result, vehicle, args.params)
    # x and y are judged on the EKF position the loop closes on (see steps.step_run), the rest on the truth;
    # 20 s of hold first lets the EKF's position converge on the 1 Hz fixes, as an operator would wait.
    jobs = [dict(vehicle=vehicle, params=str(parm), seed=args.seed, dof=d, active=DOFS, feedback="ekf",
                 measure="feedback" if d in ("x", "y") else "truth", pre_s=20.0)
            for g in result["groups"] for d in GROUPS[g]]
    verified = dict(zip([j["dof"] for j in jobs], run_all(step_run, jobs, args.workers, "verify", args.quiet)))
    tg = result["targets"]
    data = {"structure": result["structure"], "parm": str(parm), "targets": tg, "margin": result["margin"],
            "params": param_set(parm), "base_params": base, "install": install_hint(parm, vehicle),
            "gains": {}, "linear": {}, "nonlinear": {}}
    for group, g in result["groups"].items():
        for d in GROUPS[group]:
            data["gains"][d] = g["gains"]
            lm = g["linear"][d]
            data["linear"][d] = {k: v for k, v in lm.items() if k not in ("t", "y")}
            info = verified[d]["info"]
            data["nonlinear"][d] = dict(info, truth_end_error_m=verified[d]["truth_error"][d], meets=bool(
                info["rise_time_s"] <= tg["rise_time_s"] and info["settling_time_s"] <= tg["settling_time_s"]
                and info["steady_error_pct"] <= tg["steady_error_pct"] and info["overshoot_pct"] <= tg["overshoot_pct"]))
    _report(args.out, data, result, verified, vehicle)
    return data


def install_hint(parm: Path, vehicle: str) -> str:
    """How to fly and how to install a tuning written by `rov-lab tune` (one line)."""
    committed = f"params/tuned_{Path(vehicle).stem}.parm"
    return (f"fly it: `rov-lab step --params {parm}` (or `rov-lab all`), `rov-vehicle --params {parm}`, "
            f"`rov-gcs param load {parm}`; install it as the committed tuning: `cp {parm} {committed}`")


def _report(out, data, result, verified, vehicle) -> None:
    import matplotlib.pyplot as plt
    rep = Report(out, f"PID tuning for {vehicle} (CTL_STRUCTURE {data['structure']})", params=data["params"])
    rep.text(__doc__.split("Method", 1)[1].split("Verification")[0].join(["Method", ""]).replace("\n  ", "\n"),
             f"Tuned from: {data['base_params']['label']}. Written: `{data['parm']}` ("
             f"{'the tuned gains only' if data['base_params']['file'] is None else 'its entries with the tuned gains'}"
             f"; the nonlinear verification flies it); {data['install']}. Targets (paper section 2.3): " +
             ", ".join(f"{k} {v:g}" for k, v in data["targets"].items()) + f"; margin {data['margin']:g}.")
    rep.heading("Gains")
    rep.table(["group", "gains", "cost"], [[g, ", ".join(f"{n} = {v:g}" for n, v in r["gains"].items()),
                                            fmt(r["cost"])] for g, r in result["groups"].items()])
    keys = ("rise_time_s", "settling_time_s", "overshoot_pct", "steady_error_pct")
    rep.heading("Step figures: linear model | nonlinear plant with EKF | target")
    rows = []
    for d in data["linear"]:
        lm, nm = data["linear"][d], data["nonlinear"][d]
        rows.append([d] + [f"{fmt(lm[k])} / {fmt(nm[k])} / {fmt(data['targets'][k])}" for k in keys]
                    + [fmt(lm["crossover_rad_s"]), fmt(lm["phase_margin_deg"]), str(lm["meets"]), str(nm["meets"])])
    rep.table(["DOF", *keys, "w_c [rad/s]", "PM [deg]", "linear meets", "nonlinear meets"], rows)
    fig, axes = plt.subplots(2, 3, figsize=(11, 6), layout="constrained", sharex=True)
    for ax, d in zip(axes.flat, DOFS):
        step_band(ax, 1.0, SETTLE_PCT / 100.0, f"±{SETTLE_PCT:g} % settling band")
        for group, r in result["groups"].items():
            if d in r["linear"]:
                ax.plot(r["linear"][d]["t"], r["linear"][d]["y"], label="linear model (with limits)")
        if d in verified:
            v = verified[d]
            ax.plot(v["t"], v["y"], label="nonlinear plant, EKF in the loop")
        ax.axvline(data["targets"]["settling_time_s"], color="tab:red", ls=":", lw=1, label="settling-time target")
        size = f"{STEP_M:g} m" if DOFS.index(d) < 3 else f"{STEP_DEG:g} deg"
        ax.set_title(f"{d}: {size} step")
        ax.set_ylabel(f"{d} / step size [-]")
        ax.set_xlim(0, 15)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time from the step [s]")
    axes.flat[0].legend(loc="lower right", fontsize="small")
    rep.figure(fig, "tune_steps", "Normalised unit steps: linear model and nonlinear plant (EKF in the loop)")
    rep.write()

