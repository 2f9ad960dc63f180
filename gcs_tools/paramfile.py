"""Ground-side parameter files: MAVProxy `.parm` / Mission Planner `.param` and QGroundControl `.params`.

gcs_tools may not import the autopilot, so this is the ground station's own reader, as MAVProxy has its own
(mavparm.py). It knows nothing of the parameter definitions: it reads names and values, and the vehicle
judges them when they are set.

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
