"""`rov-lab all`: tune, then step, sweep and helix on the gains tune wrote, in one report; `rov-lab tune` leaves
the committed params/tuned_bluerov2_heavy.parm alone."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

from gcs_tools.lab.cli import main
from gcs_tools.lab.metrics import DEFINITIONS

COMMITTED = Path(__file__).resolve().parents[1] / "params" / "tuned_bluerov2_heavy.parm"


def test_all_flies_the_gains_tune_wrote_and_says_so(tmp_path):
    committed_before = COMMITTED.read_bytes()
    out, js = tmp_path / "all", tmp_path / "all.json"
    assert main(["all", "--out", str(out), "--json", str(js), "--axes", "yaw", "--turns", "0.25",
                 "--workers", "2", "--quiet"]) == 0
    assert COMMITTED.read_bytes() == committed_before            # the tracked tuning is not overwritten
    parm = out / "tune" / "tuned_bluerov2_heavy.parm"
    sha = hashlib.sha256(parm.read_bytes()).hexdigest()
    data = json.loads(js.read_text())
    assert data["tune"]["parm"] == str(parm)
    for part in ("tune", "step", "sweep", "helix"):
        assert data[part]["params"] == {"file": str(parm), "sha256": sha,
                                        "label": f"{parm} (sha256 {sha[:12]}) over the built-in defaults"}
    text = (out / "report.md").read_text()
    assert text.count(f"Parameters flown: {parm} (sha256 {sha[:12]})") == 4     # one per part, one report
    assert text.count(DEFINITIONS) == 1
    assert f"cp {parm} params/tuned_bluerov2_heavy.parm" in text                 # how to install it
    for image in ("tune/tune_steps.png", "step/fig8a.png", "sweep/sweep.png", "helix/helix_errors.png"):
        assert f"]({image})" in text and (out / image).stat().st_size > 1000
    # The figures are the tuned gains' (the tune's verification and step's Fig. 8a fly the same file):
    # step with the defaults (no --params) gives another roll overshoot in Fig. 8a.
    assert data["step"]["fig8a"]["on"]["roll"]["overshoot_pct"] > 10.0
    defaults = tmp_path / "defaults.json"
    assert main(["step", "--out", str(tmp_path / "d"), "--json", str(defaults), "--workers", "2", "--quiet"]) == 0
    assert json.loads(defaults.read_text())["fig8a"]["on"]["roll"]["overshoot_pct"] < 5.0
