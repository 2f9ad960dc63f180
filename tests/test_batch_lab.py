"""The batched fast path (sim/sitl/batch_lab.py) against its reference: n scalar LabVehicles on true-state feedback."""
from __future__ import annotations

import numpy as np
import pytest

from sim.sitl.batch_lab import BatchLabVehicle
from sim.sitl.lab import DOFS, LabVehicle

CURRENTS = np.array([[0.0, 0.0, 0.0], [0.2, -0.1, 0.0], [-0.15, 0.25, 0.05]])
START = np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.0])
STEP = np.array([1.0, -0.5, 0.5, 0.0, 0.0, np.radians(20.0)])


@pytest.mark.parametrize("structure", [0, 1])
def test_the_batch_flies_as_the_scalar_lab_vehicles(structure):
    batch = BatchLabVehicle(n=len(CURRENTS), current=CURRENTS, param_values={"CTL_STRUCTURE": structure})
    batch.hold(START)
    first = batch.run(1.0)
    batch.hold(START + STEP * np.arange(1, 4)[:, None] / 3.0)      # each vehicle its own step
    second = batch.run(3.0)
    for i, current in enumerate(CURRENTS):
        v = LabVehicle(feedback="truth", current=current, align_s=0.0, param_values={"CTL_STRUCTURE": structure})
        v.hold(START, DOFS)
        a = v.run(1.0)
        v.hold(START + STEP * (i + 1) / 3.0, DOFS)
        b = v.run(3.0)
        np.testing.assert_allclose(first["eta"][:, i], a["eta"], rtol=0, atol=1e-9)
        np.testing.assert_allclose(second["eta"][:, i], b["eta"], rtol=0, atol=1e-9)
        moved = b["eta"][-1] - START
        assert np.all(np.abs(moved[:3] - STEP[:3] * (i + 1) / 3.0) < 0.1)    # the step was flown, not stood still
