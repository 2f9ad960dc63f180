"""rov-lab campaign: specs checked before any run, the table, the report, replay, a real Dask scheduler and
workers on 127.0.0.1 (real processes, real TCP), a worker killed mid-campaign, and --resume."""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from gcs_tools.lab.campaign import results, runs, spec
from gcs_tools.lab.campaign.cli import main as campaign
from gcs_tools.processes import stop

DASK = str(Path(sys.executable).parent / "dask")
ROV_LAB = str(Path(sys.executable).parent / "rov-lab")

# 20 short runs: 10 samples of water, model mismatch, DVL noise, a gain and a DOF, each with the EKF and 2 seeds
SPEC = """
[campaign]
name = "small"
experiment = "step"
samples = 10
seeds = [1, 2]
sample_seed = 3

[experiment]
dof = ["z", "yaw"]
seconds = {seconds}
pre_s = 1.0

[water]
current_speed = {{ uniform = [0.0, 0.2] }}
current_direction_deg = [0.0, 90.0]
variation_std = 0.01
variation_tau_s = 20.0

[vehicle]
mass = {{ normal = [1.0, 0.05] }}
linear_damping = {{ range = [0.8, 1.2] }}

[sensors]
dvl_noise = {{ uniform = [1.0, 3.0] }}

[autopilot]
PSC_POSZ_P = [1.0, 1.5]
"""


def _spec(tmp_path: Path, seconds: float = 3.0, samples: int = 10) -> Path:
    p = tmp_path / "small.toml"
    p.write_text(SPEC.format(seconds=seconds).replace("samples = 10", f"samples = {samples}"))
    return p


def _bits(table) -> dict:
    """Every cell of a table, floats by their bit pattern (NaN == NaN, -0.0 != 0.0)."""
    out = {}
    for name, col in table.to_pydict().items():
        out[name] = [v.hex() if isinstance(v, float) else v for v in col]
    return out


def _assert_each_run_once(table, n: int) -> None:
    assert table.column("run").to_pylist() == list(range(n))


# ----- specs refused before any run ------------------------------------------------------------------------------
@pytest.mark.parametrize("edit, line, key", [
    (("[water]", "[water]\ncurent_speed = 0.1"), 15, "[water] curent_speed"),              # unknown factor
    (("PSC_POSZ_P", "PSC_POSZ_Q"), 28, "[autopilot] PSC_POSZ_Q"),                             # unknown parameter
    (("samples = 10", "samples = -3"), 5, "[campaign] samples"),                               # negative count
    (("[0.8, 1.2]", "[0.8, nan]"), 22, "[vehicle] linear_damping"),                           # a range with NaN
    (("PSC_POSZ_P = [1.0, 1.5]", "PSC_POSZ_P = [1.0, 1e9]"), 28, "[autopilot] PSC_POSZ_P"),  # out of its range
])
def test_bad_specs_are_refused_before_any_run_with_line_and_key(tmp_path, capsys, edit, line, key):
    text = _spec(tmp_path).read_text().replace(*edit)
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    with pytest.raises(spec.SpecError) as err:
        spec.load(bad)
    assert f"bad.toml:{line}: {key}" in str(err.value)
    assert text.splitlines()[line - 1].lstrip().startswith(key.split("] ")[1])
    out = tmp_path / "out"
    assert campaign([str(bad), "--out", str(out), "--workers", "1", "--quiet"]) == 1
    assert f"bad.toml:{line}: {key}" in capsys.readouterr().err
    assert not out.exists()                            # nothing started, nothing written


def test_samples_are_fixed_by_the_spec_alone(tmp_path):
    a, b = spec.load(_spec(tmp_path)).runs(), spec.load(_spec(tmp_path)).runs()
    assert a == b and len(a) == 20
    assert [r["seed"] for r in a[:4]] == [1, 2, 1, 2]
    assert len({r["water.current_speed"] for r in a}) == 10
    # sample k's values do not depend on how many samples there are
    more = spec.load(_spec(tmp_path, samples=12)).runs()
    assert more[:20] == a


def test_a_run_that_raises_is_a_failed_row_with_its_traceback():
    inputs = dict(spec.parse('[campaign]\nexperiment = "step"\n[sensors]\nstuck_thruster = 11\n').runs()[0])
    row = runs.run(inputs)
    assert row["status"] == "failed" and row["success"] is False
    assert "stuck thruster 11" in row["error"] and "conditions.py" in row["error"]
    assert math.isnan(row["rise_time_s"])


# ----- the local cluster: table, report, replay ---------------------------------------------------------------------
@pytest.mark.slow
def test_local_campaign_table_report_and_replay(tmp_path, capsys):
    path = _spec(tmp_path)
    out = tmp_path / "out"
    assert campaign([str(path), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    table = results.load(out / "results")
    _assert_each_run_once(table, 20)
    assert pq.read_table(out / "results").num_rows == 20      # the folder reads as one table (pandas, Polars too)
    assert set(table.column("status").to_pylist()) == {"ok"}
    for col in ("seed", "water.current_speed", "vehicle.mass", "autopilot.PSC_POSZ_P", *runs.METRICS):
        assert col in table.column_names
    rows = table.to_pylist()
    z = [r["settling_time_s"] for r in rows if r["experiment.dof"] == "z"]
    assert z and all(0.0 < s < 5.0 for s in z)              # the depth loop settles within the paper's 5 s
    # the mismatch changes the response: not every sample settles the same
    assert len(set(table.column("energy_wh").to_pylist())) > 10
    report = (out / "report.md").read_text()
    assert "20 runs: 20 completed, 0 failed" in report and "rov-lab campaign replay" in report
    for png in ("metrics_hist", "metrics_ecdf", "factor_water_current_speed", "factor_autopilot_PSC_POSZ_P"):
        assert (out / f"{png}.png").stat().st_size > 5000
    # replay: the row again, bit for bit, with its plots
    capsys.readouterr()
    assert campaign(["replay", str(out / "results"), "13", "--out", str(tmp_path / "replay")]) == 0
    assert "identical to the stored row" in capsys.readouterr().out
    assert (tmp_path / "replay" / "replay_step.png").is_file()
    stored = results.row(out / "results", 13)
    again = runs.run({k: v for k, v in stored.items() if k not in runs.METRICS})
    assert {k: again[k] for k in runs.METRICS if k != "rms_path_error_m" and k != "max_path_error_m"} == \
        {k: stored[k] for k in runs.METRICS if k != "rms_path_error_m" and k != "max_path_error_m"}
    # one worker gives the same table to the last bit
    assert campaign([str(path), "--out", str(tmp_path / "one"), "--workers", "1", "--quiet"]) == 0
    assert _bits(results.load(tmp_path / "one" / "results")) == _bits(table)


# ----- a real scheduler and two workers on 127.0.0.1 -------------------------------------------------------------
class DaskCluster:
    """`dask scheduler` and two `dask worker` processes on 127.0.0.1 (no nanny: a SIGKILL ends the worker)."""

    def __init__(self, folder: Path) -> None:
        self.file = folder / "scheduler.json"
        self.procs = [subprocess.Popen([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                        "--scheduler-file", str(self.file)], stdout=subprocess.DEVNULL,
                                       stderr=subprocess.DEVNULL)]
        self._wait(lambda: self.file.is_file() and self.file.stat().st_size > 0, "the scheduler")
        import json
        self.address = json.loads(self.file.read_text())["address"]
        assert self.address.startswith("tcp://127.0.0.1:")
        self.workers = [subprocess.Popen([DASK, "worker", "--scheduler-file", str(self.file), "--nthreads", "1",
                                          "--no-nanny", "--no-dashboard", "--host", "127.0.0.1"],
                                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) for _ in range(2)]
        self.procs += self.workers
        from distributed import Client
        with Client(self.address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)

    @staticmethod
    def _wait(ok, what: str, timeout: float = 60.0) -> None:
        end = time.monotonic() + timeout
        while not ok():
            if time.monotonic() > end:
                raise TimeoutError(f"{what} did not start")
            time.sleep(0.1)

    def close(self) -> None:
        stop(*reversed(self.procs), grace_s=20)


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The 12 s campaign run once, uninterrupted, on a local cluster of 2 workers: (spec path, its table), the
    reference the real scheduler, the killed worker and the resumed campaign must each reproduce to the bit."""
    tmp = tmp_path_factory.mktemp("uninterrupted")
    path = _spec(tmp, seconds=12.0)
    assert campaign([str(path), "--out", str(tmp / "local"), "--workers", "2", "--quiet"]) == 0
    table = results.load(tmp / "local" / "results")
    _assert_each_run_once(table, 20)
    return path, table


@pytest.fixture
def dask_cluster(tmp_path):
    cluster = DaskCluster(tmp_path)
    try:
        yield cluster
    finally:
        cluster.close()


@pytest.mark.slow
def test_real_scheduler_gives_the_same_table_and_survives_a_killed_worker(tmp_path, dask_cluster, uninterrupted):
    path, local = uninterrupted
    assert campaign([str(path), "--out", str(tmp_path / "real"), "--scheduler", dask_cluster.address,
                     "--quiet"]) == 0
    assert _bits(results.load(tmp_path / "real" / "results")) == _bits(local)
    # again, and SIGKILL one worker once the first rows are in: its runs are rescheduled on the other
    folder = tmp_path / "killed" / "results"
    proc = subprocess.Popen([ROV_LAB, "campaign", str(path), "--out", str(tmp_path / "killed"), "--quiet",
                             "--scheduler", dask_cluster.address, "--flush-s", "0.2"])
    try:
        DaskCluster._wait(lambda: any(folder.glob("part-*.parquet")), "the first rows", timeout=120)
        rows_before = sum(pq.read_metadata(p).num_rows for p in folder.glob("part-*.parquet"))
        dask_cluster.workers[0].send_signal(signal.SIGKILL)
        assert proc.wait(timeout=180) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    assert dask_cluster.workers[0].wait(timeout=10) == -signal.SIGKILL
    assert rows_before < 20                              # it was killed mid-campaign
    killed = results.load(folder)
    _assert_each_run_once(killed, 20)
    assert _bits(killed) == _bits(local)


@pytest.mark.slow
def test_resume_after_an_interrupted_campaign_runs_only_what_is_missing(tmp_path, capsys, uninterrupted):
    path = _spec(tmp_path, seconds=12.0)
    out = tmp_path / "out"
    folder = out / "results"
    proc = subprocess.Popen([ROV_LAB, "campaign", str(path), "--out", str(out), "--workers", "2", "--quiet",
                             "--flush-s", "0.2"])
    try:
        DaskCluster._wait(lambda: any(folder.glob("part-*.parquet")), "the first rows", timeout=120)
        proc.send_signal(signal.SIGINT)                  # Ctrl-C: the finished rows are kept
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    first = results.load(folder)
    done = first.column("run").to_pylist()
    assert 0 < len(done) < 20 and not (folder / results.FINAL).exists()
    # without --resume the folder is refused; with it only the missing runs run
    assert campaign([str(path), "--out", str(out), "--workers", "2", "--quiet"]) == 1
    store = results.ResultStore(folder, path.read_text(), resume=True)
    assert store.done() == set(done)
    capsys.readouterr()
    assert campaign([str(path), "--out", str(out), "--workers", "2", "--quiet", "--resume"]) == 0
    assert f"campaign small: {20 - len(done)} runs in" in capsys.readouterr().out
    table = results.load(folder)
    _assert_each_run_once(table, 20)
    resumed = {r["run"]: r for r in table.to_pylist()}
    for r in first.to_pylist():                          # the finished rows are the first session's, untouched
        assert _bits_row(resumed[r["run"]]) == _bits_row(r)
    assert not any(folder.glob("part-*.parquet"))        # compacted into runs.parquet once complete
    # and the resumed table is the uninterrupted one
    assert uninterrupted[0].read_text() == path.read_text()
    assert _bits(uninterrupted[1]) == _bits(table)


def _bits_row(row: dict) -> dict:
    return {k: v.hex() if isinstance(v, float) else v for k, v in row.items()}


def test_the_results_refuse_another_spec(tmp_path):
    folder = tmp_path / "r"
    store = results.ResultStore(folder, "spec A")
    store.add({"run": 0, "x": 1.0})
    store.flush()
    with pytest.raises(results.ResultsError, match="another spec"):
        results.ResultStore(folder, "spec B", resume=True)
    with pytest.raises(results.ResultsError, match="--resume"):
        results.ResultStore(folder, "spec A")
    assert sorted(os.listdir(folder)) == ["_spec.toml", "part-000001.parquet"]     # refused: nothing changed
    assert (folder / "_spec.toml").read_text() == "spec A" and results.load(folder).num_rows == 1


@pytest.mark.slow
def test_the_local_cluster_listens_on_loopback_only_and_its_workers_start_with_the_experiments_loaded():
    import dask
    import psutil

    from gcs_tools.lab.campaign.engine import Engine
    with Engine(workers=2) as engine:
        assert list(engine.map_unordered(abs, [-3, -4])) in ([(0, True, 3), (1, True, 4)], [(1, True, 4), (0, True, 3)])
        # forked from the fork server that imported them (WORKER_PRELOAD), not importing them again (eval, a
        # builtin, so the task itself imports nothing of ours)
        loaded = engine.map_unordered(eval, ["'gcs_tools.lab.campaign.runs' in __import__('sys').modules"] * 2)
        assert [value for _, _, value in loaded] == [True, True]
        # the embedded cluster's own settings (engine.LOCAL_CONFIG): no statistical profiler waking the workers'
        # event loops every 10 ms; the caller's Dask configuration is left as it was
        profiling = engine.client.run(lambda dask_worker: "profile" in dask_worker.periodic_callbacks)
        assert list(profiling.values()) == [False, False]
        assert dask.config.get("distributed.worker.profile.enabled") is True
        assert engine.cluster.scheduler._tick_interval == 0.2
        me = psutil.Process()
        listening = [c.laddr for p in [me, *me.children(recursive=True)] for c in p.net_connections(kind="inet")
                     if c.status == psutil.CONN_LISTEN]
    assert listening and {a.ip for a in listening} == {"127.0.0.1"}
    assert 8787 not in {a.port for a in listening}          # no fixed, shared dashboard port


def test_a_count_metric_gets_a_bar_per_whole_number_and_whole_ticks():
    """The report's histogram of failsafes fired (0, 0, 1, 3) has bars centred on 0, 1, 2, 3 and no tick between
    whole numbers (it had one bar spanning -0.5..0.5 and ticks at -0.4, -0.2, ...); a float metric keeps its bins."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from gcs_tools.lab.campaign.report import histogram
    fig, (counts, zeros, floats) = plt.subplots(1, 3)
    histogram(counts, np.array([0.0, 0.0, 1.0, 3.0]))
    histogram(zeros, np.zeros(48))                    # every run without a failsafe (the walkthrough's campaign)
    histogram(floats, np.linspace(0.1, 0.3, 30))
    fig.canvas.draw()
    centres = [p.get_x() + p.get_width() / 2 for p in counts.patches]
    assert centres == pytest.approx([0, 1, 2, 3]) and [p.get_height() for p in counts.patches] == [2, 1, 0, 1]
    for ax in (counts, zeros):
        ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
        assert ticks and all(t == round(t) for t in ticks), ticks
    assert [p.get_height() for p in zeros.patches] == [48]
    assert len(floats.patches) == 10
    plt.close(fig)
