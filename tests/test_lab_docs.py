"""docs/lab.md quotes the figures of docs/lab_figures.json (one run of `rov-lab all`), and a short re-run of
parts of that run agrees with the JSON: the tuning and its .parm, the z step of its verification, one Table 3
step, the first set point of every sweep axis, the default helix. Tolerance: 0.5 % (the doc prints 3 figures)."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from gcs_tools.lab import docs, helix, steps, sweep
from gcs_tools.lab.cli import parser
from gcs_tools.lab.paper import DOFS
from gcs_tools.lab.report import finite_json
from gcs_tools.lab.tune import tune, write_parm

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "params" / "tuned_bluerov2_heavy.parm"
REL, ABS = 5e-3, 1e-4


@pytest.fixture(scope="module")
def figures():
    return json.loads(docs.FIGURES.read_text())


def agree(ours, committed, where=""):
    """Every number of `committed` (a JSON subtree) within REL / ABS of `ours`; None (inf, no peak) equal."""
    if isinstance(committed, dict):
        for k, v in committed.items():
            agree(ours[k], v, f"{where}.{k}")
    elif isinstance(committed, (int, float)) and not isinstance(committed, bool):
        assert ours == pytest.approx(committed, rel=REL, abs=ABS), where
    else:
        assert ours == committed, where


def test_docs_lab_md_quotes_the_committed_figures(figures):
    text = docs.DOC.read_text()
    assert set(docs.blocks(text)) == set(docs.RENDER)
    assert text == docs.render(text, figures), f"docs/lab.md is out of date: run {docs.REGENERATE}"


def test_the_committed_figures_flew_the_committed_tuning(figures):
    sha = hashlib.sha256(COMMITTED.read_bytes()).hexdigest()
    for part in ("tune", "step", "sweep", "helix"):
        assert figures[part]["params"]["sha256"] == sha, part


def test_the_tuning_reproduces(figures, tmp_path):
    result = tune("bluerov2_heavy")
    for group in result["groups"].values():
        for dof, m in group["linear"].items():
            assert group["gains"] == figures["tune"]["gains"][dof]
            agree({k: v for k, v in m.items() if k not in ("t", "y")}, figures["tune"]["linear"][dof], dof)
    parm = write_parm(tmp_path / "tuned.parm", result, "bluerov2_heavy")
    assert parm.read_bytes() == COMMITTED.read_bytes()


def test_a_verification_step_a_table3_step_and_the_helix_reproduce(figures, tmp_path):
    z = steps.step_run(dict(vehicle="bluerov2_heavy", params=str(COMMITTED), seed=1, dof="z", active=DOFS,
                            feedback="ekf", measure="truth", pre_s=20.0))
    agree(finite_json(z["info"]), {k: v for k, v in figures["tune"]["nonlinear"]["z"].items()
                               if k not in ("meets", "truth_end_error_m")}, "tune.nonlinear.z")
    args = parser().parse_args(["step", "--params", str(COMMITTED)])
    roll = steps.step_run(steps.jobs_for(args)["table3_roll"])
    agree(finite_json(roll["info"]), {k: v for k, v in figures["step"]["roll"].items() if k != "truth_end_error_m"},
          "step.roll")
    args = parser().parse_args(["helix", "--params", str(COMMITTED), "--out", str(tmp_path / "helix"), "--quiet"])
    h = helix.run(args)
    for key in ("rms_m", "std_m", "mean_m", "max_abs_m", "path_correction_pct"):
        agree(h[key], figures["helix"][key], f"helix.{key}")


def test_the_first_set_point_of_every_sweep_axis_reproduces(figures):
    args = parser().parse_args(["sweep", "--params", str(COMMITTED)])
    firsts = {}
    for job in sweep.jobs_for(args):
        firsts.setdefault(job["dof"], job)
    committed = {(r["dof"], r["size"]): r for r in figures["sweep"]["runs"]}
    for dof, job in firsts.items():
        agree(finite_json(sweep.sweep_run(job)), committed[(dof, job["size"])], f"sweep.{dof}")
