"""rov-lab helix --mcap/--rrd: the run's trajectory read back with the mcap reader and Rerun's reader equals
the run's own JSON figures' source (the report's errors are computed from the same arrays)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from gcs_tools.lab.cli import main

pytestmark = pytest.mark.slow


def test_helix_writes_its_run_as_mcap_and_rrd(tmp_path):
    mcap, rrd, js = tmp_path / "helix.mcap", tmp_path / "helix.rrd", tmp_path / "helix.json"
    assert main(["helix", "--out", str(tmp_path / "out"), "--json", str(js), "--quiet", "--radius", "3",
                 "--depth-per-rad", "0.1", "--turns", "0.5", "--current", "0.1", "0.05", "0.02",
                 "--mcap", str(mcap), "--rrd", str(rrd)]) == 0
    with open(mcap, "rb") as f:
        runs = [(m.log_time, d) for s, c, m, d in make_reader(f, decoder_factories=[DecoderFactory()])
                .iter_decoded_messages() if c.topic == "/lab/run"]
    t = np.array([d.time_s for _, d in runs])
    err = np.array([np.subtract(d.position, d.reference) for _, d in runs])
    assert np.all(np.diff(t) > 0) and [lt for lt, _ in runs] == [round(x * 1e9) for x in t]
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    data = json.loads(js.read_text())
    np.testing.assert_allclose(rms, [data["rms_m"][a] for a in "xyz"], rtol=1e-12)
    from rerun.chunk import RrdReader
    entities = {chunk.entity_path for chunk in RrdReader(str(rrd)).store().stream()}
    assert {"/world/rov1/truth", "/world/rov1/reference", "/world/truth_path"} <= entities
