"""rov-lab helix|step|sweep --mcap/--rrd: each run of the command read back with the mcap reader and Rerun's reader
equals the figures the command reports from the same arrays (RMS of the helix, end errors of the steps, the sweep's
settled runs inside their band), one channel and one entity tree per run."""
from __future__ import annotations

import json
import math
from collections import defaultdict

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from gcs_tools.angles import angle_error, unwrap
from gcs_tools.lab.cli import main

pytestmark = pytest.mark.slow
DOFS = ("x", "y", "z", "roll", "pitch", "yaw")


def lab_runs(path) -> dict[str, list]:
    """Run name -> [(log_time, rov.lab.Run)] from the /lab/<name>/run channels of an MCAP file."""
    runs = defaultdict(list)
    with open(path, "rb") as f:
        for _, channel, message, decoded in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            parts = channel.topic.split("/")
            if len(parts) == 4 and parts[1] == "lab" and parts[3] == "run":
                runs[parts[2]].append((message.log_time, decoded))
    return dict(runs)


def rrd_entities(path) -> dict[str, list]:
    """Entity path -> its record batches (as dicts), read with Rerun's reader."""
    from rerun.chunk import RrdReader
    out = defaultdict(list)
    for chunk in RrdReader(str(path)).store().stream():
        out[chunk.entity_path].append(chunk.to_record_batch().to_pydict())
    return dict(out)


def rrd_translations(batches) -> np.ndarray:
    rows = [(t.value, row[0]) for b in batches for t, row in zip(b["sim_time"], b["Transform3D:translation"])]
    return np.array([p for _, p in sorted(rows, key=lambda r: r[0])], dtype=np.float32)


def test_helix_writes_its_run_as_mcap_and_rrd(tmp_path):
    mcap, rrd, js = tmp_path / "helix.mcap", tmp_path / "helix.rrd", tmp_path / "helix.json"
    assert main(["helix", "--out", str(tmp_path / "out"), "--json", str(js), "--quiet", "--radius", "3",
                 "--depth-per-rad", "0.1", "--turns", "0.5", "--current", "0.1", "0.05", "0.02",
                 "--mcap", str(mcap), "--rrd", str(rrd)]) == 0
    runs = lab_runs(mcap)["helix"]
    t = np.array([d.time_s for _, d in runs])
    err = np.array([np.subtract(d.position, d.reference) for _, d in runs])
    assert np.all(np.diff(t) > 0) and [lt for lt, _ in runs] == [round(x * 1e9) for x in t]
    rms = np.sqrt(np.mean(err ** 2, axis=0))
    data = json.loads(js.read_text())
    np.testing.assert_allclose(rms, [data["rms_m"][a] for a in "xyz"], rtol=1e-12)
    entities = rrd_entities(rrd)
    assert {"/world/helix/truth", "/world/helix/reference", "/world/helix/truth_path"} <= set(entities)
    np.testing.assert_array_equal(rrd_translations(entities["/world/helix/truth"]),
                                  np.array([d.position for _, d in runs], dtype=np.float32))


def test_step_writes_every_run_and_its_end_error_is_the_reported_one(tmp_path):
    mcap, rrd, js = tmp_path / "step.mcap", tmp_path / "step.rrd", tmp_path / "step.json"
    assert main(["step", "--feedback", "truth", "--out", str(tmp_path / "out"), "--json", str(js), "--quiet",
                 "--mcap", str(mcap), "--rrd", str(rrd)]) == 0
    data = json.loads(js.read_text())
    runs = lab_runs(mcap)
    assert set(runs) == {*(f"table3_{d}" for d in DOFS), "fig8a_on", "fig8a_off", "fig8b_3", "fig8b_6"}
    for k, d in enumerate(DOFS):
        last = runs[f"table3_{d}"][-1][1]
        pose, ref = [*last.position, *last.attitude], [*last.reference, *last.reference_attitude]
        assert pose[k] - ref[k] == pytest.approx(data[d]["truth_end_error_m"], abs=1e-12)
    # the attitude step (Fig. 8a) with the controllers on ends near its set-point, with them off it does not
    on, off = runs["fig8a_on"][-1][1], runs["fig8a_off"][-1][1]
    assert max(abs(a - r) for a, r in zip(on.attitude, on.reference_attitude)) < math.radians(1.0)
    assert max(abs(a - r) for a, r in zip(off.attitude, off.reference_attitude)) > math.radians(5.0)
    entities = rrd_entities(rrd)
    for name in runs:
        assert {f"/world/{name}/truth", f"/world/{name}/reference", f"/{name}/dof/yaw"} <= set(entities)
        np.testing.assert_array_equal(rrd_translations(entities[f"/world/{name}/truth"]),
                                      np.array([m.position for _, m in runs[name]], dtype=np.float32))


def test_sweep_writes_one_run_per_set_point_and_the_settled_ones_end_in_their_band(tmp_path):
    mcap, js = tmp_path / "sweep.mcap", tmp_path / "sweep.json"
    assert main(["sweep", "--feedback", "truth", "--axes", "z", "--out", str(tmp_path / "out"), "--json", str(js),
                 "--quiet", "--mcap", str(mcap)]) == 0
    data = json.loads(js.read_text())
    runs = lab_runs(mcap)
    assert set(runs) == {f"sweep_z_{r['size']:+g}" for r in data["runs"]} and len(runs) == 17
    for r in data["runs"]:
        rows = runs[f"sweep_z_{r['size']:+g}"]
        assert rows[-1][1].time_s == pytest.approx(r["duration_s"], abs=1e-9)
        first = rows[0][1]
        assert first.reference[2] - first.position[2] == pytest.approx(r["size"], abs=0.05)   # the step asked for
        if r["settled"]:
            assert abs(rows[-1][1].position[2] - rows[-1][1].reference[2]) <= r["size"] * data["settings"]["band_pct"] / 100


def test_a_connected_flight_records_each_step_it_scores(tmp_path):
    """rov-lab step --connect|--in-process --mcap/--rrd (here --in-process: connected.py's flight on our vehicle in
    this process): a run per step on the vehicle's simulated time, whose positions are the truth the JSON's series
    were sampled from, and whose reference is the step's target."""
    mcap, rrd, js = tmp_path / "step.mcap", tmp_path / "step.rrd", tmp_path / "step.json"
    assert main(["step", "--in-process", "--steps", "z", "yaw", "--step-s", "6", "--hold-s", "2", "--out",
                 str(tmp_path / "out"), "--json", str(js), "--quiet", "--mcap", str(mcap), "--rrd", str(rrd)]) == 0
    data = json.loads(js.read_text())
    runs = lab_runs(mcap)
    assert set(runs) == {"step_z", "step_yaw"}
    for dof, k in (("z", 2), ("yaw", 5)):
        t = np.array([d.time_s for _, d in runs[f"step_{dof}"]])
        pose = np.array([[*d.position, *d.attitude] for _, d in runs[f"step_{dof}"]])
        ref = np.array([[*d.reference, *d.reference_attitude] for _, d in runs[f"step_{dof}"]])
        assert t[0] >= 0 and np.all(np.diff(t) > 0) and t[-1] > 5.0
        series = data[dof]["series"]
        at = np.searchsorted(t, series["t"])
        psi0 = math.radians(data[dof]["initial"])                      # connected.py scores the unwrapped yaw
        y = pose[at, k] if dof == "z" else np.degrees(psi0 + unwrap(angle_error(pose[at, k], psi0)))
        np.testing.assert_allclose(y, series["y"], atol=1e-9)           # the very truth the step was scored on
        target = series["target"] if dof == "z" else math.radians(series["target"])
        assert ref[0, k] == pytest.approx(target, abs=1e-9) or dof == "yaw" and \
            abs(math.remainder(ref[0, k] - target, 2 * math.pi)) < 1e-9
        assert np.all(ref == ref[0])                                     # a held set-point
        assert abs(pose[-1, k] - ref[0, k]) < abs(pose[0, k] - ref[0, k])  # it moved towards it
    entities = rrd_entities(rrd)
    np.testing.assert_array_equal(rrd_translations(entities["/world/step_z/truth"]),
                                  np.array([d.position for _, d in runs["step_z"]], dtype=np.float32))
