"""rov-lab linearize: the Jacobian against finite differences of the plant itself, and the frames' controllability."""
from __future__ import annotations

import numpy as np
import pytest

from gcs_tools.lab.linearize import controllability, dof_models, linearize
from sim import Plant, load_vehicle


def _plant_state(p: Plant) -> np.ndarray:
    return np.concatenate([p.eta, p.nu])


def test_jacobian_matches_finite_differences_of_the_plant():
    """Columns of A against one tiny RK4 step of the numba plant from perturbed states (an independent path)."""
    model = load_vehicle("bluerov2_heavy")
    lin = linearize(model, depth=5.0)
    A = lin["A"]
    dt, delta = 1e-4, 1e-4
    x0 = lin["x0"]
    base = Plant(model, sensors=False)
    # The plant's thrusters start at zero thrust: the trimmed tau0 is missing, but it is the same constant
    # in every run, so it cancels in the difference.
    base.reset(eta=x0[:6], nu=x0[6:])
    base.step(dt, np.zeros(8))
    x_base = _plant_state(base)
    for j in [3, 4, 6, 7, 8, 9, 10, 11]:          # attitude and velocity columns (position columns are zero)
        p = Plant(model, sensors=False)
        x = x0.copy()
        x[j] += delta
        p.reset(eta=x[:6], nu=x[6:])
        p.step(dt, np.zeros(8))
        col = ((_plant_state(p) - x_base) / delta - np.eye(12)[j]) / dt
        assert np.allclose(col, A[:, j], atol=2e-2 * max(1.0, np.max(np.abs(A[:, j])))), (j, col, A[:, j])
    assert np.allclose(A[:, :3], 0.0, atol=1e-6)   # no dependence on position when fully submerged


def test_input_matrix_is_the_inverse_inertia_and_the_models_are_second_order():
    model = load_vehicle("bluerov2_heavy")
    lin = linearize(model)
    assert np.allclose(lin["B"][6:], np.linalg.inv(model.M), rtol=1e-6, atol=1e-9)
    assert np.allclose(lin["residual"], 0.0, atol=1e-9)     # the trim holds it at rest
    models = dof_models(lin)
    # Roll and pitch have restoring stiffness BG * B / I (Fossen 2021 eq. 4.6); translation none.
    assert models["roll"]["c"] > 0 and models["pitch"]["c"] > 0
    assert models["x"]["c"] == pytest.approx(0.0, abs=1e-6)
    assert models["x"]["d"] == pytest.approx(model.D_lin[0, 0] / model.M[0, 0], rel=0.05)
    assert len(models["z"]["den"]) == 3


@pytest.mark.parametrize("vehicle, rank, coupled", [("bluerov2_heavy", 6, []), ("paper_5thruster", 5, [["y", "roll"]]),
                                                    ("bluerov2", 5, [["x", "pitch"]])])
def test_controllability_names_the_coupled_dofs(vehicle, rank, coupled):
    c = controllability(linearize(vehicle))
    assert c["rank"] == rank
    assert [g["dofs"] for g in c["coupled"]] == coupled
