"""BatchPlant: N vehicles stepped together behave exactly as N separate Plants."""
import numpy as np
import pytest

from sim import BatchPlant, CurrentVariation, Plant, load_vehicle

DT = 0.005
HEAVY = load_vehicle("bluerov2_heavy")


def test_batch_equals_separate_plants():
    n = 5
    rng = np.random.default_rng(4)
    eta0 = np.column_stack([rng.normal(size=(n, 2)), rng.uniform(3, 10, n), rng.uniform(-0.3, 0.3, (n, 3))])
    currents = rng.normal(0, 0.2, (n, 3))
    U = rng.uniform(-1, 1, (n, 8))
    batch = BatchPlant(HEAVY, n, current=currents, seafloor_depth=12.0)
    batch.reset(eta=eta0)
    singles = []
    for i in range(n):
        p = Plant(HEAVY, current=currents[i], seafloor_depth=12.0, sensors=False)
        p.reset(eta=eta0[i])
        singles.append(p)
    for _ in range(400):
        batch.step(DT, U)
        for i, p in enumerate(singles):
            p.step(DT, U[i])
    for i, p in enumerate(singles):
        np.testing.assert_array_equal(batch.states[i], p.state_vector)
        np.testing.assert_allclose(batch.eta[i], p.eta, atol=1e-12)
        assert batch.current_a[i] == pytest.approx(float(np.sum(p.truth().current_a)))
    assert batch.t == pytest.approx(singles[0].t)
    assert np.ptp(batch.position_ned[:, 0]) > 0.1          # the vehicles really went different ways


def test_one_command_for_all_and_seeded_variation():
    var = CurrentVariation(0.05, 3.0)
    a = BatchPlant(HEAVY, 3, seed=9, current=(0.2, 0, 0), current_variation=var)
    b = BatchPlant(HEAVY, 3, seed=9, current=(0.2, 0, 0), current_variation=var)
    for plant in (a, b):
        plant.reset(eta=[0, 0, 5, 0, 0, 0])
        for _ in range(200):
            plant.step(DT, np.full(8, 0.1))
    np.testing.assert_array_equal(a.states, b.states)
    assert not np.allclose(a.states[0], a.states[1])        # each vehicle sees its own current


def test_bad_input_is_refused_and_changes_nothing():
    batch = BatchPlant(HEAVY, 4)
    batch.reset(eta=[0, 0, 5, 0, 0, 0])
    batch.step(DT, np.full(8, 0.5))
    before = batch.states
    U = np.zeros((4, 8))
    U[2, 3] = np.nan
    for dt, u in ((DT, U), (DT, np.zeros((3, 8))), (-DT, np.zeros(8))):
        with pytest.raises(ValueError):
            batch.step(dt, u)
    np.testing.assert_array_equal(batch.states, before)
    with pytest.raises(ValueError):
        BatchPlant(HEAVY, 0)
    with pytest.raises(ValueError):
        BatchPlant(HEAVY, 2, current=np.zeros((3, 3)))
