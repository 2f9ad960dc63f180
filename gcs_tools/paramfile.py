"""Ground-side parameter files: MAVProxy `.parm` / Mission Planner `.param` and QGroundControl `.params`.

gcs_tools may not import the autopilot, so this is the ground station's own reader, as MAVProxy has its own
(mavparm.py). It knows no parameter definitions; `plan_load` judges a file against the vehicle's PARAM_VALUE
list, by the load rule autopilot/params/files.py states for the vehicle (tests/test_param_load_rules.py holds the
two equal): check the whole file first (unknown names, values an integer parameter cannot hold, a .params type
that differs from the vehicle's), skip read-only entries with a note (READ_ONLY: MAVProxy's exclude_load and
QGC's read-only facts do the same), then set what differs, all or nothing. Ranges travel in no MAVLink message:
the vehicle judges them on PARAM_SET.

.parm / .param: `NAME VALUE` per line, separated by spaces, tabs or a comma; `#` starts a comment; values
  decimal, float or 0x hex. Written sorted by name as "%-16.16s %s" (MAVProxy `param save`).
.params: `#` header lines, then tab-separated `sysid compid NAME VALUE TYPE` rows (TYPE = MAV_PARAM_TYPE).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

PARM, QGC = "parm", "qgc"
EXTENSIONS = {".parm": PARM, ".param": PARM, ".params": QGC}
REAL32 = 9                                  # MAV_PARAM_TYPE_REAL32
INTEGER_TYPES = frozenset(range(1, 9))      # MAV_PARAM_TYPE_UINT8 .. INT64
_NAME = re.compile(r"^[A-Za-z0-9_]{1,16}$")
_SPLIT = re.compile(r"[\s,]+")


# The vehicle's read-only parameters (its registry's read_only flags; tests/test_param_load_rules.py holds them
# equal): a file load skips them with a note instead of failing on a statistic a saved file carries.
READ_ONLY = frozenset({"STAT_BOOTCNT", "SYSID_SW_TYPE"})
_INT_RANGE = {1: (0, 2**8 - 1), 2: (-(2**7), 2**7 - 1), 3: (0, 2**16 - 1), 4: (-(2**15), 2**15 - 1),
              5: (0, 2**32 - 1), 6: (-(2**31), 2**31 - 1), 7: (0, 2**64 - 1), 8: (-(2**63), 2**63 - 1)}


class ParamFileError(ValueError):
    """A parameter file that cannot be read; the message names the file, the line and the problem."""


@dataclass(frozen=True)
class Entry:
    """One parameter of a file: its line number, name, value and MAV_PARAM_TYPE (None in a .parm)."""
    line: int
    name: str
    value: float
    type: int | None = None


def file_format(path: str | Path) -> str:
    ext = Path(path).suffix.lower()
    if ext not in EXTENSIONS:
        raise ParamFileError(f"{path}: unknown parameter file type {ext!r} (use .parm, .param or .params)")
    return EXTENSIONS[ext]


def _number(text: str) -> float:
    t = text.strip()
    body = t.lstrip("+-")
    v = float(int(t, 16)) if body[:2].lower() == "0x" else float(t)
    if not math.isfinite(v):
        raise ValueError("not finite")
    return v


def parse(text: str, fmt: str, source: str = "<text>") -> list[Entry]:
    """Entries of a file's text; ParamFileError listing every bad line (nothing partial is returned)."""
    entries: list[Entry] = []
    problems: list[str] = []
    seen: dict[str, int] = {}
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.lstrip("\ufeff").split("#", 1)[0].strip()
        if not line:
            continue
        if fmt == QGC:
            fields = line.split("\t") if line.count("\t") == 4 else line.split()
            if len(fields) != 5:
                problems.append(f"line {number}: expected 'sysid compid NAME VALUE TYPE', got {line!r}")
                continue
            name, value, type_ = fields[2].strip(), fields[3], fields[4]
        else:
            fields = [f for f in _SPLIT.split(line) if f]
            if len(fields) != 2:
                problems.append(f"line {number}: expected 'NAME VALUE', got {line!r}")
                continue
            (name, value), type_ = fields, None
        if not _NAME.match(name):
            problems.append(f"line {number}: {name!r} is not a parameter name (letters, digits, _; 16 at most)")
            continue
        try:
            v = _number(value)
            t = None if type_ is None else int(type_)
        except ValueError:
            problems.append(f"line {number}: {name}: {value!r} is not a finite number"
                            + ("" if type_ is None else f" or type {type_!r} is not an integer"))
            continue
        if name.upper() in seen:
            problems.append(f"line {number}: {name} appears again (first on line {seen[name.upper()]})")
            continue
        seen[name.upper()] = number
        entries.append(Entry(number, name.upper(), v, t))
    if problems:
        raise ParamFileError(f"{source}: " + "; ".join(problems))
    return entries


def read(path: str | Path) -> list[Entry]:
    """Entries of a .parm/.param/.params file (format by extension); ParamFileError on any problem."""
    fmt = file_format(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ParamFileError(f"{path}: cannot read: {getattr(e, 'strerror', None) or e}") from None
    entries = parse(text, fmt, str(path))
    if not entries:
        raise ParamFileError(f"{path}: no parameters in the file")
    return entries


def format_value(value: float, type_: int | None) -> str:
    """Integers as integers; reals as %f (MAVProxy) unless that changes the float32 the vehicle holds."""
    if type_ in INTEGER_TYPES or (type_ is None and float(value).is_integer() and abs(value) < 2**31):
        return str(int(value))
    fixed = f"{value:f}"
    if np.float32(float(fixed)) == np.float32(value):
        return fixed
    return repr(float(np.float32(value)))


def render(fmt: str, values: dict[str, tuple[float, int]], sysid: int = 1, compid: int = 1) -> str:
    """The text of a file holding values {name: (value, MAV_PARAM_TYPE)}, sorted by name."""
    names = sorted(values)
    if fmt == QGC:
        out = [f"# Onboard parameters for Vehicle {sysid}", "#", "# Stack: ArduPilot", "# Vehicle: Sub",
               "# Written by rov-gcs", "#", "# Vehicle-Id Component-Id Name Value Type"]
        out += [f"{sysid}\t{compid}\t{n}\t{format_value(*values[n])}\t{values[n][1]}" for n in names]
    else:
        out = [f"{n:<16.16s} {format_value(*values[n])}" for n in names]
    return "\n".join(out) + "\n"


def write(path: str | Path, values: dict[str, tuple[float, int]], sysid: int = 1) -> None:
    """Save values {name: (value, MAV_PARAM_TYPE)} in the format the extension names (whole, then renamed)."""
    path = Path(path)
    text = render(file_format(path), values, sysid)
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(text)
        tmp.replace(path)
    except OSError as e:
        raise ParamFileError(f"{path}: cannot write: {e.strerror or e}") from None


def same_value(a: float, b: float) -> bool:
    """Equal as the vehicle stores them: PARAM_VALUE carries a float32, so compare at float32 precision."""
    return bool(np.float32(a) == np.float32(b))


def diff(file_values: dict[str, float], vehicle_values: dict[str, float]) -> dict:
    """Differences between a file and the vehicle: {'changed': [(name, file, vehicle)], 'missing': [names
    in the file the vehicle does not have], 'not_in_file': [names only the vehicle has]}."""
    changed = [(n, v, vehicle_values[n]) for n, v in sorted(file_values.items())
               if n in vehicle_values and not same_value(v, vehicle_values[n])]
    return {"changed": changed,
            "missing": sorted(n for n in file_values if n not in vehicle_values),
            "not_in_file": sorted(n for n in vehicle_values if n not in file_values)}


@dataclass(frozen=True)
class LoadPlan:
    """What loading a file changes: {name: (value, MAV_PARAM_TYPE)}, and the read-only names it skips because
    the file's value differs from the vehicle's (the note to print)."""
    changes: dict[str, tuple[float, int]]
    skipped_read_only: tuple[str, ...]


def plan_load(entries: list[Entry], vehicle: dict[str, tuple[float, int]], source: str = "<file>") -> LoadPlan:
    """Judge a whole file against the vehicle's parameters {name: (value, MAV_PARAM_TYPE)} (param_fetch) before
    anything is set: ParamFileError listing every problem (unknown names, values an integer parameter cannot
    hold, a .params type other than the vehicle's), or the plan. Read-only entries are skipped, equal ones left."""
    problems: list[str] = []
    changes: dict[str, tuple[float, int]] = {}
    skipped: list[str] = []
    for e in entries:
        if e.name not in vehicle:
            problems.append(f"line {e.line}: unknown parameter {e.name!r} (the vehicle has no such parameter)")
            continue
        current, ptype = vehicle[e.name]
        if e.type is not None and e.type != ptype:
            problems.append(f"line {e.line}: {e.name}: type {e.type} in the file, but the vehicle's is {ptype}")
            continue
        if ptype in _INT_RANGE:
            low, high = _INT_RANGE[ptype]
            if not (float(e.value).is_integer() and low <= e.value <= high):
                problems.append(f"line {e.line}: {e.name}: {e.value:g} is not an integer the parameter can hold")
                continue
        if same_value(e.value, current):
            continue
        if e.name in READ_ONLY:
            skipped.append(e.name)
        else:
            changes[e.name] = (e.value, ptype)
    if problems:
        raise ParamFileError(f"{source}: {len(problems)} problem(s), nothing set: " + "; ".join(problems))
    return LoadPlan(changes, tuple(sorted(skipped)))
