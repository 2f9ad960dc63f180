"""`rov-lab linearize`: the nonlinear plant linearised at hover (paper Fig. 6), per-DOF models, controllability.

Equilibrium: at rest (nu = 0) at `depth`, level, with the trimmed wrench tau0 = g(eta0) (Fossen 2021 eq. 4.6)
that cancels W - B. Numerical Jacobian by central differences of the reference model (sim/kinetics.py,
through sim.sitl.lab.plant_derivative) in Fossen's coordinates x = [eta; nu] (12), input tau (6):
    x_dot ~ A (x - x0) + B (tau - tau0),   A = d[J(eta) nu; nu_dot] / dx,   B = d(...) / dtau.
Per-DOF model k (the paper's "other outputs at equilibrium"): states (eta_k, nu_k), input tau_k:
    A_k = [[0, 1], [-c_k, -d_k]],  B_k = [0, b_k]  ->  G_k(s) = b_k / (s^2 + d_k s + c_k)
with the thrusters' first-order lag 1 / (T s + 1) in series (sim/vehicles/*.toml time_constant_s).
Controllability: rank of the configuration matrix T (6 x n, tau = T f, paper eq. 15); the left null space of T
names the DOFs no thrust can move alone (uncontrollable) and the ones tied together (coupled), and the
Kalman rank of (A, B T) confirms which states the thrusters reach.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg
import scipy.signal

from gcs_tools.lab.report import Report
from gcs_tools.lab.paper import DOFS
from sim import load_vehicle
from sim.sitl.lab import plant_derivative, trim_wrench

_TOL = 1e-9


def linearize(vehicle="bluerov2_heavy", depth: float = 5.0, eps: float = 1e-6) -> dict:
    """A (12x12), B (12x6), x0, tau0 at hover at `depth` [m] (module docstring). vehicle: model or name."""
    model = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    x0 = np.zeros(12)
    x0[2] = depth
    tau0 = trim_wrench(model, x0[:6])

    def f(x, tau):
        return plant_derivative(model, x[:6], x[6:], tau)
    A = np.column_stack([(f(x0 + eps * e, tau0) - f(x0 - eps * e, tau0)) / (2 * eps) for e in np.eye(12)])
    B = np.column_stack([(f(x0, tau0 + eps * e) - f(x0, tau0 - eps * e)) / (2 * eps) for e in np.eye(6)])
    residual = f(x0, tau0)
    lags = [t.time_constant_s for t in model.thrusters]
    return {"model": model, "A": A, "B": B, "x0": x0, "tau0": tau0, "residual": residual,
            "thruster_lag_s": float(np.mean(lags))}


def dof_models(lin: dict) -> dict:
    """Per DOF: the 2-state model (A_k, B_k), its coefficients b, d, c, and the transfer function with and
    without the thruster lag (numerator, denominator, highest power first)."""
    A, B, T = lin["A"], lin["B"], lin["thruster_lag_s"]
    out = {}
    for k, dof in enumerate(DOFS):
        idx = [k, 6 + k]
        A_k, B_k = A[np.ix_(idx, idx)], B[idx, k:k + 1]
        num, den = scipy.signal.ss2tf(A_k, B_k, np.array([[1.0, 0.0]]), np.zeros((1, 1)))
        num = np.trim_zeros(np.where(np.abs(num[0]) < 1e-12, 0.0, num[0]), "f")
        den = np.where(np.abs(den) < 1e-12, 0.0, den)
        out[dof] = {"A": A_k, "B": B_k[:, 0], "b": float(B_k[1, 0]), "d": float(-A_k[1, 1]),
                    "c": float(-A_k[1, 0]), "num": num, "den": den,
                    "den_lag": np.polymul(den, [T, 1.0])}
    return out


def controllability(lin: dict) -> dict:
    """Rank of the configuration matrix, uncontrollable and coupled DOFs, Kalman rank of (A, B T)."""
    model = lin["model"]
    Tm = model.configuration_matrix()
    U, sv, _ = np.linalg.svd(Tm)
    rank = int(np.sum(sv > _TOL * max(1.0, sv[0])))
    null = scipy.linalg.null_space(Tm.T, rcond=_TOL).T          # rows c: c . tau = 0 for every tau = T f
    reach = np.sum(U[:, :rank] ** 2, axis=1)
    uncontrollable = [DOFS[k] for k in range(6) if reach[k] < 1e-9]
    coupled = []
    for c in null:
        c = np.where(np.abs(c) < 1e-9, 0.0, c)
        dofs = [DOFS[k] for k in np.flatnonzero(c)]
        if len(dofs) > 1:
            coupled.append({"dofs": dofs, "constraint": {DOFS[k]: float(c[k] / np.max(np.abs(c)))
                                                          for k in np.flatnonzero(c)}})
    Bf = lin["B"] @ Tm
    ctrb = np.hstack([np.linalg.matrix_power(lin["A"], i) @ Bf for i in range(12)])
    return {"rank": rank, "n_thrusters": Tm.shape[1], "uncontrollable": uncontrollable, "coupled": coupled,
            "kalman_rank": int(np.linalg.matrix_rank(ctrb, tol=1e-8 * np.max(np.abs(ctrb)))),
            "singular_values": sv.tolist()}


def _poly(p) -> str:
    n = len(p) - 1
    terms = [f"{c:.4g}" + (f" s^{n - i}" if n - i > 1 else " s" if n - i == 1 else "")
             for i, c in enumerate(p) if c != 0]
    return " + ".join(terms) if terms else "0"


def run(args) -> dict:
    lin = linearize(args.vehicle, depth=args.depth)
    models = dof_models(lin)
    ctrl = controllability(lin)
    data = {"vehicle": lin["model"].name, "depth_m": args.depth, "tau0": lin["tau0"].tolist(),
            "thruster_lag_s": lin["thruster_lag_s"], "A": lin["A"].tolist(), "B": lin["B"].tolist(),
            "dofs": {d: {"b": m["b"], "d": m["d"], "c": m["c"], "num": m["num"].tolist(), "den": m["den"].tolist(),
                         "A": m["A"].tolist(), "B": m["B"].tolist()} for d, m in models.items()},
            "controllability": ctrl}
    rep = Report(args.out, f"Linearisation of {lin['model'].name} at {args.depth:g} m (paper Fig. 6)",
                 params={"label": "none: the plant model alone, no autopilot parameters"})
    rep.text("Numerical Jacobian (central differences) of the reference model sim/kinetics.py at rest, level, "
             f"with the trimmed wrench tau0 = g(eta0) = {np.round(lin['tau0'], 4).tolist()} [N, N m]. "
             f"Equilibrium residual |x_dot| = {np.max(np.abs(lin['residual'])):.2e}. Thruster lag "
             f"T = {lin['thruster_lag_s']:g} s in series with each G_k.")
    rep.heading("Per-DOF models: x_dot = A_k x + B_k tau_k, G_k(s) = eta_k(s) / tau_k(s)")
    rep.table(["DOF", "A_k", "B_k", "G_k(s) (without lag)", "poles"],
              [[d, np.round(m["A"], 4).tolist(), np.round(m["B"], 4).tolist(),
                f"({_poly(m['num'])}) / ({_poly(m['den'])})",
                ", ".join(f"{p:.3g}" for p in np.roots(m["den"]))] for d, m in models.items()])
    rep.heading("Controllability")
    rep.text(f"Configuration matrix: {ctrl['n_thrusters']} thrusters, rank {ctrl['rank']} of 6; "
             f"Kalman rank of (A, B T): {ctrl['kalman_rank']} of 12.",
             f"Uncontrollable DOFs: {', '.join(ctrl['uncontrollable']) or 'none'}.",
             "Coupled DOFs (every achievable wrench satisfies the constraint c . tau = 0): "
             + ("; ".join(f"{' & '.join(c['dofs'])}: " + " + ".join(f"{v:.3g} tau_{k}" for k, v in
                                                                 c["constraint"].items()) + " = 0"
                          for c in ctrl["coupled"]) or "none") + ".")
    fig, ax = scipy_bode(models)
    rep.figure(fig, "bode", "Bode magnitude of each DOF's G_k(s) with the thruster lag")
    rep.write()
    return data


def scipy_bode(models: dict):
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
    w = np.logspace(-2, 3, 300)
    words = {"x": "x surge [m/N]", "y": "y sway [m/N]", "z": "z heave [m/N]", "roll": "roll [rad/(N m)]",
             "pitch": "pitch [rad/(N m)]", "yaw": "yaw [rad/(N m)]"}
    for d, m in models.items():
        _, h = scipy.signal.freqs(m["num"], m["den_lag"], worN=w)
        ax.loglog(w, np.abs(h), label=words.get(d, d))
    ax.set_xlabel("frequency [rad/s]")
    ax.set_ylabel("|G(jw)| [m/N or rad/(N m)]")
    ax.set_title("Bode magnitude of each DOF's G_k(s), thruster lag included")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    return fig, ax
