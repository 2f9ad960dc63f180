"""`make walkthrough`'s plan of the README (tests/walkthrough.py): every ```sh line becomes a step, nothing the
walkthrough runs reaches beyond loopback or the README's fixed ports, and only the whole test suite is skipped,
with its reason. The walk itself (half an hour) is `make walkthrough`; this checks what it would run."""
from __future__ import annotations

import os
import re
import time
from pathlib import Path

from tests import walkthrough as w

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()
ADDRESS = re.compile(r"\b\d+\.\d+\.\d+\.\d+\b")


def _plan(suite: bool = False):
    ports = w.Ports()
    return ports, w.plan(w.readme_steps(README), ports, suite)


def test_only_the_whole_suite_and_the_fast_suites_second_form_are_skipped_each_saying_why():
    _, steps = _plan()
    skipped = [s for s in steps if s.kind == "skip"]
    assert skipped, "the README's `make test` lines"
    for s in skipped:
        if s.text.startswith("make test"):
            assert "not slow" not in s.text and s.detail == w.SUITE_SKIPPED, s.text
        else:
            assert "-m pytest" in s.text and '"not slow"' in s.text and s.detail == w.FAST_SKIPPED, s.text
    fast = [s for s in steps if s.text.startswith("make -o .venv/.installed test") and "not slow" in s.text]
    assert len(fast) == 1 and fast[0].kind == "sh" and fast[0].timeout_s == w.SUITE_TIMEOUT_S and fast[0].suite


def test_a_failing_suite_is_broken_and_named_by_its_failed_tests():
    step = w.Step("Two commands", "make test", suite=True)
    out = ("....F..\n=== short test summary info ===\nFAILED tests/test_compiled.py::test_every_export - Assert"
           "ionError: ...\n1 failed, 1034 passed in 526.63s (0:08:46)\n")
    w.judge(step, 2, out, "make: *** [Makefile:38: test] Error 1\n")
    assert step.outcome == "BROKEN"
    assert step.detail == "FAILED tests/test_compiled.py::test_every_export | 1 failed, 1034 passed in 526.63s (0:08:46)"
    _, with_suite = _plan(suite=True)
    assert not [s for s in with_suite if s.kind == "skip"]


def test_a_step_that_overruns_is_stopped_and_the_next_step_gets_its_own_status(tmp_path):
    shell = w.Shell(tmp_path, dict(os.environ))
    try:
        assert shell.run("sleep 300 & JOB=$!", 30)[0] == 0             # a background job, as `make run &`
        code, _, _ = shell.run("echo started; sleep 300; echo never", 1)
        assert code is None and not shell.busy                         # stopped, the session answered
        code, out, _ = shell.run("kill -0 $JOB && echo job alive; (exit 4)", 30)
        assert (code, out.strip()) == (4, "job alive")                 # its own status, the job untouched
        job = next(iter(shell.jobs))
    finally:
        shell.close()
    time.sleep(0.5)
    assert not Path(f"/proc/{job}").exists() or "Z" in Path(f"/proc/{job}/stat").read_text().rsplit(")", 1)[1][:3]


def test_every_step_stays_on_loopback_and_off_the_readmes_fixed_ports():
    ports, steps = _plan()
    for s in steps:
        if s.kind == "skip":
            continue
        assert set(ADDRESS.findall(s.text)) <= {"127.0.0.1"}, s.text
        for fixed in (14550, 14551, 7447, 8786, 8787):
            assert not re.search(rf"\b{fixed}\b", s.text), s.text


def test_the_dask_cluster_recipe_runs_here_in_the_background_and_the_campaign_uses_it():
    ports, steps = _plan()
    dask = [s for s in steps if s.section.startswith("Campaigns")]
    scheduler = next(s for s in dask if s.text.startswith("dask scheduler"))
    worker = next(s for s in dask if s.text.startswith("dask worker"))
    campaign = next(s for s in dask if "--scheduler" in s.text)
    assert f"--host 127.0.0.1 --port {ports.dask}" in scheduler.text and "--no-dashboard" in scheduler.text
    assert f"tcp://127.0.0.1:{ports.dask}" in worker.text and "--host 127.0.0.1 --no-dashboard" in worker.text
    for server in (scheduler, worker):
        assert "& JOB=$!" in server.text                       # it serves until the walkthrough ends
        after = dask[dask.index(server) + 1]
        assert after.kind == "wait" and f"tcp://127.0.0.1:{ports.dask}" in after.text
    assert "wait_for_workers(2" in dask[dask.index(worker) + 1].text
    assert "wait_for_workers" not in dask[dask.index(scheduler) + 1].text     # none has joined yet
    assert campaign.text.endswith(f"--scheduler tcp://127.0.0.1:{ports.dask}")


def test_the_readmes_ports_become_free_loopback_ports():
    ports = w.Ports()
    line = ports.rewrite("rov-vehicle --speedup 10 --mavlink udpout:127.0.0.1:14550 --mavlink udpout:127.0.0.1:14551 &")
    assert f"127.0.0.1:{ports.mavlink[14550]}" in line and f"127.0.0.1:{ports.mavlink[14551]}" in line
    assert f"--zenoh-listen tcp/127.0.0.1:{ports.zenoh}" in line
    assert ports.rewrite("rov-gcs status").startswith(f"rov-gcs --connect udpin:127.0.0.1:{ports.mavlink[14550]} ")
