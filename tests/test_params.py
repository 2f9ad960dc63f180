"""Parameter definitions, the registry and the Params object (in memory; persistence is test_param_store.py)."""
import math
import sys
import textwrap

import pytest

from autopilot.params import ParamDef, ParamDefinitionError, Params, ParamType, UnknownParameterError, core, registry

T = ParamType


def test_param_types_carry_mavlink_numbers():
    from pymavlink.dialects.v20 import common as mavlink
    assert (T.INT8, T.INT16, T.INT32, T.REAL32) == (2, 4, 6, 9)
    assert T.REAL32 == mavlink.MAV_PARAM_TYPE_REAL32 and T.INT16 == mavlink.MAV_PARAM_TYPE_INT16
    assert T.INT8.c_range == (-128, 127) and not T.REAL32.is_integer


@pytest.mark.parametrize("kw, why", [
    (dict(name="lower"), "name"),
    (dict(name="A" * 17), "name"),
    (dict(name="1ABC"), "name"),
    (dict(name="AB-C"), "name"),
    (dict(default=11), "outside its range"),
    (dict(min=5, max=1, default=3), "range"),
    (dict(type=T.INT8, min=-200), "outside INT8"),
    (dict(type=T.INT8, default=1.5), "not an integer"),
    (dict(default=math.nan), "finite"),
    (dict(max=math.inf), "finite"),
    (dict(description=" "), "description"),
    (dict(values={0: "a", 20: "b"}), "values key"),
    (dict(values={1: "a", 2: "b"}), "not one of its values"),
    (dict(values={0: ""}), "label"),
])
def test_bad_definitions_fail_at_definition(kw, why):
    args = dict(name="GOOD_NAME", type=T.INT16, default=0, min=0, max=10, units="", description="d")
    args.update(kw)
    with pytest.raises(ParamDefinitionError, match=why):
        ParamDef(**args)


def test_definition_stores_ints_for_integer_types_and_floats_for_real():
    d = ParamDef("X", T.INT32, 3.0, 0.0, 10.0, "", "d")
    r = ParamDef("Y", T.REAL32, 3, 0, 10, "m", "d")
    assert type(d.default) is int and type(d.max) is int
    assert type(r.default) is float and type(r.min) is float


def test_core_parameters_have_ardusub_names_and_figures():
    p = Params(core.PARAMS)
    assert p["MAV_SYSID"] == 1 and p["MAV_GCS_SYSID"] == 255
    assert p["FS_GCS_TIMEOUT"] == 5.0 and p["SURFACE_DEPTH"] == -10.0 and p["FS_EKF_THRESH"] == 0.8
    assert p.definition("FRAME_CONFIG").reboot_required and p["FRAME_CONFIG"] == 2
    assert p.definition("FRAME_CONFIG").values[7].startswith("Custom")
    assert p.definition("FS_GCS_ENABLE").values == {0: "Disabled", 1: "Warn only", 2: "Disarm",
                                                    3: "Enter depth hold mode", 4: "Enter surface mode"}
    assert p.definition("STAT_BOOTCNT").read_only and p.definition("SYSID_SW_TYPE").read_only
    assert all(len(n) <= 16 and n == n.upper() for n in p.names())


def test_reads_have_the_parameter_type():
    p = Params(core.PARAMS)
    assert type(p["FS_GCS_ENABLE"]) is int and type(p["FS_GCS_TIMEOUT"]) is float
    p["FS_GCS_TIMEOUT"] = 4          # an int written to a REAL32 reads back as float
    p["FS_GCS_ENABLE"] = 3.0         # an integral float written to an integer type reads back as int
    assert type(p["FS_GCS_TIMEOUT"]) is float and p["FS_GCS_TIMEOUT"] == 4.0
    assert type(p["FS_GCS_ENABLE"]) is int and p["FS_GCS_ENABLE"] == 3


@pytest.mark.parametrize("name, value, why", [
    ("FS_GCS_TIMEOUT", math.nan, "finite"),
    ("FS_GCS_TIMEOUT", math.inf, "finite"),
    ("FS_GCS_TIMEOUT", -math.inf, "finite"),
    ("FS_GCS_TIMEOUT", 1000.0, "outside its range"),
    ("FS_GCS_TIMEOUT", "5", "not a number"),
    ("FS_GCS_TIMEOUT", None, "not a number"),
    ("FS_GCS_ENABLE", 2.5, "not an integer"),
    ("FS_GCS_ENABLE", 5, "outside its range"),
    ("BATT_FS_LOW_ACT", 1, "not one of its values"),
    ("STAT_BOOTCNT", 7, "read-only"),
])
def test_bad_writes_raise_value_error_with_a_reason_and_change_nothing(name, value, why):
    p = Params(core.PARAMS)
    heard = []
    p.subscribe(lambda n, v: heard.append(n))
    before = dict(p.items())
    with pytest.raises(ValueError, match=why):
        p[name] = value
    assert dict(p.items()) == before and heard == []


def test_unknown_name_is_a_key_error_and_a_value_error():
    p = Params(core.PARAMS)
    for action in (lambda: p["NO_SUCH"], lambda: p.__setitem__("NO_SUCH", 1), lambda: p.index("NO_SUCH"),
                   lambda: p.definition("NO_SUCH")):
        with pytest.raises(UnknownParameterError) as info:
            action()
        assert isinstance(info.value, KeyError) and isinstance(info.value, ValueError)
        assert str(info.value) == "unknown parameter 'NO_SUCH'"


def test_force_writes_read_only_values_but_still_checks_range():
    p = Params(core.PARAMS)
    assert p.set("STAT_BOOTCNT", 7, force=True) == 7 and p["STAT_BOOTCNT"] == 7
    with pytest.raises(ValueError, match="range"):
        p.set("STAT_BOOTCNT", -1, force=True)


def test_set_many_is_all_or_nothing_and_lists_every_problem():
    p = Params(core.PARAMS)
    with pytest.raises(ValueError) as info:
        p.set_many({"WPNAV_SPEED": 40.0, "FS_GCS_ENABLE": 9, "BOGUS": 1})
    assert "FS_GCS_ENABLE" in str(info.value) and "BOGUS" in str(info.value)
    assert p["WPNAV_SPEED"] == 50.0
    assert p.set_many({"WPNAV_SPEED": 40, "FS_GCS_ENABLE": 4}) == {"WPNAV_SPEED": 40.0, "FS_GCS_ENABLE": 4}
    assert p["WPNAV_SPEED"] == 40.0 and p["FS_GCS_ENABLE"] == 4


def test_names_are_sorted_and_index_is_position():
    p = Params(core.PARAMS)
    names = p.names()
    assert list(names) == sorted(names) and len(p) == len(names) == len(core.PARAMS)
    assert all(p.index(n) == i for i, n in enumerate(names))
    assert [n for n, _ in p.items()] == list(names) == list(p)


def test_subscribers_hear_changes_only_and_can_filter_and_unsubscribe():
    p = Params(core.PARAMS)
    everything, timeouts = [], []
    stop = p.subscribe(lambda n, v: everything.append((n, v)))
    p.subscribe(lambda n, v: timeouts.append(v), names=["FS_GCS_TIMEOUT"])
    p["FS_GCS_TIMEOUT"] = 3.0
    p["FS_GCS_TIMEOUT"] = 3.0        # unchanged: nobody is told
    p["WPNAV_SPEED"] = 20.0
    stop()
    p["WPNAV_SPEED"] = 25.0
    assert everything == [("FS_GCS_TIMEOUT", 3.0), ("WPNAV_SPEED", 20.0)]
    assert timeouts == [3.0]
    with pytest.raises(UnknownParameterError):
        p.subscribe(lambda n, v: None, names=["NOT_A_PARAM"])


def test_a_failing_subscriber_does_not_stop_the_others():
    p = Params(core.PARAMS)
    heard = []
    p.subscribe(lambda n, v: 1 / 0)
    p.subscribe(lambda n, v: heard.append(v))
    with pytest.raises(ZeroDivisionError):
        p["WPNAV_SPEED"] = 30.0
    assert heard == [30.0] and p["WPNAV_SPEED"] == 30.0


def test_reset_defaults_restores_writable_values_and_keeps_statistics():
    p = Params(core.PARAMS)
    p["FS_GCS_TIMEOUT"] = 2.0
    p["FRAME_CONFIG"] = 7
    p.set("STAT_BOOTCNT", 9, force=True)
    heard = []
    p.subscribe(lambda n, v: heard.append(n))
    assert p.reset_defaults() == ("FRAME_CONFIG", "FS_GCS_TIMEOUT")
    assert p["FS_GCS_TIMEOUT"] == 5.0 and p["FRAME_CONFIG"] == 2 and p["STAT_BOOTCNT"] == 9
    assert sorted(heard) == ["FRAME_CONFIG", "FS_GCS_TIMEOUT"]


def test_duplicate_definitions_are_refused():
    dup = ParamDef("FS_GCS_TIMEOUT", T.REAL32, 1.0, 0.0, 2.0, "s", "again")
    with pytest.raises(registry.RegistryError, match="FS_GCS_TIMEOUT"):
        Params(core.PARAMS + (dup,))


@pytest.fixture
def fake_modules(tmp_path, monkeypatch):
    """A throwaway package with a good, a duplicating, a broken and a malformed parameter module."""
    pkg = tmp_path / "fakepkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "good.py").write_text(textwrap.dedent("""
        from autopilot.params.definition import ParamDef, ParamType
        PARAMS = (ParamDef("ZZ_B", ParamType.INT8, 1, 0, 2, "", "b"),
                  ParamDef("ZZ_A", ParamType.REAL32, 0.5, 0, 1, "m", "a"))
    """))
    (pkg / "dup.py").write_text(textwrap.dedent("""
        from autopilot.params.definition import ParamDef, ParamType
        PARAMS = (ParamDef("ZZ_A", ParamType.REAL32, 0.5, 0, 1, "m", "a again"),)
    """))
    (pkg / "broken.py").write_text("import a_module_that_does_not_exist_anywhere\nPARAMS = ()\n")
    (pkg / "shape.py").write_text("PARAMS = [1, 2]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "fakepkg"
    for name in [m for m in sys.modules if m == "fakepkg" or m.startswith("fakepkg.")]:
        del sys.modules[name]


def test_registry_collects_sorted_and_skips_modules_not_present(fake_modules):
    defs = registry.collect(("fakepkg.good", "fakepkg.not_written_yet", "no_such_package.params"))
    assert [d.name for d in defs] == ["ZZ_A", "ZZ_B"]
    assert registry.sources(("fakepkg.good",))["ZZ_B"] == "fakepkg.good"


def test_registry_refuses_duplicates_across_modules(fake_modules):
    with pytest.raises(registry.RegistryError, match="ZZ_A.*fakepkg.good.*fakepkg.dup"):
        registry.collect(("fakepkg.good", "fakepkg.dup"))


def test_registry_fails_loudly_on_a_module_that_exists_but_cannot_import(fake_modules):
    with pytest.raises(ModuleNotFoundError, match="a_module_that_does_not_exist_anywhere"):
        registry.collect(("fakepkg.good", "fakepkg.broken"))
    with pytest.raises(registry.RegistryError, match="tuple of ParamDef"):
        registry.collect(("fakepkg.shape",))


def test_the_full_registry_builds_and_includes_the_core():
    p = Params()
    assert set(d.name for d in core.PARAMS) <= set(p.names())
    assert list(p.names()) == sorted(p.names())
