"""Vehicle files: the shipped models load with the published figures; broken files are refused clearly."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from sim import VehicleFileError, load_vehicle, vehicle_names
from sim.vehicle import VEHICLE_DIR

HEAVY_TEXT = (VEHICLE_DIR / "bluerov2_heavy.toml").read_text()


def test_shipped_vehicles_load():
    assert {"bluerov2_heavy", "bluerov2", "paper_5thruster"} <= set(vehicle_names())
    for name, n in (("bluerov2_heavy", 8), ("bluerov2", 6), ("paper_5thruster", 5)):
        v = load_vehicle(name)
        assert len(v.thrusters) == n and v.configuration_matrix().shape == (6, n)
        assert np.all(np.linalg.eigvalsh(v.M) > 0) and np.allclose(v.M, v.M.T)


def test_heavy_figures_and_configuration_matrix():
    v = load_vehicle("bluerov2_heavy")
    assert v.B == pytest.approx(131.59, abs=0.01) and v.W - v.B == pytest.approx(0.98, abs=0.01)
    sv = np.linalg.svd(v.configuration_matrix(), compute_uv=False)
    np.testing.assert_allclose(sv, [2.00, 1.42, 1.42, 0.434, 0.378, 0.240], atol=0.006)
    # column = [e; r x e] for a thruster computed by hand: T5 at (0.12, 0.218, 0) pushing up (0, 0, -1)
    np.testing.assert_allclose(v.configuration_matrix()[:, 4], [0, 0, -1, -0.218, 0.12, 0], atol=1e-12)


def test_standard_bluerov2_cannot_pitch():
    T = load_vehicle("bluerov2").configuration_matrix()
    assert np.linalg.matrix_rank(T) == 5
    # the verticals sit on the pitch axis, so the only pitch moment is the horizontals' surge thrust
    # acting 0.085 m below CO: M = 0.085 X for every wrench, pitch is not independently actuated
    np.testing.assert_allclose(T[4], 0.085 * T[0], atol=1e-12)


def test_paper_layout_locks_sway_and_roll():
    v = load_vehicle("paper_5thruster")
    T = v.configuration_matrix()
    assert np.linalg.matrix_rank(T) == 5
    beta, delta = np.radians(30.0), 0.15
    rng = np.random.default_rng(1)
    for f in rng.uniform(-30, 30, size=(20, 5)):
        tau = T @ f
        assert tau[3] == pytest.approx(delta / np.sin(beta) * tau[1], abs=1e-9)   # K = (delta / sin beta) Y
    # X, Z, M, N independently reachable
    assert np.linalg.matrix_rank(T[[0, 2, 4, 5]]) == 4


def test_load_by_path_equals_by_name(tmp_path):
    p = tmp_path / "copy.toml"
    p.write_text(HEAVY_TEXT)
    a, b = load_vehicle(p), load_vehicle("bluerov2_heavy")
    assert a.path == str(p) and a.name == b.name and a.mass == b.mass
    np.testing.assert_array_equal(a.M, b.M)
    np.testing.assert_array_equal(a.configuration_matrix(), b.configuration_matrix())


def _broken(tmp_path, text) -> Path:
    p = tmp_path / "broken.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("old,new,key,problem", [
    ("mass = 13.5 ", "masss = 13.5 ", "body", "unknown key"),
    ("mass = 13.5 ", "mass = -13.5 ", "body.mass", "> 0"),
    ("volume = 0.0134 ", "volume = nan ", "body.volume", "finite"),
    ("r_B = [0.0, 0.0, -0.01]", "r_B = [0.0, -0.01]", "body.r_B", "shape"),
    ("[0.0, 0.23, 0.0]", "[0.1, 0.23, 0.0]", "body.inertia", "symmetric"),
    ("added_mass = [6.36,", "added_mass = [-60.36,", "added_mass", "semi-definite"),
    ("D_quad = [141.0, 217.0, 190.0, 1.19, 0.47, 1.5]", "D_quad = [141.0, 217.0, inf, 1.19, 0.47, 1.5]",
     "D_quad", "finite"),
    ("direction = [0.0, 0.0, -1.0]\n\n[[thrusters]]\nname = \"T6\"",
     "direction = [0.0, 0.0, -2.0]\n\n[[thrusters]]\nname = \"T6\"", "thrusters.T5.direction", "unit vector"),
    ("deadband = 0.07 ", "deadband = 1.5 ", "deadband", "below 1"),
    ("name = \"T8\"", "name = \"T7\"", "thrusters", "unique"),
    ("[hydrodynamics]", "[hydrodynamic]", "top level", "unknown key"),
])
def test_broken_files_are_refused_with_file_key_and_problem(tmp_path, old, new, key, problem):
    assert old in HEAVY_TEXT
    p = _broken(tmp_path, HEAVY_TEXT.replace(old, new, 1))
    with pytest.raises(VehicleFileError) as err:
        load_vehicle(p)
    msg = str(err.value)
    assert str(p) in msg and key in msg and problem in msg, msg
    assert isinstance(err.value, ValueError)


def test_not_toml_and_missing_file(tmp_path):
    p = _broken(tmp_path, "mass = = 3\n")
    with pytest.raises(VehicleFileError, match="not valid TOML"):
        load_vehicle(p)
    with pytest.raises(VehicleFileError, match="no such vehicle file.*bluerov2_heavy"):
        load_vehicle("no_such_rov")


def test_missing_thruster_key_without_defaults(tmp_path):
    text = HEAVY_TEXT.replace("max_current_a = 24.3 ", "# removed ")
    with pytest.raises(VehicleFileError, match=r"thrusters\[0\].*max_current_a"):
        load_vehicle(_broken(tmp_path, text))


def test_mass_matrix_must_be_positive_definite():
    v = load_vehicle("bluerov2_heavy")
    # r_G far off CO with a tiny inertia about CG is fine physically; a negative added mass on heave
    # larger than m makes M indefinite and must be refused even when built in code.
    with pytest.raises(VehicleFileError, match="semi-definite|positive definite"):
        dataclasses.replace(v, added_mass=np.diag([6.36, 7.12, -20.0, 0.189, 0.135, 0.222]))
    with pytest.raises(VehicleFileError, match="inertia.*positive definite"):
        dataclasses.replace(v, inertia=np.diag([0.26, -0.23, 0.37]))
