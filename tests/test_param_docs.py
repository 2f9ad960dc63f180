"""The generated parameter reference and params/defaults.parm match the registry."""
from autopilot.params import Params, ParamDef, ParamType, core, docs, registry


def test_docs_parameters_md_is_in_sync_with_the_registry():
    expected = docs.reference_markdown()
    current = docs.DOCS_PATH.read_text(encoding="utf-8") if docs.DOCS_PATH.exists() else ""
    assert current == expected, f"docs/parameters.md is out of date: run {docs.REGENERATE}"


def test_params_defaults_parm_is_in_sync_with_the_registry():
    expected = docs.defaults_parm()
    current = docs.DEFAULTS_PATH.read_text(encoding="utf-8") if docs.DEFAULTS_PATH.exists() else ""
    assert current == expected, f"params/defaults.parm is out of date: run {docs.REGENERATE}"


def test_defaults_parm_loads_and_changes_nothing():
    p = Params()
    result = p.load_file(docs.DEFAULTS_PATH)
    assert result.changed == () and result.skipped_read_only == ()


def test_reference_lists_every_parameter_with_its_figures():
    text = docs.reference_markdown(("autopilot.params.core",))
    for d in core.PARAMS:
        assert f"| `{d.name}` | {d.type.name} |" in text
    row = next(line for line in text.splitlines() if line.startswith("| `FS_GCS_ENABLE`"))
    assert "| INT8 | 2 | 0 .. 4 |" in row and "Values: 0 Disabled, 1 Warn only, 2 Disarm" in row
    row = next(line for line in text.splitlines() if line.startswith("| `FRAME_CONFIG`"))
    assert "reboot" in row
    row = next(line for line in text.splitlines() if line.startswith("| `STAT_BOOTCNT`"))
    assert "read-only" in row
    row = next(line for line in text.splitlines() if line.startswith("| `FS_GCS_TIMEOUT`"))
    assert "| REAL32 | 5 | 0.1 .. 120 | s |" in row


def test_a_pipe_in_a_description_does_not_break_the_table(monkeypatch):
    odd = ParamDef("ZZ_PIPE", ParamType.INT8, 0, 0, 1, "", "either | or")
    monkeypatch.setattr(registry, "load_module_params", lambda m: (odd,))
    text = docs.reference_markdown(("fake.module",))
    assert "either \\| or" in text


def test_check_mode_reports_stale_files(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(docs, "DOCS_PATH", tmp_path / "parameters.md")
    monkeypatch.setattr(docs, "DEFAULTS_PATH", tmp_path / "defaults.parm")
    monkeypatch.setattr(docs, "ROOT", tmp_path)
    assert docs.main(["--check"]) == 1 and "out of date" in capsys.readouterr().out
    assert docs.main([]) == 0
    assert docs.main(["--check"]) == 0
    assert (tmp_path / "parameters.md").read_text() == docs.reference_markdown()
