"""The lab's one engine for independent runs: Dask distributed (docs/campaigns.md).

Default: an embedded LocalCluster, one worker process per core (or `workers`), one thread each, its scheduler
and workers bound to 127.0.0.1, the dashboard off; started and closed here. `scheduler="tcp://HOST:8786"`
(or tls://) sends the same work to a real cluster of `dask scheduler` and `dask worker` processes instead.
Dask reschedules the runs of a worker that dies on the others; a run that keeps killing its workers comes back
as distributed.KilledWorker after `distributed.scheduler.allowed-failures` attempts. Results are handed back as
they complete, with their index: callers that need an order sort by it, so nothing depends on which worker ran
what or when.
"""
from __future__ import annotations

import logging
import multiprocessing
import os
from collections.abc import Callable, Iterable, Iterator, Sequence

# Imported once by the fork server the local workers are forked from (numpy, the plant's and autopilot's
# compiled kernels, the experiments), so a worker starts in well under a second.
WORKER_PRELOAD = ("numpy", "distributed", "gcs_tools.lab.campaign.runs")

# Dask settings of the embedded cluster only (a real cluster keeps its own). Its defaults suit interactive
# work on many cores; here every worker thread runs a CPU-bound run and the scheduler and the client share the
# same cores, so whatever wakes a worker's event loop takes the GIL from the run. Measured (bench/campaign.py,
# docs/campaigns.md): the statistical profiler samples the running thread's stack every 10 ms (it feeds only
# the dashboard's profile page); the event-loop tick every 20 ms; the system monitors (psutil) every 0.5 s;
# the memory monitors of each worker and its nanny every 0.1 s.
LOCAL_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "200ms",                 # the blocked-loop warning still fires at 3 s
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.admin.system-monitor.disk": False,
    "distributed.worker.memory.monitor-interval": "500ms",      # the nanny still restarts a worker at 95 %
}


def local_cores() -> int:
    """The cores this process may use (the default number of local workers)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                      # not Linux
        return os.cpu_count() or 1


class Engine:
    """`with Engine(workers=2) as e: for i, ok, value in e.map_unordered(fn, items): ...`

    workers: local worker processes (default: one per core); scheduler: a running scheduler's address (then
    workers is ignored: the cluster has its own); dashboard: serve the Dask dashboard on 127.0.0.1 (a free
    port, printed) for the local cluster."""

    TASK_S = 1.0        # target worker time of one batch of short runs, s (map_unordered)
    MAX_BATCH = 64      # runs in one task at most

    def __init__(self, workers: int | None = None, scheduler: str | None = None, dashboard: bool = False) -> None:
        if workers is not None and (not isinstance(workers, int) or workers < 1):
            raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
        self.workers, self.scheduler, self.dashboard = workers, scheduler, dashboard
        self.cluster = self.client = None

    def __enter__(self) -> Engine:
        import dask
        from distributed import Client, LocalCluster
        if self.scheduler:
            self.client = Client(self.scheduler, timeout="20s")
        else:
            # forkserver, not fork or spawn, where there is one. fork copies this process while its threads (the
            # client's event loop, Zenoh's runtime, numba's) may hold locks: a forked worker was seen to hang at
            # 0 % CPU for 20 minutes. spawn re-imports everything in every worker (16 s each on a loaded 2-core
            # machine). The fork server is a fresh single-threaded process that imports the experiment's modules
            # once (WORKER_PRELOAD) and forks each worker from that clean state.
            if "forkserver" in multiprocessing.get_all_start_methods():
                dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"})
                # distributed sets the fork server's preload list on its first get_mp_context() and would
                # replace ours with its own (its packages only: each worker then imported the experiments
                # itself, 2.2 s of CPU per worker measured): let it, then add ours to its list.
                from multiprocessing import forkserver
                from distributed.utils import get_mp_context
                ctx = get_mp_context()
                theirs = getattr(forkserver._forkserver, "_preload_modules", None) or []
                ctx.set_forkserver_preload(list(dict.fromkeys([*theirs, *WORKER_PRELOAD])))
            # the scheduler and the nannies read these when they start; each worker gets its nanny's copy
            with dask.config.set(LOCAL_CONFIG if not self.dashboard else
                                 {k: v for k, v in LOCAL_CONFIG.items() if "profile" not in k}):
                self.cluster = LocalCluster(n_workers=self.workers or local_cores(), threads_per_worker=1,
                                            processes=True, host="127.0.0.1", scheduler_port=0,
                                            # the scheduler's HTTP server (health, and the dashboard if asked)
                                            # on a free loopback port, never the shared default 8787
                                            dashboard_address="127.0.0.1:0",
                                            scheduler_kwargs={"dashboard": self.dashboard},
                                            silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None

    @property
    def dashboard_link(self) -> str | None:
        return self.client.dashboard_link if (self.client is not None and self.dashboard) else None

    def nthreads(self) -> int:
        return max(1, sum(self.client.nthreads().values()))

    def map_unordered(self, fn: Callable, items: Sequence, keys: Iterable[str] | None = None,
                      window: int | None = None, max_batch: int | None = None) -> Iterator[tuple[int, bool, object]]:
        """fn(item) for every item on the cluster; yields (index, True, result) or (index, False, exception)
        as each finishes (any order). At most `window` tasks are in flight (default 2 per worker thread: one running,
        the next queued, as the scheduler's own worker-saturation hands them out), so a campaign of 100,000 runs
        does not hold 100,000 futures and at its end no worker holds more than one batch that another could have
        run; keys name the tasks (default fn-index).

        Short runs go in batches: Dask's own cost is milliseconds of CPU per task (its best practices ask for
        tasks of 100 ms or longer; bench/campaign.py measures it), several % of a 90 ms step run. So, as
        joblib's batch_size="auto" does,
        the batch grows until a task takes about TASK_S on its worker, measured on the tasks done so far; never
        so large that the other workers would go idle at the end (at most a half of the remaining share of each
        worker; max_batch, default MAX_BATCH, caps it, 1 for one run per task). A batch that dies with its worker
        is rescheduled whole, so every item still comes back once."""
        from distributed import as_completed
        keys = list(keys) if keys is not None else [f"{getattr(fn, '__name__', 'run')}-{i}" for i in range(len(items))]
        workers = self.nthreads()
        window = window or 2 * workers
        next_item = 0
        max_batch = max_batch or self.MAX_BATCH
        batch_of: dict[str, list[int]] = {}
        ran_s = ran_items = 0.0

        def batch_size() -> int:
            if not ran_items:
                return 1
            per_item = max(ran_s / ran_items, 1e-6)
            by_time = int(self.TASK_S / per_item)
            by_share = (len(items) - next_item) // (2 * workers)
            return max(1, min(by_time, by_share, max_batch))

        def submit():
            nonlocal next_item
            batch = list(range(next_item, min(next_item + batch_size(), len(items))))
            next_item += len(batch)
            key = keys[batch[0]] if len(batch) == 1 else f"{keys[batch[0]]}+{len(batch) - 1}"
            fut = self.client.submit(_run_batch, fn, [items[i] for i in batch], key=key, pure=False)
            batch_of[fut.key] = batch
            return fut

        ac = as_completed()
        while next_item < len(items) and len(batch_of) < window:
            ac.add(submit())
        for fut in ac:
            status = fut.status
            if status not in ("finished", "error", "cancelled"):
                # "lost": done when as_completed gave it, its result then died with its worker, and the scheduler
                # runs it again (seen in tests/test_campaign.py's killed worker: a run recorded failed with no error)
                ac.add(fut)
                continue
            batch = batch_of.pop(fut.key)
            if status == "finished":
                elapsed_s, outcomes = fut.result()
                ran_s, ran_items = ran_s + elapsed_s, ran_items + len(batch)
                for i, (ok, value) in zip(batch, outcomes):
                    yield i, ok, value
            else:                                   # the task itself failed (e.g. KilledWorker): all its items
                exc = fut.exception() if status == "error" else None
                exc = exc or RuntimeError(f"dask task {fut.key} {status}")
                for i in batch:
                    yield i, False, exc
            fut.release()
            while next_item < len(items) and len(batch_of) < window:
                ac.add(submit())


def _run_batch(fn: Callable, batch: list) -> tuple[float, list[tuple[bool, object]]]:
    """Runs fn on each item of one task, in order, on a worker; an item that raises does not stop the others.
    Returns the worker time the batch took (s) and (ok, result or exception) per item."""
    import time
    start = time.perf_counter()
    outcomes: list[tuple[bool, object]] = []
    for item in batch:
        try:
            outcomes.append((True, fn(item)))
        except Exception as exc:            # noqa: BLE001 - handed back to the caller, as a failed future is
            outcomes.append((False, exc))
    return time.perf_counter() - start, outcomes


def run_all(fn: Callable, jobs: Sequence, workers: int = 1, progress: Callable[[int], None] | None = None,
            scheduler: str | None = None) -> list:
    """fn(job) for every job, results in job order: in this process for workers == 1 (no scheduler), else on
    the engine. The first run that raises re-raises here. progress(done) after each run."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    results: list = [None] * len(jobs)
    if (workers == 1 and not scheduler) or (len(jobs) <= 1 and not scheduler):
        for i, job in enumerate(jobs):
            results[i] = fn(job)
            if progress:
                progress(i + 1)
        return results
    with Engine(workers=min(workers, len(jobs)), scheduler=scheduler) as engine:
        for done, (i, ok, value) in enumerate(engine.map_unordered(fn, jobs), start=1):
            if not ok:
                raise value
            results[i] = value
            if progress:
                progress(done)
    return results
