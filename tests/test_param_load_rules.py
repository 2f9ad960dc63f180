"""One parameter-file load rule, held equal on both sides: the vehicle's (autopilot/params/files.py check + plan,
Params.load_file, `rov-vehicle --params`) and the ground's (gcs_tools/paramfile.py plan_load, `rov-gcs param
load`), which judges a file against the vehicle's PARAM_VALUE list: whole file checked first, read-only entries
skipped with a note, the changes reported."""
from __future__ import annotations

import pytest

from autopilot.params import Params
from autopilot.params.docs import DEFAULTS_PATH
from autopilot.params.files import ParamFileError as VehicleFileError
from gcs_tools import paramfile
from sim.sitl import sitl_definitions

DEFINITIONS = sitl_definitions("bluerov2_heavy")


def fresh_vehicle(tmp_path) -> Params:
    return Params(definitions=DEFINITIONS, store=tmp_path / "store")     # STAT_BOOTCNT 1 after this boot


def as_param_values(p: Params) -> dict[str, tuple[float, int]]:
    """What a ground station's param_fetch sees: every PARAM_VALUE, (value, MAV_PARAM_TYPE)."""
    return {n: (float(v), int(p.definition(n).type)) for n, v in p.items()}


def both_sides(tmp_path, text: str, name: str = "f.parm"):
    """(vehicle outcome, ground outcome) of loading `text` on two fresh vehicles: (changed, skipped) or "refused"."""
    path = tmp_path / name
    path.write_text(text)
    vehicle = fresh_vehicle(tmp_path / "a")
    try:
        r = vehicle.load_file(path)
        on_vehicle = (r.changed, r.skipped_read_only)
    except VehicleFileError:
        on_vehicle = "refused"
    ground_view = fresh_vehicle(tmp_path / "b")
    try:
        plan = paramfile.plan_load(paramfile.read(path), as_param_values(ground_view), str(path))
        on_ground = (tuple(sorted(plan.changes)), plan.skipped_read_only)
    except paramfile.ParamFileError:
        on_ground = "refused"
    vehicle.close()
    ground_view.close()
    return on_vehicle, on_ground


def test_the_ground_knows_the_vehicles_read_only_parameters():
    assert paramfile.READ_ONLY == {d.name for d in DEFINITIONS if d.read_only}


def test_defaults_apply_cleanly_on_a_fresh_vehicle_with_the_boot_count_skipped(tmp_path):
    on_vehicle, on_ground = both_sides(tmp_path, DEFAULTS_PATH.read_text())
    assert on_vehicle == on_ground == ((), ("STAT_BOOTCNT",))


@pytest.mark.parametrize("text", [
    "FS_GCS_TIMEOUT 60\nSTAT_BOOTCNT 42\nSYSID_SW_TYPE 40\n",          # a saved file: statistic skipped, 1 change
    "FS_GCS_TIMEOUT 60\nFS_GCS_ENABLE 3\nPSC_POSZ_P 2.5\n",              # three changes
    "FS_GCS_TIMEOUT 5\n",                                              # equal: nothing to do
    "FS_GCS_TIMEOUT 60\nNO_SUCH_PARAM 1\n",                            # unknown name: the whole file refused
    "FS_GCS_TIMEOUT 60\nFS_GCS_ENABLE 2.5\n",                          # a fraction for an integer: refused
    "FS_GCS_TIMEOUT 60\nFS_GCS_TIMEOUT 30\n",                          # a duplicate: refused
])
def test_vehicle_and_ground_judge_a_file_alike(tmp_path, text):
    on_vehicle, on_ground = both_sides(tmp_path, text)
    assert on_vehicle == on_ground


def test_a_qgc_file_with_another_type_is_refused_on_both_sides(tmp_path):
    text = "# QGC\n1\t1\tFS_GCS_ENABLE\t2\t9\n"                          # REAL32 for an INT8
    assert both_sides(tmp_path, text, "f.params") == ("refused", "refused")


def test_ranges_are_the_vehicles_to_judge(tmp_path):
    # PARAM_VALUE carries no range: the ground plans the change and the vehicle refuses it on PARAM_SET (the
    # ground's load then restores what it set); the vehicle's own load refuses the file at once.
    on_vehicle, on_ground = both_sides(tmp_path, "FS_GCS_TIMEOUT 500\n")
    assert on_vehicle == "refused" and on_ground == (("FS_GCS_TIMEOUT",), ())
