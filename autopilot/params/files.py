"""Parameter files: MAVProxy / Mission Planner `.parm` and QGroundControl `.params`, text in and out.

.parm (MAVProxy mavparm.py, Mission Planner .param): one `NAME VALUE` per line, separated by spaces, tabs
  or a comma; `#` starts a comment; values may be decimal, float or 0x hex. Saved sorted by name as
  "%-16.16s %f" (MAVProxy's `param save`), with more digits only where %f would lose the value.
.params (QGC ParameterManager): `#` header lines, then tab-separated `sysid compid NAME VALUE TYPE`
  rows, TYPE being the MAV_PARAM_TYPE number.

Loading a file (one rule for the vehicle and the ground; gcs_tools/paramfile.py is the ground's mirror, and
tests/test_param_load_rules.py holds the two equal):
1. check the whole file first (`check`): syntax, unknown names, duplicates, types, ranges; any problem refuses the
   whole file (ParamFileError listing every line) and nothing changes;
2. `plan`: a read-only entry (a statistic such as STAT_BOOTCNT in a file saved from a vehicle) is skipped with a
   note, not refused, as MAVProxy's `param load` (exclude_load) and QGC (read-only facts) do; an entry equal to
   the current value is left alone; the rest are the changes;
3. apply the changes all or nothing (Params.load_file) and report them (LoadResult).
Nothing here applies values.
This module does no disk writes (storage.atomic_write_text does them).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Mapping

from autopilot.params.definition import ParamDef, ParamType

PARM, QGC = "parm", "qgc"
_EXTENSIONS = {".parm": PARM, ".param": PARM, ".params": QGC}
_PARM_SPLIT = re.compile(r"[\s,]+")


@dataclass(frozen=True, slots=True)
class Entry:
    """One parsed line: its 1-based number, the name, the value, and the MAV_PARAM_TYPE (QGC only)."""

    line: int
    name: str
    value: int | float
    type: int | None = None


class ParamFileError(ValueError):
    """A parameter file has bad lines. `problems` lists (line number, reason); line 0 is the whole file."""

    def __init__(self, source: str, problems: list[tuple[int, str]]):
        self.source = source
        self.problems = sorted(problems)
        lines = "\n".join(f"  line {n}: {why}" if n else f"  {why}" for n, why in self.problems)
        super().__init__(f"{source}: {len(self.problems)} problem(s), nothing applied:\n{lines}")


def file_format(path: str | Path) -> str:
    """PARM or QGC from the file name's extension; ValueError for anything else."""
    ext = Path(path).suffix.lower()
    if ext not in _EXTENSIONS:
        raise ValueError(f"{path}: unknown parameter file type {ext!r} "
                         f"(use {', '.join(sorted(_EXTENSIONS))})")
    return _EXTENSIONS[ext]


def parse_value(text: str) -> int | float:
    """A value as written in a file: 0x hex or decimal integers as int, anything else float."""
    t = text.strip()
    body = t[1:] if t[:1] in "+-" else t
    if body[:2].lower() == "0x":
        return int(t, 16)
    try:
        return int(t, 10)
    except ValueError:
        return float(t)  # ValueError for junk; "nan"/"inf" parse and are refused by ParamDef.check


def parse(data: bytes | str, fmt: str) -> tuple[list[Entry], list[tuple[int, str]]]:
    """The entries of a file's content and the problems found, line by line (nothing raised)."""
    if fmt not in (PARM, QGC):
        raise ValueError(f"unknown parameter file format {fmt!r}")
    raw_lines = data.split(b"\n") if isinstance(data, bytes) else data.split("\n")
    entries: list[Entry] = []
    problems: list[tuple[int, str]] = []
    for number, raw in enumerate(raw_lines, start=1):
        if isinstance(raw, bytes):
            try:
                raw = raw.decode("utf-8")
            except UnicodeDecodeError:
                problems.append((number, "not UTF-8 text"))
                continue
        line = raw.lstrip("\ufeff").strip()
        if not line or line.startswith("#"):
            continue
        try:
            entries.append(_parse_parm_line(number, line) if fmt == PARM else _parse_qgc_line(number, line))
        except ValueError as e:
            problems.append((number, str(e)))
    return entries, problems


def _parse_parm_line(number: int, line: str) -> Entry:
    fields = [f for f in _PARM_SPLIT.split(line.split("#", 1)[0].strip()) if f]
    if len(fields) != 2:
        raise ValueError(f"expected 'NAME VALUE', got {line!r}")
    name, value = fields
    try:
        return Entry(number, name, parse_value(value))
    except ValueError:
        raise ValueError(f"{name}: value {value!r} is not a number") from None


def _parse_qgc_line(number: int, line: str) -> Entry:
    fields = line.split("\t") if line.count("\t") == 4 else line.split()
    if len(fields) != 5:
        raise ValueError(f"expected 'sysid compid NAME VALUE TYPE' separated by tabs, got {line!r}")
    sysid, compid, name, value, type_ = (f.strip() for f in fields)
    if not (sysid.isdigit() and compid.isdigit()):
        raise ValueError(f"system and component ids must be integers, got {sysid!r} {compid!r}")
    try:
        mav_type = int(type_)
        ParamType(mav_type)
    except ValueError:
        raise ValueError(f"{name}: type {type_!r} is not a MAV_PARAM_TYPE this autopilot uses "
                         f"({', '.join(f'{t.value} {t.name}' for t in ParamType)})") from None
    try:
        return Entry(number, name, parse_value(value), mav_type)
    except ValueError:
        raise ValueError(f"{name}: value {value!r} is not a number") from None


def check(entries: Iterable[Entry], problems: list[tuple[int, str]],
          definitions: Mapping[str, ParamDef], source: str) -> list[tuple[ParamDef, int | float, Entry]]:
    """Every entry checked against the definitions: (definition, stored value, entry) for each.

    Unknown names, duplicate names, a type that differs from the definition's, and values the
    definition refuses (range, NaN, Inf, fractions for integers) are all collected with the parse
    problems; if there are any, ParamFileError lists them all.
    """
    problems = list(problems)
    checked: list[tuple[ParamDef, int | float, Entry]] = []
    first_line: dict[str, int] = {}
    for e in entries:
        d = definitions.get(e.name)
        if d is None:
            problems.append((e.line, f"unknown parameter {e.name!r}"))
            continue
        if e.name in first_line:
            problems.append((e.line, f"{e.name} appears again (first on line {first_line[e.name]})"))
            continue
        first_line[e.name] = e.line
        if e.type is not None and e.type != d.type:
            problems.append((e.line, f"{e.name}: type {e.type} in the file, but the parameter is "
                                     f"{d.type.name} ({d.type.value})"))
            continue
        try:
            checked.append((d, d.check(e.value), e))
        except ValueError as err:
            problems.append((e.line, str(err)))
    if problems:
        raise ParamFileError(source, problems)
    return checked


@dataclass(frozen=True, slots=True)
class LoadPlan:
    """What loading a checked file changes: {name: value}, and the read-only names it skips because the file's
    value differs from the current one (equal read-only entries need no note)."""

    changes: dict[str, int | float]
    skipped_read_only: tuple[str, ...]


def plan(checked: Iterable[tuple[ParamDef, int | float, Entry]], current: Mapping[str, int | float]) -> LoadPlan:
    """Step 2 of a load (module docstring): the changes of a checked file against the current values."""
    changes: dict[str, int | float] = {}
    skipped: list[str] = []
    for d, v, _entry in checked:
        if v == current[d.name]:
            continue
        if d.read_only:
            skipped.append(d.name)
        else:
            changes[d.name] = v
    return LoadPlan(changes, tuple(sorted(skipped)))


def read(path: str | Path, definitions: Mapping[str, ParamDef]) -> list[tuple[ParamDef, int | float, Entry]]:
    """Parse and check a .parm or .params file (format by extension); ParamFileError if anything is wrong."""
    fmt = file_format(path)
    try:
        data = Path(path).read_bytes()
    except OSError as e:
        raise ParamFileError(str(path), [(0, f"cannot read the file: {e.strerror or e}")]) from e
    entries, problems = parse(data, fmt)
    return check(entries, problems, definitions, str(path))


def format_value(d: ParamDef, value: int | float) -> str:
    """Integers as integers; reals as %f (MAVProxy) unless that loses the value, then the shortest exact form."""
    if d.type.is_integer:
        return str(int(value))
    fixed = f"{value:f}"
    return fixed if float(fixed) == value else repr(float(value))


def format_parm(rows: Iterable[tuple[ParamDef, int | float]], header: str = "") -> str:
    """A .parm text: optional `#` header lines, then `NAME VALUE` sorted by name."""
    out = [f"# {h}".rstrip() for h in header.splitlines()] if header else []
    out += [f"{d.name:<16.16s} {format_value(d, v)}" for d, v in sorted(rows, key=lambda r: r[0].name)]
    return "\n".join(out) + "\n"


def format_qgc(rows: Iterable[tuple[ParamDef, int | float]], sysid: int = 1, compid: int = 1) -> str:
    """A QGC .params text with QGC's header and MAV_PARAM_TYPE numbers, sorted by name."""
    out = [f"# Onboard parameters for Vehicle {sysid}", "#", "# Stack: ArduPilot", "# Vehicle: Sub",
           "# Written by rov-sitl (autopilot.params)", "#",
           "# Vehicle-Id Component-Id Name Value Type"]
    out += [f"{sysid}\t{compid}\t{d.name}\t{format_value(d, v)}\t{d.type.value}"
            for d, v in sorted(rows, key=lambda r: r[0].name)]
    return "\n".join(out) + "\n"


def render(path: str | Path, rows: Iterable[tuple[ParamDef, int | float]], sysid: int = 1) -> str:
    """The text to save at `path`, in the format its extension names."""
    return format_qgc(rows, sysid) if file_format(path) == QGC else format_parm(rows)
