"""Generates the parameter reference (docs/parameters.md) and params/defaults.parm from the registry.

    .venv/bin/python -m autopilot.params.docs           # rewrite both files
    .venv/bin/python -m autopilot.params.docs --check   # exit 1 if either is out of date

Both are checked in; tests/test_param_docs.py fails when they no longer match the registry.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from autopilot.params import files, registry
from autopilot.params.definition import ParamDef

ROOT = Path(__file__).resolve().parents[2]
DOCS_PATH = ROOT / "docs" / "parameters.md"
DEFAULTS_PATH = ROOT / "params" / "defaults.parm"
REGENERATE = ".venv/bin/python -m autopilot.params.docs"


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _value(d: ParamDef, v: float) -> str:
    return files.format_value(d, v) if d.type.is_integer else f"{v:g}"


def table(defs) -> list[str]:
    """The Markdown table of some definitions (Name, Type, Default, Range, Units, Flags, Description)."""
    return (["| Name | Type | Default | Range | Units | Flags | Description |", "|---|---|---|---|---|---|---|"]
            + [_row(d) for d in defs])


def _row(d: ParamDef) -> str:
    flags = ", ".join(f for f, on in (("read-only", d.read_only), ("reboot", d.reboot_required)) if on)
    text = d.description
    if d.values:
        kind = "Values" if d.type.is_integer else "Notable values"
        text += f" {kind}: " + ", ".join(f"{_value(d, k)} {label}" for k, label in d.values.items()) + "."
    cells = (f"`{d.name}`", d.type.name, _value(d, d.default), f"{_value(d, d.min)} .. {_value(d, d.max)}",
             d.units, flags, text)
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def reference_markdown(modules=registry.MODULES) -> str:
    """The Markdown reference: one table per declaring module, parameters sorted by name."""
    defs = registry.collect(modules)
    where = registry.sources(modules)
    out = ["# Parameter reference", "",
           f"Generated from the registry (`autopilot/params/registry.py`) by `{REGENERATE}`; do not edit by hand.",
           "",
           f"{len(defs)} parameters. Type is the MAVLink MAV_PARAM_TYPE; integer parameters with values accept "
           "only those values. Flags: read-only (only the autopilot writes it), reboot (takes effect at the "
           "next boot). Nothing out of range, NaN or infinite is ever accepted; nothing is clamped.", "",
           "A simulated vehicle (`rov-vehicle`) also serves SITL's fault-injection parameters (`SIM_*`, as ArduPilot "
           "SITL does): they are listed in [sim_parameters.md](sim_parameters.md).", ""]
    for module in modules:
        mine = [d for d in defs if where[d.name] == module]
        if not mine:
            continue
        out += [f"## {module}", ""] + table(mine)
        out.append("")
    return "\n".join(out)


def defaults_parm(modules=registry.MODULES) -> str:
    """Every parameter at its default, as a .parm file."""
    header = f"Every parameter at its default. Generated from the registry by `{REGENERATE}`."
    return files.format_parm(((d, d.default) for d in registry.collect(modules)), header=header)


def outputs() -> dict[Path, str]:
    return {DOCS_PATH: reference_markdown(), DEFAULTS_PATH: defaults_parm()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="only report whether the files are up to date")
    args = parser.parse_args(argv)
    stale = []
    for path, text in outputs().items():
        current = path.read_text(encoding="utf-8") if path.exists() else None
        if current == text:
            continue
        stale.append(path)
        if not args.check:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
            print(f"wrote {path.relative_to(ROOT)}")
    if args.check and stale:
        print("out of date: " + ", ".join(str(p.relative_to(ROOT)) for p in stale) + f"; run {REGENERATE}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
