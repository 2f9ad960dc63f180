"""Each rov-lab experiment writes its report with finite numbers that match its JSON; reruns reproduce them."""
from __future__ import annotations

import io
import json
import math
import sys

import pytest

from gcs_tools.lab.cli import main, parser
from gcs_tools.lab.metrics import DEFINITIONS, ERROR_SIGN
from gcs_tools.lab.paper import DOFS, fmt
from gcs_tools.lab.report import DEFAULTS_LABEL, finite_json, run_all
from gcs_tools.lab.sweep import jobs_for, not_settled_cell, summary, sweep_run


def _run(tmp_path, name, *extra):
    out, js = tmp_path / name, tmp_path / f"{name}.json"
    assert main([name, "--out", str(out), "--json", str(js), "--quiet", *extra]) == 0
    return (out / "report.md").read_text(), json.loads(js.read_text()), out


def _finite(values):
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


@pytest.mark.slow    # --workers 2: a Dask cluster with worker processes
def test_step_report_and_json(tmp_path):
    text, data, out = _run(tmp_path, "step", "--workers", "2")
    keys = ("rise_time_s", "settling_time_s", "overshoot_pct", "peak", "steady_error_pct")
    for d in DOFS:
        assert _finite(data[d][k] for k in keys), data[d]
        assert fmt(data[d]["rise_time_s"]) in text
        # a peak time only where the response passes the target and turns back, never the record's end (15 s)
        assert (data[d]["peak_time_s"] is None) == (data[d]["overshoot_pct"] == 0.0), data[d]
        assert data[d]["peak_time_s"] is None or data[d]["peak_time_s"] < 14.0
    # which gains it flew, and the metric definitions, stated in the report and the JSON
    assert data["params"] == {"file": None, "sha256": None, "label": DEFAULTS_LABEL}
    assert f"Parameters flown: {DEFAULTS_LABEL}." in text and DEFINITIONS in text
    assert (out / "table3_steps.png").stat().st_size > 1000 and (out / "fig8b.png").exists()
    # Without control the attitude does not follow the step (paper Fig. 8a, red); with control it does.
    assert data["fig8a"]["off"]["roll"]["steady_error_pct"] > 50.0
    assert data["fig8a"]["on"]["roll"]["steady_error_pct"] < 5.0


@pytest.mark.slow    # --workers 2: a Dask cluster with worker processes
def test_sweep_report_json_and_rerun(tmp_path):
    args = ("--axes", "yaw", "--workers", "2")
    text, data, _ = _run(tmp_path, "sweep", *args)
    assert set(data["avg_error_pct"]) == {"yaw"}
    assert len(data["runs"]) == 36
    assert _finite(data["avg_error_pct"].values())
    assert fmt(data["avg_error_pct"]["yaw"]) in text
    # a run that did not stay inside the band is flagged, and only those: their error may exceed the band
    assert data["not_settled"]["yaw"] == [r["size"] for r in data["runs"] if not r["settled"]]
    assert all(r["error_pct"] <= 1.0 for r in data["runs"] if r["settled"])
    assert f"{len(data['not_settled']['yaw'])} of 36" in text
    # Reruns reproduce it: the averages are those of its rows, and every ninth set point flown again, here in
    # this process and in the reverse order (nothing carried over from the run before it or from the worker
    # that ran it), gives its row to the last bit.
    assert summary({"yaw": data["runs"]})["avg_error_pct"] == data["avg_error_pct"]
    rows = {r["size"]: r for r in data["runs"]}
    again = jobs_for(parser().parse_args(["sweep", *args]))[::-9]
    assert len(again) == 4
    for job in again:
        assert finite_json(sweep_run(job)) == rows[job["size"]], job["size"]


def test_helix_report_and_json(tmp_path):
    text, data, out = _run(tmp_path, "helix", "--radius", "3", "--depth-per-rad", "0.1", "--turns", "0.5",
                             "--current", "0.1", "0.05", "0.02")
    for key in ("rms_m", "std_m", "path_correction_pct"):
        assert set(data[key]) == {"x", "y", "z"} and _finite(data[key].values())
        assert fmt(data[key]["x"]) in text
    assert data["rms_m"]["x"] < 0.5                     # it follows the helix under the current
    assert data["error_sign"] == ERROR_SIGN == "actual - reference" and ERROR_SIGN in text
    assert (out / "helix_errors.png").exists()


def test_linearize_json_and_bad_input(tmp_path):
    _, data, _ = _run(tmp_path, "linearize", "--vehicle", "paper_5thruster")
    assert data["controllability"]["rank"] == 5
    assert main(["linearize", "--vehicle", "no_such_vehicle", "--out", str(tmp_path / "x"), "--quiet"]) == 1
    with pytest.raises(SystemExit):
        main(["sweep", "--axes", "surge"])


def _square(x):
    return x * x


@pytest.mark.parametrize("workers", [1, pytest.param(2, marks=pytest.mark.slow)])    # 2: Dask workers
def test_progress_bar_shows_count_rate_and_eta_on_a_terminal_and_is_quiet_otherwise(workers, terminal_stderr,
                                                                                  monkeypatch):
    terminal_stderr.attach()
    assert run_all(_square, [1, 2, 3], workers=workers, label="steps") == [1, 4, 9]
    shown = terminal_stderr.written()
    assert "steps: 100%" in shown and "3/3" in shown
    assert "run/s" in shown or "s/run" in shown                 # tqdm's rate
    assert "<" in shown                                           # elapsed<remaining (tqdm's ETA)
    pipe = io.StringIO()                                          # not a terminal: nothing written
    monkeypatch.setattr(sys, "stderr", pipe)
    assert run_all(_square, [1, 2, 3], workers=workers, label="steps") == [1, 4, 9]
    assert pipe.getvalue() == ""


def test_a_sweep_run_that_never_settles_is_flagged_not_averaged_as_settled():
    """Yaw's 2.44 % maximum lay outside the 1 % band and nothing said so."""
    job = dict(dof="yaw", size=30.0, band_pct=0.01, tail_s=2.0, seconds=4.0, feedback="truth", seed=1)
    run = sweep_run(job)
    assert run["settled"] is False and run["duration_s"] == pytest.approx(4.0, abs=0.05)
    easy = sweep_run(dict(job, band_pct=5.0, seconds=20.0))
    assert easy["settled"] is True and easy["duration_s"] < 19.0 and easy["error_pct"] <= 5.0
    s = summary({"yaw": [run, easy]})
    assert s["not_settled"] == {"yaw": [30.0]}
    assert s["avg_settling_time_s"]["yaw"] == easy["settling_time_s"]        # over the settled runs only
    assert not_settled_cell(s["not_settled"]["yaw"], 2, "deg") == "1 of 2 (30 deg)"


def test_a_missing_params_file_is_one_line_and_runs_nothing(tmp_path, capsys):
    for command in ("tune", "step", "sweep", "helix", "all"):
        out = tmp_path / command
        assert main([command, "--params", str(tmp_path / "nope.parm"), "--out", str(out), "--quiet"]) == 1
        err = capsys.readouterr().err
        assert err == f"rov-lab {command}: no parameter file {tmp_path / 'nope.parm'}\n"
        assert not out.exists()
