"""rov-lab compare: connected runs side by side (tables from each run's figures, overlaid plots)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from gcs_tools.lab import cli
from gcs_tools.lab.connected import STEPS, _score, helix_points


def step_run(label: str, tau: float) -> dict:
    """A run's JSON as rov-lab step --connect writes it, from first-order responses of time constant tau."""
    t = np.arange(0.0, 30.0, 0.02)
    run = {"label": label, "experiment": "step"}
    for dof, size in STEPS.items():
        y0 = 3.0
        run[dof] = _score(t, y0 + size * (1 - np.exp(-t / tau)), y0, y0 + size)
    return run


def helix_run(label: str, wobble: float) -> dict:
    ref = helix_points(10.0, 0.2, 1.0, 200)
    path = ref + wobble * np.sin(np.arange(len(ref)))[:, None]
    return {"label": label, "experiment": "helix", "rms_m": {a: wobble for a in "xyz"},
            "std_m": {a: wobble for a in "xyz"}, "max_distance_m": wobble * math.sqrt(3), "duration_s": 150.0,
            "path": path.tolist(), "reference": ref.tolist(),
            "settings": {"radius_m": 10.0, "depth_per_rad_m": 0.2, "turns": 1.0, "speed_m_s": 0.5, "waypoints": 24}}


def test_compare_tabulates_each_run_and_overlays_the_plots(tmp_path):
    runs = [step_run("fast", 0.5), step_run("slow", 2.0), helix_run("A", 0.05), helix_run("B", 0.2)]
    paths = []
    for k, r in enumerate(runs):
        paths.append(tmp_path / f"run{k}.json")
        paths[-1].write_text(json.dumps(r))
    assert cli.main(["compare", *map(str, paths), "--out", str(tmp_path / "cmp"), "--quiet"]) == 0
    text = (tmp_path / "cmp" / "report.md").read_text()
    fast, slow = runs[0]["z"], runs[1]["z"]
    assert slow["rise_time_s"] > 3 * fast["rise_time_s"]            # 2.2 tau, from the responses
    assert f"| fast | {fast['rise_time_s']:.2f} |" in text and f"| slow | {slow['rise_time_s']:.2f} |" in text
    assert "| A | 0.050 |" in text and "| B | 0.200 |" in text
    assert (tmp_path / "cmp" / "compare_steps.png").stat().st_size > 10_000
    assert (tmp_path / "cmp" / "compare_helix.png").stat().st_size > 10_000


def test_compare_refuses_a_file_that_is_not_a_run(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"rms_m": {}}))
    assert cli.main(["compare", str(bad), "--out", str(tmp_path / "cmp")]) == 1
    assert "not a rov-lab step/helix --connect run" in capsys.readouterr().err
    assert not (tmp_path / "cmp").exists()


@pytest.mark.parametrize("what, option, value", [("step", "--step-s", "0"), ("helix", "--dive-depth", "-1"),
                                                 ("step", "--hold-s", "nan")])
def test_a_connected_flight_refuses_bad_timings_in_one_line(tmp_path, capsys, what, option, value):
    out = tmp_path / "out"
    assert cli.main([what, "--in-process", option, value, "--json", str(tmp_path / "r.json"), "--out", str(out),
                     "--quiet"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"rov-lab {what}: {option} must be finite and") and "\n" not in err
    assert not out.exists() and not (tmp_path / "r.json").exists()
