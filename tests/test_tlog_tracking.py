"""`rov-gcs plot FILE.tlog` scores the same segment as `rov-gcs plot` of a recording of the same flight (armed in
AUTO, else armed in GUIDED, else armed; every sample with --all-modes), so the two reports of one flight agree:
before, the tlog's figures took every sample when there was no AUTO, the dive to the start and the idle time
disarmed included (z RMS 0.72 m against the recording's 0.017 m on the walkthrough's goto)."""
from __future__ import annotations

import numpy as np
import pytest

from gcs_tools import tlog

GUIDED, AUTO, MANUAL = 4, 3, 19


def _log(modes):
    """A tlog's arrays: the set-point 5 m ahead from t = 10 s, the estimate there only while armed in GUIDED."""
    t = np.arange(0.0, 60.0, 0.5)
    target = np.column_stack([t, np.where(t >= 10, 5.0, 0.0), 0 * t, 0 * t + 3.0])
    flying = (t >= 20) & (t < 40)
    position = np.column_stack([t, np.where(flying, 5.02, 0.0), 0 * t, np.where(flying, 3.0, 0.0)])
    return {"target": target, "position": position, "mode": np.array(modes, dtype=float), "events": [], "sysid": 1}


def test_the_guided_and_armed_segment_is_scored_without_auto():
    track = tlog.tracking(_log([(0, MANUAL, 0), (5, GUIDED, 0), (20, GUIDED, 1), (40, GUIDED, 0)]))
    assert track["modes"] == "guided" and track["segment"] == "GUIDED and armed, 20.0-39.5 s"
    merit = tlog.figures_of_merit(track)
    assert merit["rms_x_m"] == pytest.approx(0.02) and merit["rms_z_m"] == pytest.approx(0.0)
    assert merit["segment"] == track["segment"]


def test_auto_wins_over_guided_and_all_modes_keeps_every_sample():
    log = _log([(0, GUIDED, 1), (30, AUTO, 1), (40, AUTO, 0)])
    assert tlog.tracking(log)["modes"] == "auto" and tlog.tracking(log)["segment"].startswith("AUTO and armed, 30.0")
    every = tlog.tracking(log, all_modes=True)
    assert every["modes"] == "all" and len(every["t"]) == 120


def test_nothing_armed_falls_back_to_every_sample():
    assert tlog.tracking(_log([(0, MANUAL, 0)]))["modes"] == "all"
