"""Each rov-lab experiment writes its report with finite numbers that match its JSON; reruns reproduce them."""
from __future__ import annotations

import io
import json
import math
import sys

import pytest

from gcs_tools.lab.cli import main
from gcs_tools.lab.paper import DOFS, fmt
from gcs_tools.lab.report import run_all


def _run(tmp_path, name, *extra):
    out, js = tmp_path / name, tmp_path / f"{name}.json"
    assert main([name, "--out", str(out), "--json", str(js), "--quiet", *extra]) == 0
    return (out / "report.md").read_text(), json.loads(js.read_text()), out


def _finite(values):
    return all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)


@pytest.mark.slow    # --workers 2: a Dask cluster with worker processes
def test_step_report_and_json(tmp_path):
    text, data, out = _run(tmp_path, "step", "--workers", "2")
    keys = ("rise_time_s", "settling_time_s", "overshoot_pct", "peak", "peak_time_s", "steady_error_pct")
    for d in DOFS:
        assert _finite(data[d][k] for k in keys), data[d]
        assert fmt(data[d]["rise_time_s"]) in text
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
    _, again, _ = _run(tmp_path / "again", "sweep", *args)
    assert again["avg_error_pct"] == data["avg_error_pct"]


def test_helix_report_and_json(tmp_path):
    text, data, out = _run(tmp_path, "helix", "--radius", "3", "--depth-per-rad", "0.1", "--turns", "0.5",
                             "--current", "0.1", "0.05", "0.02")
    for key in ("rms_m", "std_m", "path_correction_pct"):
        assert set(data[key]) == {"x", "y", "z"} and _finite(data[key].values())
        assert fmt(data[key]["x"]) in text
    assert data["rms_m"]["x"] < 0.5                     # it follows the helix under the current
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
