"""`rov-lab campaign`: many seeded runs from one spec file, on Dask (docs/campaigns.md).

    rov-lab campaign SPEC.toml [--out DIR] [--results DIR] [--workers N | --scheduler tcp://HOST:8786] [--resume]
    rov-lab campaign replay RESULTS ROW [--out DIR]
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from gcs_tools.lab.campaign import report, results, runs, spec
from gcs_tools.lab.campaign.engine import Engine, local_cores

REPLAY = "replay"


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="rov-lab campaign", description=__doc__.split("\n")[0])
    ap.add_argument("spec", help="campaign spec (TOML)")
    ap.add_argument("--out", default=None, help="report folder (default lab_reports/campaign_<name>)")
    ap.add_argument("--results", default=None, help="results folder (default OUT/results)")
    ap.add_argument("--workers", type=int, default=None, help=f"local worker processes (default {local_cores()})")
    ap.add_argument("--scheduler", default=None, help="a Dask scheduler's address, tcp://HOST:8786 (or tls://)")
    ap.add_argument("--resume", action="store_true", help="run only the runs the results folder lacks")
    ap.add_argument("--dashboard", action="store_true", help="serve the Dask dashboard on 127.0.0.1 (local)")
    ap.add_argument("--flush-s", type=float, default=2.0, help="write finished rows at least this often [s]")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap


def replay_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="rov-lab campaign replay", description="rerun one row of a campaign")
    ap.add_argument("results", help="the campaign's results folder (or a .parquet file)")
    ap.add_argument("row", type=int, help="the run index (column run)")
    ap.add_argument("--out", default=None, help="report folder (default lab_reports/replay_<row>)")
    return ap


def replay_command(results_path: str | Path, run: int) -> str:
    return f"rov-lab campaign replay {results_path} {run}"


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def replay(args) -> int:
    stored = results.row(args.results, args.row)
    inputs = {k: v for k, v in stored.items() if k not in runs.METRICS}
    again = runs.run(inputs, trace=True)
    diff = [k for k in runs.METRICS if not _same(stored[k], again[k])]
    out = Path(args.out or f"lab_reports/replay_{args.row}")
    path = report.write_replay(out, stored, again, diff)
    for k in runs.METRICS:
        if k != "error" or stored[k]:
            print(f"  {k:18s} {stored[k]!r:>24}  {'' if k not in diff else 'replayed ' + repr(again[k])}")
    if diff:
        print(f"replay of run {args.row}: DIFFERS in {', '.join(diff)}; report in {path}", file=sys.stderr)
        return 1
    print(f"replay of run {args.row}: identical to the stored row, bit for bit; report in {path}")
    return 0


def _run(args, sp, todo, all_runs, store, bar) -> int:
    """The runs in todo on the engine, each row stored as it finishes; returns how many failed."""
    failed = 0
    if not todo:
        return 0
    with Engine(workers=args.workers, scheduler=args.scheduler, dashboard=args.dashboard) as engine:
        if bar is not None:
            where = args.scheduler or f"local cluster, {engine.nthreads()} workers"
            bar.write(f"campaign {sp.name}: {len(todo)} of {len(all_runs)} runs on {where}"
                      + (f", dashboard {engine.dashboard_link}" if engine.dashboard_link else ""))
        for i, ok, value in engine.map_unordered(runs.run, todo, keys=[f"run-{r['run']}" for r in todo]):
            if ok:
                row = value
            else:                                       # the run killed its workers (KilledWorker) or was lost
                row = dict(todo[i], **runs.empty_metrics())
                row["error"] = f"{type(value).__name__}: {value}"[:500]
            failed += row["status"] != "ok"
            store.add(row)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(failed=failed, refresh=False)
    return failed


def run_campaign(args) -> int:
    sp = spec.load(args.spec)                          # every check before any run starts
    all_runs = sp.runs()
    out = Path(args.out or f"lab_reports/campaign_{sp.name}")
    folder = Path(args.results) if args.results else out / "results"
    store = results.ResultStore(folder, Path(args.spec).read_text(), resume=args.resume, flush_s=args.flush_s)
    done = store.done() if args.resume else set()
    todo = [r for r in all_runs if r["run"] not in done]
    t0 = time.perf_counter()
    bar = None
    if not args.quiet:
        from tqdm import tqdm
        bar = tqdm(total=len(all_runs), initial=len(all_runs) - len(todo), unit="run", desc=f"campaign {sp.name}",
                   smoothing=0.1)
    try:
        failed = _run(args, sp, todo, all_runs, store, bar)
    finally:                                            # a stopped campaign keeps what finished
        store.flush()
        if bar is not None:
            bar.close()
    final = store.compact()
    table = results.load(final)
    path = report.write(out, sp, table, folder)
    print(f"rov-lab campaign {sp.name}: {len(todo)} runs in {time.perf_counter() - t0:.1f} s ({failed} failed), "
          f"{table.num_rows} rows in {final}; report in {path}")
    return 0


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        if argv[:1] == [REPLAY]:
            return replay(replay_parser().parse_args(argv[1:]))
        args = parser().parse_args(argv)
        if args.workers is not None and args.workers < 1:
            print("rov-lab campaign: --workers must be >= 1", file=sys.stderr)
            return 2
        return run_campaign(args)
    except (spec.SpecError, results.ResultsError, OSError) as e:
        print(f"rov-lab campaign: {e}", file=sys.stderr)
        return 1
