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
                multiprocessing.get_context("forkserver").set_forkserver_preload(list(WORKER_PRELOAD))
                dask.config.set({"distributed.worker.multiprocessing-method": "forkserver"})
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
                      window: int | None = None) -> Iterator[tuple[int, bool, object]]:
        """fn(item) for every item on the cluster; yields (index, True, result) or (index, False, exception)
        as each finishes (any order). At most `window` runs are in flight (default 8 per worker thread), so
        a campaign of 100,000 runs does not hold 100,000 futures; keys name the tasks (default fn-index)."""
        from distributed import as_completed
        keys = list(keys) if keys is not None else [f"{getattr(fn, '__name__', 'run')}-{i}" for i in range(len(items))]
        window = window or max(16, 8 * self.nthreads())
        pending = iter(range(len(items)))
        index_of = {}

        def submit(i):
            fut = self.client.submit(fn, items[i], key=keys[i], pure=False)
            index_of[fut.key] = i
            return fut

        first = [submit(i) for _, i in zip(range(window), pending)]
        ac = as_completed(first)
        for fut in ac:
            i = index_of.pop(fut.key)
            if fut.status == "finished":
                yield i, True, fut.result()
            else:
                yield i, False, fut.exception()
            fut.release()
            nxt = next(pending, None)
            if nxt is not None:
                ac.add(submit(nxt))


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
