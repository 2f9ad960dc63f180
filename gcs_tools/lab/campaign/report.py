"""The campaign's report (`--out DIR/report.md` + PNG): the distribution of every metric (histogram and empirical
CDF, the paper's targets drawn), success rate and metric quantiles against each factor that varies, the worst
runs with the command that replays each, and the failures with their traceback summaries."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from gcs_tools.lab.campaign.runs import METRICS
from gcs_tools.lab.paper import HELIX_STD_M, TARGETS, fmt
from gcs_tools.lab.report import Report

NUMERIC = [m for m in METRICS if m not in ("success", "status", "error")]
KEY_METRIC = {"step": "settling_time_s", "setpoint": "steady_error_pct"}      # the others: rms_path_error_m
WORST = 5


def _targets(metric: str, experiment: str) -> list[tuple[float, str]]:
    if metric in TARGETS:
        return [(TARGETS[metric], f"paper target {TARGETS[metric]:g}")]
    if experiment == "helix" and metric in ("rms_path_error_m", "max_path_error_m"):
        return [(HELIX_STD_M["x"], f"paper helix std x {HELIX_STD_M['x']:g} m")]
    return []


def _finite(values) -> np.ndarray:
    a = np.array([np.nan if v is None else v for v in values], dtype=float)
    return a[np.isfinite(a)]


def _grid(n: int):
    import matplotlib.pyplot as plt
    cols = min(3, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.8 * cols, 2.9 * rows), squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, axes.flat


def histogram(ax, v: np.ndarray) -> None:
    """A metric's histogram on ax: a bar per whole number for a count (failsafes fired: a bar from -0.5 to 0.5 and
    ticks at -0.4 read as fractional failsafes), else up to 30 bins."""
    if np.all(v == np.round(v)):
        lo, hi = v.min(), v.max()
        ax.hist(v, bins=np.arange(lo - 0.5, hi + 1.5), rwidth=0.8)
        ax.set_xlim(lo - 1, hi + 1)
        if hi - lo <= 10:                   # every whole number (MaxNLocator falls back to fractions on a narrow range)
            ax.set_xticks(np.arange(lo, hi + 1))
        else:
            from matplotlib.ticker import MaxNLocator
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    else:
        ax.hist(v, bins=min(30, max(5, len(v) // 3)))


def _distributions(rep: Report, cols: dict, experiment: str) -> None:
    shown = [m for m in NUMERIC if len(_finite(cols[m]))]
    if not shown:
        return
    for kind in ("hist", "ecdf"):
        fig, axes = _grid(len(shown))
        for ax, m in zip(axes, shown):
            v = _finite(cols[m])
            if kind == "hist":
                histogram(ax, v)
                ax.set_ylabel("runs")
            else:
                ax.step(np.sort(v), np.arange(1, len(v) + 1) / len(v), where="post")
                ax.set_ylabel("fraction of runs <=")
            for x, label in _targets(m, experiment):
                ax.axvline(x, color="r", ls="--", lw=1, label=label)
                ax.legend(fontsize=7)
            ax.set_xlabel(m)
            ax.grid(alpha=0.3)
        fig.tight_layout()
        rep.figure(fig, f"metrics_{kind}", "Every metric over the finite values of all runs: "
                   + ("histograms" if kind == "hist" else "empirical CDFs") + " (red: the paper's targets)")


def _bins(x: list):
    """Groups of row indices for a factor's values: each value (<= 8 distinct) or 8 quantile bins."""
    values = sorted(set(x), key=lambda v: (isinstance(v, str), v))
    if len(values) <= 8 or isinstance(values[0], str):
        return [(str(v) if isinstance(v, str) else fmt(v), [i for i, xi in enumerate(x) if xi == v]) for v in values]
    a = np.asarray(x, dtype=float)
    edges = np.unique(np.quantile(a, np.linspace(0, 1, 9)))
    idx = np.clip(np.searchsorted(edges, a, side="right") - 1, 0, len(edges) - 2)
    return [(f"{fmt(edges[b])}..{fmt(edges[b + 1])}", list(np.nonzero(idx == b)[0])) for b in range(len(edges) - 1)
            if np.any(idx == b)]


def _factors(rep: Report, cols: dict, varied: list[str], key: str, experiment: str) -> None:
    import matplotlib.pyplot as plt
    rep.heading(f"Against each factor: success rate and {key} quantiles")
    success = np.array(cols["success"], dtype=bool)
    metric = np.array([np.nan if v is None else v for v in cols[key]], dtype=float)
    for name in varied:
        groups = _bins(cols[name])
        labels = [g[0] for g in groups]
        rate = [100.0 * success[idx].mean() for _, idx in groups]
        with np.errstate(invalid="ignore"):          # inf (never settled) is a value: its quantiles are inf
            q = np.array([np.nanquantile(metric[idx], [0.1, 0.5, 0.9]) if np.isfinite(metric[idx]).any()
                          else [np.nan] * 3 for _, idx in groups])
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.2))
        pos = np.arange(len(groups))
        a1.bar(pos, rate)
        a1.set_ylabel("success %")
        a1.set_ylim(0, 105)
        a2.plot(pos, q[:, 1], "o-", label="median")
        a2.fill_between(pos, q[:, 0], q[:, 2], alpha=0.3, label="10-90 %")
        for x, label in _targets(key, experiment):
            a2.axhline(x, color="r", ls="--", lw=1, label=label)
        a2.set_ylabel(key)
        a2.legend(fontsize=7)
        for ax in (a1, a2):
            ax.set_xticks(pos, labels, rotation=30, fontsize=7)
            ax.set_xlabel(name)
            ax.grid(alpha=0.3)
        rep.table([name, "runs", "success %", f"{key} p10", "p50", "p90"],
                  [[lab, len(idx), fmt(r), fmt(a), fmt(b), fmt(c)]
                   for (lab, idx), r, (a, b, c) in zip(groups, rate, q)])
        rep.figure(fig, f"factor_{name.replace('.', '_')}", f"Success rate and {key} against {name}")


def write(out: str | Path, spec, table, results_folder: str | Path) -> Path:
    """Write <out>/report.md for the campaign `spec` from its results table (pyarrow)."""
    cols = table.to_pydict()
    n = table.num_rows
    rep = Report(out, f"Campaign {spec.name}: {spec.experiment}, {n} runs")
    ok = sum(s == "ok" for s in cols["status"])
    success = sum(bool(s) for s in cols["success"])
    key = KEY_METRIC.get(spec.experiment, "rms_path_error_m")
    varied = [f.key for f in spec.factors if f.kind != "fixed"]
    if spec.seeds[1] > spec.seeds[0]:
        varied.append("seed")
    rep.text(f"Spec `{spec.path}`: experiment `{spec.experiment}`, "
             + (f"{spec.samples} samples" if spec.samples else "the full grid")
             + f" x seeds {spec.seeds[0]}..{spec.seeds[1]}, vehicle `{spec.vehicle}`. Results (Parquet): "
             f"`{results_folder}`. Varied: {', '.join(varied) or 'nothing (seeds only)'}.",
             f"**{n} runs: {ok} completed, {n - ok} failed; success {success} ({100.0 * success / max(n, 1):.1f} %).** "
             "Success: step, the paper's four targets met; setpoint, steady error <= 5 %; helix and mission, "
             "complete with no failsafe and the max path error within max_error_m; depth hold, the depth error "
             "within max_error_m.")
    rep.table(["metric", "runs with a value", "min", "p10", "median", "p90", "max"],
              [[m, len(v), *(fmt(x) for x in np.quantile(v, [0, 0.1, 0.5, 0.9, 1.0]))] if len(v) else [m, 0] + ["-"] * 5
               for m in NUMERIC for v in [_finite(cols[m])]])
    _distributions(rep, cols, spec.experiment)
    if varied:
        _factors(rep, cols, varied, key, spec.experiment)
    rep.heading(f"The worst {WORST} runs (failed first, then by {key})")
    score = [(-1 if cols["status"][i] != "ok" else 0, -(cols[key][i] if cols[key][i] is not None and not
              math.isnan(cols[key][i]) else math.inf), i) for i in range(n)]
    worst = [i for _, _, i in sorted(score)[:WORST]]
    rep.table(["run", "seed", key, "success", "replay"],
              [[cols["run"][i], cols["seed"][i], fmt(cols[key][i]), cols["success"][i],
                f"`rov-lab campaign replay {results_folder} {cols['run'][i]}`"] for i in worst])
    failed = [i for i in range(n) if cols["status"][i] != "ok"]
    if failed:
        rep.heading("Failed runs")
        rep.table(["run", "error"], [[cols["run"][i], cols["error"][i].replace("|", "/")] for i in failed[:20]])
    return rep.write()


def write_replay(out: str | Path, stored: dict, again: dict, diff: list[str]) -> Path:
    """The replay's report: the stored and replayed metrics side by side and the run's time series."""
    import matplotlib.pyplot as plt
    rep = Report(out, f"Replay of run {stored['run']} ({stored['campaign.experiment']}, seed {stored['seed']})")
    rep.text("Identical to the stored row, bit for bit." if not diff else f"**Differs** in {', '.join(diff)}.")
    rep.table(["metric", "stored", "replayed"], [[k, repr(stored[k]), repr(again[k])] for k in METRICS])
    rep.table(["input", "value"], [[k, repr(v)] for k, v in stored.items() if k not in METRICS])
    tr = again.get("trace")
    if tr is not None and "y" in tr:
        fig, ax = plt.subplots(figsize=(7, 3.2))
        ax.plot(tr["t"], tr["y"], label=f"{tr['dof']} (true)")
        ax.axhline(tr["target"], color="k", lw=0.7, label="target")
        ax.set_xlabel("t [s]")
        ax.legend()
        ax.grid(alpha=0.3)
        rep.figure(fig, "replay_step", "The step response of the run")
    elif tr is not None:
        err = tr["pos"] - tr["ref"]
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.5))
        a1.plot(tr["ref"][:, 1], tr["ref"][:, 0], "k--", lw=1, label="reference")
        a1.plot(tr["pos"][:, 1], tr["pos"][:, 0], lw=1, label="vehicle (true)")
        a1.set_xlabel("east [m]")
        a1.set_ylabel("north [m]")
        a1.axis("equal")
        a1.legend()
        for k, axis in enumerate("xyz"):
            a2.plot(tr["t"], err[:, k], label=f"{axis} error")
        a2.set_xlabel("t [s]")
        a2.set_ylabel("true - reference [m]")
        a2.legend()
        for ax in (a1, a2):
            ax.grid(alpha=0.3)
        rep.figure(fig, "replay_path", "The run's path and its error against the autopilot's reference")
    return rep.write()
