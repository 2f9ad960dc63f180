"""rov-lab tune: gains that meet the paper's targets on the linear model, and the committed tuning on the plant."""
from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from gcs_tools import paramfile
from gcs_tools.lab.cli import main
from gcs_tools.lab.paper import TARGETS
from gcs_tools.lab.steps import step_run
from gcs_tools.lab.tune import margins, tune

TUNED = str(Path(__file__).resolve().parents[1] / "params" / "tuned_bluerov2_heavy.parm")


def _meets(info: dict) -> bool:
    return all(info[k] <= v for k, v in TARGETS.items())


def test_tuned_gains_meet_the_targets_on_the_linear_model():
    result = tune("bluerov2_heavy")
    assert set(result["groups"]) == {"xy", "z", "roll", "pitch", "yaw"}
    for group in result["groups"].values():
        for d, m in group["linear"].items():
            assert _meets(m), (d, m)
            assert m["phase_margin_deg"] > 30.0, (d, m["phase_margin_deg"])   # soft 60 deg aim; a stability floor
            assert all(v > 0 for v in group["gains"].values())


def test_tighter_targets_give_a_faster_loop():
    loose = tune("bluerov2_heavy", groups=("yaw",))["groups"]["yaw"]["linear"]["yaw"]
    tight = tune("bluerov2_heavy", targets={"rise_time_s": 1.0, "settling_time_s": 2.5},
                 groups=("yaw",))["groups"]["yaw"]["linear"]["yaw"]
    assert tight["rise_time_s"] < loose["rise_time_s"]
    assert tight["crossover_rad_s"] > loose["crossover_rad_s"]


@pytest.mark.parametrize("dof", ["z", "roll", "pitch", "yaw"])
def test_committed_tuning_meets_the_targets_on_the_nonlinear_plant_with_the_ekf(dof):
    info = step_run(dict(dof=dof, params=TUNED, feedback="ekf", seed=1, seconds=12.0))["info"]
    assert _meets(info), info


@pytest.mark.parametrize("dof", ["x", "y"])
def test_committed_tuning_meets_the_targets_on_the_nonlinear_plant_with_true_feedback(dof):
    info = step_run(dict(dof=dof, params=TUNED, feedback="truth", seed=1, seconds=12.0))["info"]
    assert _meets(info), info


@pytest.mark.parametrize("dof", ["x", "y"])
def test_committed_tuning_meets_the_targets_on_the_ekf_position_and_ends_near_the_target(dof):
    """With the EKF, x and y are judged on the estimate the loop closes on: the acoustic fixes leave it a few
    cm of wander, the size of a 1 m step's 5 % band, so the true position is checked against the target."""
    run = step_run(dict(dof=dof, params=TUNED, feedback="ekf", measure="feedback", seed=1, seconds=12.0,
                        pre_s=20.0))
    assert _meets(run["info"]), run["info"]
    assert abs(run["truth_error"][dof]) < 0.25


@pytest.mark.parametrize("num,den,wc", [
    ([2.0], [1.0, 1.0, 0.0], math.sqrt((math.sqrt(17.0) - 1.0) / 2.0)),    # 2 / (s (s + 1))
    ([27.0], [1.0, 3.0, 3.0, 1.0], math.sqrt(8.0)),                      # 27 / (s + 1)^3: unstable
], ids=["stable", "negative-margin"])
def test_margins_match_the_closed_forms(num, den, wc):
    """|L(j wc)| = 1 and PM = 180 + angle L(j wc) from the formulas; the 400-point grid is within a grid step
    (2.6 %) of wc, and a loop past -180 deg reports a negative margin, not 180 + its wrapped phase."""
    pm = math.degrees(math.pi + np.angle(np.polyval(num, 1j * wc) / np.polyval(den, 1j * wc)))
    pm = (pm + 180.0) % 360.0 - 180.0
    got_wc, got_pm = margins((num, den))
    assert wc * 0.974 <= got_wc <= wc
    assert got_pm == pytest.approx(pm, abs=1.5)
    assert (got_pm < 0) == (pm < 0)


def test_tune_from_a_base_file_flies_and_writes_the_base_with_the_tuned_gains(tmp_path):
    """`rov-lab tune --params BASE`: the .parm written is BASE with the tuned gains in place of its values, and
    the verification flies it. BASE limits the depth loop to 0.3 m/s (the default is 0.8 m/s), a limit no
    tuned gain lifts: over the built-in defaults the 1 m depth step would rise in about 1.3 s."""
    base = tmp_path / "slow_z.parm"
    base.write_text("CTL_VELZ_MAX 0.3\nPSC_POSZ_P 0.5\n")
    out, js = tmp_path / "tune", tmp_path / "tune.json"
    assert main(["tune", "--params", str(base), "--out", str(out), "--json", str(js), "--workers", "2",
                 "--quiet"]) == 0
    parm = out / "tuned_bluerov2_heavy.parm"
    data = json.loads(js.read_text())
    entries = {e.name: e.value for e in paramfile.read(parm)}
    assert entries["CTL_VELZ_MAX"] == 0.3                                      # BASE's entry kept
    assert entries["PSC_POSZ_P"] == data["gains"]["z"]["PSC_POSZ_P"] != 0.5    # BASE's gain replaced by the tuned
    assert set(data["gains"]["roll"]) <= set(entries)                          # the other tuned gains added
    assert data["params"]["sha256"] == hashlib.sha256(parm.read_bytes()).hexdigest()
    assert data["base_params"]["file"] == str(base)
    # The verification's depth step flew the 0.3 m/s limit: 10-90 % of 1 m takes at least 0.8 m / 0.3 m/s.
    assert data["nonlinear"]["z"]["rise_time_s"] >= 0.95 * 0.8 / 0.3, data["nonlinear"]["z"]
