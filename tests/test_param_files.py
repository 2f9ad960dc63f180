"""Parameter files: .parm (MAVProxy / Mission Planner) and QGC .params, read, checked, applied, saved."""
from pathlib import Path

import pytest

from autopilot.params import ParamDef, ParamFileError, Params, ParamType, core, files

ROOT = Path(__file__).resolve().parents[1]
T = ParamType

# A few values whose text forms are awkward: tiny, negative, long fractions, large integers.
EXTRA = (ParamDef("ZZ_TINY", T.REAL32, 1e-7, 0.0, 1.0, "", "a small noise figure"),
         ParamDef("ZZ_NEG", T.INT16, -300, -1000, 1000, "", "a negative integer"),
         ParamDef("ZZ_BIG", T.INT32, 2_000_000_000, 0, 2**31 - 1, "", "a large integer"))


def params():
    return Params(core.PARAMS + EXTRA)


def changed(p):
    p["FS_GCS_TIMEOUT"] = 3.25
    p["FRAME_CONFIG"] = 7
    p["ZZ_TINY"] = 1.2345678901234e-6
    p["ZZ_NEG"] = -17
    p["SURFACE_DEPTH"] = -0.1 + -0.2          # 0.30000000000000004: %f would lose it
    p["WPNAV_SPEED"] = 100 / 3
    return p


@pytest.mark.parametrize("name", ["saved.parm", "saved.param", "saved.params"])
def test_save_then_load_round_trips_exactly(tmp_path, name):
    source = changed(params())
    path = tmp_path / name
    source.save_file(path)
    target = params()
    result = target.load_file(path)
    assert dict(target.items()) == dict(source.items())
    assert all(type(target[n]) is type(source[n]) for n in source.names())
    assert "FRAME_CONFIG" in result.changed and result.reboot_required == ("FRAME_CONFIG",)


def test_parm_is_saved_sorted_in_mavproxy_format(tmp_path):
    p = changed(params())
    p.save_file(tmp_path / "x.parm")
    lines = (tmp_path / "x.parm").read_text().splitlines()
    assert [line.split()[0] for line in lines] == sorted(p.names())
    assert "FS_GCS_TIMEOUT   3.250000" in lines          # "%-16.16s %f"
    assert "FRAME_CONFIG     7" in lines
    assert "SURFACE_DEPTH    -0.30000000000000004" in lines


def test_qgc_params_have_header_tabs_and_mav_param_types(tmp_path):
    p = params()
    p["MAV_SYSID"] = 7
    p.save_file(tmp_path / "x.params")
    text = (tmp_path / "x.params").read_text()
    assert text.startswith("# Onboard parameters for Vehicle 7\n")
    rows = [line.split("\t") for line in text.splitlines() if not line.startswith("#")]
    by_name = {r[2]: r for r in rows}
    assert all(len(r) == 5 and r[0] == "7" and r[1] == "1" for r in rows)
    assert by_name["FS_GCS_TIMEOUT"][4] == "9" and by_name["FRAME_CONFIG"][4] == "2"
    assert by_name["MAV_SYSID"][4] == "4" and by_name["ARMING_CHECK"][4] == "6"


def test_parm_reader_takes_spaces_commas_tabs_comments_and_hex(tmp_path):
    path = tmp_path / "mixed.parm"
    path.write_text("# a comment\n\nFS_GCS_TIMEOUT,2.5\nFS_GCS_ENABLE\t3   # inline comment\n"
                    "ARMING_CHECK 0x1F\r\n  WPNAV_SPEED   1e2\nZZ_NEG -0x10\n")
    p = params()
    result = p.load_file(path)
    assert (p["FS_GCS_TIMEOUT"], p["FS_GCS_ENABLE"], p["ARMING_CHECK"], p["WPNAV_SPEED"], p["ZZ_NEG"]) \
        == (2.5, 3, 31, 100.0, -16)
    assert result.changed == ("ARMING_CHECK", "FS_GCS_ENABLE", "FS_GCS_TIMEOUT", "WPNAV_SPEED", "ZZ_NEG")


def test_a_bad_parm_is_refused_with_every_line_number_and_changes_nothing(tmp_path):
    path = tmp_path / "bad.parm"
    path.write_text("FS_GCS_TIMEOUT 2.0\n"        # 1 fine on its own
                    "NOT_A_PARAM 1\n"             # 2 unknown
                    "FS_GCS_ENABLE 9\n"           # 3 out of range
                    "WPNAV_SPEED nan\n"           # 4 NaN
                    "WPNAV_RADIUS inf\n"          # 5 Inf
                    "FRAME_CONFIG 2.5\n"          # 6 fraction for an integer
                    "just_one_field\n"            # 7 syntax
                    "SURFACE_DEPTH abc\n"         # 8 not a number
                    "FS_GCS_TIMEOUT 3.0\n"        # 9 duplicate
                    "BATT_FS_LOW_ACT 1\n")        # 10 not one of the enum's values
    p = params()
    heard = []
    p.subscribe(lambda n, v: heard.append(n))
    before = dict(p.items())
    with pytest.raises(ParamFileError) as info:
        p.load_file(path)
    assert [n for n, _ in info.value.problems] == [2, 3, 4, 5, 6, 7, 8, 9, 10]
    message = str(info.value)
    for text in ("line 2: unknown parameter 'NOT_A_PARAM'", "line 3: FS_GCS_ENABLE: 9 is outside its range",
                 "line 4: WPNAV_SPEED: nan", "line 5: WPNAV_RADIUS: inf", "line 6: FRAME_CONFIG: 2.5 is not an",
                 "line 7: expected 'NAME VALUE'", "line 8: SURFACE_DEPTH: value 'abc'",
                 "line 9: FS_GCS_TIMEOUT appears again (first on line 1)", "line 10: BATT_FS_LOW_ACT"):
        assert text in message
    assert isinstance(info.value, ValueError) and "nothing applied" in message
    assert dict(p.items()) == before and heard == []


def test_a_bad_qgc_file_is_refused_with_line_numbers(tmp_path):
    path = tmp_path / "bad.params"
    path.write_text("# header\n"
                    "1\t1\tFS_GCS_TIMEOUT\t2.0\t9\n"   # 2 fine
                    "1\t1\tFRAME_CONFIG\t7\t9\n"       # 3 type differs from the definition's
                    "1\t1\tWPNAV_SPEED\t40\t3\n"       # 4 a MAV_PARAM_TYPE we do not use
                    "1\t1\tWPNAV_SPEED\n"              # 5 too few fields
                    "x\t1\tWPNAV_RADIUS\t40\t9\n")     # 6 sysid not a number
    p = params()
    with pytest.raises(ParamFileError) as info:
        p.load_file(path)
    assert [n for n, _ in info.value.problems] == [3, 4, 5, 6]
    assert "FRAME_CONFIG: type 9 in the file, but the parameter is INT8 (2)" in str(info.value)
    assert p["FS_GCS_TIMEOUT"] == 5.0


def test_non_utf8_and_unreadable_files_are_reported(tmp_path):
    path = tmp_path / "binary.parm"
    path.write_bytes(b"FS_GCS_TIMEOUT 2\n\xff\xfe\x00junk\n")
    with pytest.raises(ParamFileError, match="line 2: not UTF-8"):
        params().load_file(path)
    with pytest.raises(ParamFileError, match="cannot read"):
        params().load_file(tmp_path / "missing.parm")


def test_read_only_values_in_a_file_are_skipped_not_applied(tmp_path):
    path = tmp_path / "stats.parm"
    path.write_text("STAT_BOOTCNT 42\nSYSID_SW_TYPE 40\nFS_GCS_TIMEOUT 4\n")
    p = params()
    result = p.load_file(path)
    assert p["STAT_BOOTCNT"] == 0 and p["FS_GCS_TIMEOUT"] == 4.0
    assert result.skipped_read_only == ("STAT_BOOTCNT",) and result.changed == ("FS_GCS_TIMEOUT",)


def test_unknown_extensions_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown parameter file type"):
        params().save_file(tmp_path / "x.txt")
    assert not (tmp_path / "x.txt").exists()


def test_parse_value_forms():
    assert files.parse_value("0x10") == 16 and files.parse_value("-0X0a") == -10
    assert files.parse_value("12") == 12 and type(files.parse_value("12")) is int
    assert files.parse_value("1.5e3") == 1500.0
    with pytest.raises(ValueError):
        files.parse_value("twelve")


# params/ardusub_*.parm are for the real ArduSub (docs/ardupilot.md), not our autopilot: tests/test_ardupilot_json.py
@pytest.mark.parametrize("path", sorted(p for p in (ROOT / "params").glob("*.parm") if not p.name.startswith("ardusub_")),
                         ids=lambda p: p.name)
def test_every_checked_in_parameter_file_loads(path):
    p = Params()
    p.load_file(path)
