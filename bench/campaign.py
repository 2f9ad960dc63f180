"""Campaign engine figures: runs per minute of a helix and a step campaign on 1 and 2 local Dask workers (scaling
efficiency), the engine's overhead per run against calling the experiment in this process, and a projection of
the wall time of 1,000 and 100,000 helix runs on 1, 10 and 100 machines of this size.

    .venv/bin/python bench/campaign.py [--repeats 3] [--helix-runs 16] [--step-runs 48] [--pairs 7]

Each rate is the minimum over the repeats (the machine is shared: the minimum is the least disturbed). The
overhead per run is the median of paired repeats instead (paired_overhead): the same runs called directly and on
1 worker back to back, whose ratio is steadier than a ratio of two minima taken minutes apart. The
clusters are started and warmed (one run per worker) before the clock starts: these are steady-state rates.
The three ways (direct, 1 worker, 2 workers) are interleaved in each repeat so they meet the same load, and only
one cluster is alive at a time (an idle cluster's scheduler and workers would take their share of the cores).
Besides wall time, the engine's own CPU time per run: every CPU second of the scheduler + client + nannies'
process and of the workers, minus the runs' own (their threads' CPU time), which load inflates much less than
wall time. The load average is printed at the start and the end. Runs are the campaign's own (gcs_tools/lab/campaign/runs.py)
with the EKF in the loop: a helix of 0.1 turn (13 s of flight after 5 s of alignment and the approach) and a
5 s step in z; the projection uses a default helix (1 turn, 127 s of flight) timed in this process.
"""
from __future__ import annotations

import argparse
import os
import statistics
import threading
import time

import psutil

from gcs_tools.lab.campaign import runs, spec
from gcs_tools.lab.campaign.engine import Engine, local_cores

HELIX = """[campaign]
experiment = "helix"
samples = {n}
[experiment]
turns = {turns}
[water]
current_speed = {{ uniform = [0.0, 0.15] }}
current_direction_deg = {{ uniform = [0.0, 360.0] }}
[vehicle]
mass = {{ normal = [1.0, 0.05] }}
"""
STEP = """[campaign]
experiment = "step"
samples = {n}
[experiment]
dof = "z"
seconds = 5.0
pre_s = 1.0
[water]
current_speed = {{ uniform = [0.0, 0.2] }}
[vehicle]
thrust = {{ uniform = [0.8, 1.0] }}
"""


def direct(jobs) -> float:
    """Seconds per run, the runs called one after the other in this process."""
    t = time.perf_counter()
    for j in jobs:
        assert runs.run(j)["status"] == "ok"
    return (time.perf_counter() - t) / len(jobs)


def _voluntary_switches() -> int:
    """This thread's voluntary context switches so far: each is a wait, here for the interpreter lock that
    another thread of the process (a Dask worker's event loop) holds."""
    with open(f"/proc/self/task/{threading.get_native_id()}/status") as f:
        return next(int(line.split(":")[1]) for line in f if line.startswith("voluntary_ctxt_switches"))


def _run_cpu(job) -> tuple[float, int]:
    """One campaign run on a worker; returns the CPU time of the thread that ran it (s) and how many times it
    waited (voluntary context switches)."""
    waits, start = _voluntary_switches(), time.thread_time()
    row = runs.run(job)
    assert row["status"] == "ok", row
    return time.thread_time() - start, _voluntary_switches() - waits


def _cpu_s(p: psutil.Process) -> float:
    t = p.cpu_times()
    return t.user + t.system


def _busy_cores_s() -> float:
    """CPU seconds the whole machine has spent busy since boot, all processes (/proc/stat)."""
    with open("/proc/stat") as f:
        fields = [int(x) for x in f.readline().split()[1:]]
    user, nice, system, idle, iowait, irq, softirq, steal = fields[:8]
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def on_engine(engine: Engine, jobs, window: int | None = None) -> tuple[float, float, float, float, float]:
    """(wall seconds for all jobs on the engine, the engine's own CPU seconds per run, of which in the workers,
    the cores the machine's other processes used meanwhile, the runs' waits per CPU second of them). The
    engine's CPU: this process (the local
    cluster's scheduler, the nannies and the client live in it) and the workers, less the runs' own (their
    threads' CPU time); in the workers, what their other threads (the event loop) took beside the runs.
    window: map_unordered's (default its own)."""
    procs = [psutil.Process(), *(psutil.Process(pid) for pid in engine.client.run(os.getpid).values())]
    cpu0, busy0 = sum(_cpu_s(p) for p in procs), _busy_cores_s()
    workers0 = sum(_cpu_s(p) for p in procs[1:])
    t = time.perf_counter()
    ran = waits = 0.0
    for _, ok, value in engine.map_unordered(_run_cpu, jobs, window=window,
                                             keys=[f"bench-{time.time_ns()}-{i}" for i in range(len(jobs))]):
        assert ok, value
        ran, waits = ran + value[0], waits + value[1]
    wall = time.perf_counter() - t
    ours = sum(_cpu_s(p) for p in procs) - cpu0
    in_workers = sum(_cpu_s(p) for p in procs[1:]) - workers0 - ran
    return (wall, (ours - ran) / len(jobs), in_workers / len(jobs), max(0.0, _busy_cores_s() - busy0 - ours) / wall,
            waits / ran)


def paired_overhead(cases: dict, pairs: int) -> dict[str, list[float]]:
    """The engine's overhead per run on 1 worker, paired: each campaign's runs called directly and then on the
    engine (the order alternating from pair to pair, so a drift of the machine's speed favours neither), `pairs`
    times; per pair, engine wall / direct wall - 1. The same runs, seconds apart: the run-to-run noise of this
    machine (+-5-10 % for a 4 s batch of runs, quiet) cancels in the median of the pairs, where the minimum of
    one way against the minimum of the other (the table's runs/min) does not."""
    out: dict[str, list[float]] = {name: [] for name in cases}
    with Engine(workers=1) as engine:
        on_engine(engine, [next(iter(cases.values()))[0]])           # warm the worker
        for k in range(pairs):
            for name, jobs in cases.items():
                if k % 2:
                    wall = on_engine(engine, jobs)[0]
                    direct_s = direct(jobs) * len(jobs)
                else:
                    direct_s = direct(jobs) * len(jobs)
                    wall = on_engine(engine, jobs)[0]
                out[name].append(wall / direct_s - 1.0)
    return out


def _noop(x):
    return x


def _noop_s(engine: Engine, n: int) -> float:
    """Seconds per task of n no-op tasks through the engine, one per task (submit, run, result): its own cost
    per task."""
    t = time.perf_counter()
    for _ in engine.map_unordered(_noop, list(range(n)), keys=[f"noop-{time.time_ns()}-{i}" for i in range(n)],
                                  max_batch=1):
        pass
    return (time.perf_counter() - t) / n


def _busy(ms: float) -> float:
    """A synthetic run: ms of one core's time."""
    end = time.perf_counter() + ms / 1000
    while time.perf_counter() < end:
        pass
    return ms


def batching(engine: Engine, repeats: int) -> list[str]:
    """The engine's efficiency on short synthetic runs with one run per task against its batches (the lines of
    a table)."""
    lines = [f"\nshort runs on {engine.nthreads()} workers, batches of about {Engine.TASK_S} s (efficiency = the "
             "runs' own CPU time / (workers x wall time); minimum wall of the repeats):",
             "\n| run | runs | one run per task | batched |", "|---|---|---|---|"]
    for ms in (5, 20, 90):
        n = int(6000 / ms)
        cells = []
        for max_batch in (1, Engine.MAX_BATCH):
            wall = min(_timed(engine, [ms] * n, max_batch) for _ in range(repeats))
            cells.append(f"{100 * n * ms / 1000 / (engine.nthreads() * wall):.0f} %")
        lines.append(f"| {ms} ms | {n} | " + " | ".join(cells) + " |")
    return lines


def _timed(engine: Engine, items, max_batch: int) -> float:
    t = time.perf_counter()
    for _ in engine.map_unordered(_busy, items, keys=[f"busy-{time.time_ns()}-{i}" for i in range(len(items))],
                                  max_batch=max_batch):
        pass
    return time.perf_counter() - t


def _pool_wall(jobs, processes: int) -> float:
    """Wall seconds for the jobs on a bare multiprocessing pool (forkserver, one run per task): the ceiling
    a pool without any scheduler reaches on this machine, for comparison only."""
    import multiprocessing
    with multiprocessing.get_context("forkserver").Pool(processes) as pool:
        list(pool.imap_unordered(runs.run, jobs[:processes]))            # warm: the modules imported
        t = time.perf_counter()
        for row in pool.imap_unordered(runs.run, jobs):
            assert row["status"] == "ok"
        return time.perf_counter() - t


def settings(jobs, repeats: int) -> list[str]:
    """The step campaign with Dask's default settings against the engine's own (LOCAL_CONFIG, TASK_S, the
    window), and a bare pool, interleaved in each repeat (the lines of a table)."""
    from gcs_tools.lab.campaign import engine as engine_module
    ours = (engine_module.LOCAL_CONFIG, Engine.TASK_S, None)
    ways = {"Dask's defaults, batches of 0.5 s, 3 tasks per worker": ({}, 0.5, 3),
            "the engine's settings (engine.LOCAL_CONFIG), 1 s, 2 per worker": ours}
    got = {(way, w): [] for way in [*ways, "bare multiprocessing pool (forkserver)"] for w in (1, 2)}
    try:
        for _ in range(repeats):
            for way, (config, task_s, per_worker) in ways.items():
                engine_module.LOCAL_CONFIG, Engine.TASK_S = config, task_s
                for w in (1, 2):
                    with Engine(workers=w) as engine:
                        on_engine(engine, jobs[:w])
                        t, cpu, in_workers, _, waits = on_engine(engine, jobs, per_worker and per_worker * w)
                        got[way, w].append((t, cpu, in_workers, waits))
            for w in (1, 2):
                got["bare multiprocessing pool (forkserver)", w].append((_pool_wall(jobs, w), *[float("nan")] * 3))
    finally:
        engine_module.LOCAL_CONFIG, Engine.TASK_S = ours[0], ours[1]
    n = len(jobs)
    lines = [f"\nstep campaign ({n} runs): Dask's settings against the engine's, and a bare pool (minimum wall of "
             f"{repeats}; engine CPU per run in the scheduler's process + workers, of it in the workers):",
             "\n| way | 1 worker runs/min | 2 workers runs/min | scaling efficiency | engine CPU per run, 1 / 2 workers | "
             "a run's waits per CPU s, 1 / 2 workers |", "|---|---|---|---|---|---|"]
    for way in dict.fromkeys(k for k, _ in got):
        best = {w: min(got[way, w]) for w in (1, 2)}
        r1, r2 = 60 * n / best[1][0], 60 * n / best[2][0]
        dask = best[1][1] == best[1][1]                       # not NaN: measured on the engine
        cpu = " / ".join(f"{1000 * best[w][1]:.1f} ({1000 * best[w][2]:.1f})" for w in (1, 2)) + " ms" if dask else "-"
        waits = " / ".join(f"{best[w][3]:.0f}" for w in (1, 2)) if dask else "-"
        lines.append(f"| {way} | {r1:.0f} | {r2:.0f} | {100 * r2 / (2 * r1):.0f} % | {cpu} | {waits} |")
    return lines


def _load() -> str:
    return " ".join(open("/proc/loadavg").read().split()[:3])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--helix-runs", type=int, default=16)
    ap.add_argument("--step-runs", type=int, default=48)
    ap.add_argument("--pairs", type=int, default=7, help="paired direct/engine repeats for the overhead")
    a = ap.parse_args()
    cases = {"helix": spec.parse(HELIX.format(n=a.helix_runs, turns=0.1)).runs(),
             "step": spec.parse(STEP.format(n=a.step_runs)).runs()}
    print(f"machine: {local_cores()} cores, shared with other engineers' work (figures: minimum of {a.repeats}); "
          f"load average at the start {_load()}")
    runs.run(cases["helix"][0])                           # numba kernels compiled / loaded once
    per_run = {name: [] for name in cases}
    wall = {(name, w): [] for name in cases for w in (1, 2)}
    engine_cpu = {(name, w): [] for name in cases for w in (1, 2)}
    worker_cpu = {(name, w): [] for name in cases for w in (1, 2)}
    others = {(name, w): [] for name in cases for w in (1, 2)}
    # interleaved, so that the three ways meet the same load from the machine's other users
    for _ in range(a.repeats):
        for name, jobs in cases.items():
            per_run[name].append(direct(jobs))
        for w in (1, 2):
            with Engine(workers=w) as engine:
                on_engine(engine, [cases["helix"][0]] * w)         # warm every worker
                for name, jobs in cases.items():
                    t, c, cw, o, _ = on_engine(engine, jobs)
                    wall[name, w].append(t)
                    engine_cpu[name, w].append(c)
                    worker_cpu[name, w].append(cw)
                    others[name, w].append(o)
    paired = paired_overhead(cases, a.pairs)
    with Engine(workers=1) as one:
        noop = min(_noop_s(one, 200) for _ in range(a.repeats))
    with Engine(workers=2) as two:
        short = batching(two, a.repeats)
    short += settings(cases["step"], a.repeats)
    per_run = {k: min(v) for k, v in per_run.items()}
    others = {k: v[wall[k].index(min(wall[k]))] for k, v in others.items()}       # during the fastest repeat
    wall = {k: min(v) for k, v in wall.items()}
    engine_cpu = {k: min(v) for k, v in engine_cpu.items()}
    worker_cpu = {k: min(v) for k, v in worker_cpu.items()}
    print("\n| campaign | runs | direct s/run | 1 worker runs/min | 2 workers runs/min | scaling efficiency | "
          f"engine overhead per run, 1 worker (median of {a.pairs} pairs; quartiles) | engine CPU per run, 1 / 2 workers "
          "(in the workers) | other processes (1 / 2 workers) |")
    print("|---|---|---|---|---|---|---|---|---|")
    goals = []
    for name, jobs in cases.items():
        n = len(jobs)
        r1, r2 = 60 * n / wall[name, 1], 60 * n / wall[name, 2]
        overhead = statistics.median(paired[name])
        q1, _, q3 = statistics.quantiles(paired[name], n=4) if len(paired[name]) > 1 else [overhead] * 3
        scaling = r2 / (2 * r1)
        print(f"| {name} | {n} | {per_run[name]:.3f} | {r1:.1f} | {r2:.1f} | {100 * scaling:.0f} % | "
              f"{100 * overhead:+.1f} % ({1000 * overhead * per_run[name]:+.0f} ms; {100 * q1:+.1f} .. {100 * q3:+.1f} %) | "
              f"{1000 * engine_cpu[name, 1]:.1f} / {1000 * engine_cpu[name, 2]:.1f} ms "
              f"({100 * engine_cpu[name, 1] / per_run[name]:.1f} / {100 * engine_cpu[name, 2] / per_run[name]:.1f} %; "
              f"{1000 * worker_cpu[name, 1]:.1f} / {1000 * worker_cpu[name, 2]:.1f} ms) | "
              f"{others[name, 1]:.2f} / {others[name, 2]:.2f} cores |")
        goals.append(f"GOAL {name}: scaling efficiency on 2 workers {100 * scaling:.0f} % (goal >= 85 %): "
                     f"{'MET' if scaling >= 0.85 else 'NOT MET'}; engine overhead per run {100 * overhead:+.1f} % "
                     f"(median of {len(paired[name])} pairs, each pair "
                     f"{' '.join(f'{100 * x:+.1f}' for x in paired[name])} %; goal < 5 %): "
                     f"{'MET' if overhead < 0.05 else 'NOT MET'} (other processes used {others[name, 1]:.2f} / "
                     f"{others[name, 2]:.2f} cores meanwhile, 1 / 2 workers: above ~0.1 the machine was not quiet)")
    print("\n" + "\n".join(goals))
    print(f"load average at the end of the campaigns {_load()}")
    print(f"\nengine round trip of one task (a no-op, 1 worker): {1000 * noop:.1f} ms; against a run called "
          "directly: " + ", ".join(f"{name} {100 * noop / per_run[name]:.1f} %" for name in cases))
    full = spec.parse(HELIX.format(n=1, turns=1.0)).runs()[0]
    cost = min(direct([full]) for _ in range(max(1, a.repeats - 1)))
    measured = min(1.0, wall["helix", 1] / (2 * wall["helix", 2]))
    cores = local_cores()
    run_s = cost + noop                                   # a run plus the engine's own round trip
    print(f"\nprojection: a default helix run (1 turn) costs {cost:.2f} s of one core here, plus {1000 * noop:.0f} ms "
          f"of engine; {cores} cores a machine, at the measured {100 * measured:.0f} % scaling efficiency and at "
          "100 % (a machine to itself: each worker process has its core)")
    print("\n| helix runs | efficiency | 1 machine | 10 machines | 100 machines |")
    print("|---|---|---|---|---|")
    for n in (1_000, 100_000):
        for eff in (measured, 1.0):
            cells = [_duration(n * run_s / (cores * m * eff)) for m in (1, 10, 100)]
            print(f"| {n:,} | {100 * eff:.0f} % | " + " | ".join(cells) + " |")
    print("\n".join(short))
    print(f"\nload average at the end {_load()}")


def _duration(s: float) -> str:
    return f"{s / 3600:.1f} h" if s >= 3600 else f"{s / 60:.1f} min" if s >= 60 else f"{s:.0f} s"


if __name__ == "__main__":
    main()
