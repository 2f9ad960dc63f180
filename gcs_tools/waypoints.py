"""QGC WPL 110 waypoint files, as QGroundControl and MAVProxy read and write them, and their MAVLink form.

A file is the line `QGC WPL 110`, then one tab-separated line per mission item:

    seq  current  frame  command  param1  param2  param3  param4  x  y  z  autocontinue

x, y are latitude and longitude in degrees for the global frames (0, 3, 5, 6), north and east in metres
for LOCAL_NED (1); z is altitude in metres (up) in the global frames, so depth is negative altitude in
the relative ones, and down in metres in LOCAL_NED. Item 0 is home (ArduPilot stores it, never flies it).

MISSION_ITEM_INT carries lat/lon as integers in 1e-7 degrees and LOCAL_NED x, y as metres * 1e4 (the
MAVLink definition of the message); `to_message_fields` and `from_message` do that scaling.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

HEADER = "QGC WPL 110"
GLOBAL_FRAMES = frozenset({0, 3, 5, 6})     # MAV_FRAME_GLOBAL, _RELATIVE_ALT, _INT, _RELATIVE_ALT_INT
LOCAL_NED = 1
LOCAL_INT_SCALE = 1e4                       # MISSION_ITEM_INT x, y in LOCAL_NED: metres * 1e4
DEG_INT_SCALE = 1e7                         # MISSION_ITEM_INT lat, lon: degrees * 1e7


class WaypointFileError(ValueError):
    """A waypoint file that cannot be read; the message names the file, the line and the problem."""


@dataclass(frozen=True)
class Waypoint:
    """One mission item as a waypoint file holds it (x, y in degrees or metres, see the module docstring)."""
    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0

    def to_message_fields(self) -> dict:
        """The fields of MISSION_ITEM_INT (without target ids and mission_type), scaled for the wire."""
        if self.frame in GLOBAL_FRAMES:
            x, y = _int32(self.x * DEG_INT_SCALE), _int32(self.y * DEG_INT_SCALE)
        elif self.frame == LOCAL_NED:
            x, y = _int32(self.x * LOCAL_INT_SCALE), _int32(self.y * LOCAL_INT_SCALE)
        else:
            x, y = _int32(self.x), _int32(self.y)
        return dict(seq=self.seq, frame=self.frame, command=self.command, current=self.current,
                    autocontinue=self.autocontinue, param1=self.param1, param2=self.param2,
                    param3=self.param3, param4=self.param4, x=x, y=y, z=self.z)


def _int32(v: float) -> int:
    if not math.isfinite(v):
        raise ValueError(f"coordinate {v!r} is not finite")
    return int(max(-2**31, min(2**31 - 1, round(v))))


def from_message(msg) -> Waypoint:
    """A MISSION_ITEM_INT (or float MISSION_ITEM) received from the vehicle as a Waypoint."""
    x, y = float(msg.x), float(msg.y)
    if msg.get_type() == "MISSION_ITEM_INT":
        if msg.frame in GLOBAL_FRAMES:
            x, y = x / DEG_INT_SCALE, y / DEG_INT_SCALE
        elif msg.frame == LOCAL_NED:
            x, y = x / LOCAL_INT_SCALE, y / LOCAL_INT_SCALE
    return Waypoint(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                    autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2, param3=msg.param3,
                    param4=msg.param4, x=x, y=y, z=msg.z)


def format_waypoints(items: list[Waypoint]) -> str:
    """The text of a QGC WPL 110 file (MAVProxy's number formats)."""
    lines = [HEADER]
    for w in items:
        lines.append("\t".join([str(w.seq), str(w.current), str(w.frame), str(w.command)]
                               + [f"{v:.8f}" for v in (w.param1, w.param2, w.param3, w.param4, w.x, w.y)]
                               + [f"{w.z:.6f}", str(w.autocontinue)]))
    return "\n".join(lines) + "\n"


def write(path: str | Path, items: list[Waypoint]) -> None:
    """Write items to path as QGC WPL 110 (written whole to a temporary file, then renamed)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(format_waypoints(items))
    tmp.replace(path)


def parse(text: str, source: str = "<text>") -> list[Waypoint]:
    """Items of a QGC WPL 110 text; WaypointFileError naming the line for anything malformed."""
    lines = text.splitlines()
    if not lines or lines[0].strip().lstrip("\ufeff") != HEADER:
        first = lines[0].strip()[:40] if lines else ""
        raise WaypointFileError(f"{source}: line 1: expected '{HEADER}', got {first!r}")
    items: list[Waypoint] = []
    for number, raw in enumerate(lines[1:], start=2):
        line = raw.strip()
        if not line:
            continue
        fields = line.split("\t") if line.count("\t") == 11 else line.split()
        if len(fields) != 12:
            raise WaypointFileError(f"{source}: line {number}: expected 12 fields, got {len(fields)}")
        try:
            seq, current, frame, command = (int(f) for f in fields[:4])
            p1, p2, p3, p4, x, y, z = (float(f) for f in fields[4:11])
            autocontinue = int(fields[11])
        except ValueError:
            raise WaypointFileError(f"{source}: line {number}: a field is not a number: {line!r}") from None
        if seq != len(items):
            raise WaypointFileError(f"{source}: line {number}: item number {seq}, expected {len(items)}")
        if not all(math.isfinite(v) for v in (x, y, z)):
            raise WaypointFileError(f"{source}: line {number}: x, y, z must be finite")
        items.append(Waypoint(seq, frame, command, current, autocontinue, p1, p2, p3, p4, x, y, z))
    if not items:
        raise WaypointFileError(f"{source}: no mission items (item 0, home, at least)")
    return items


def read(path: str | Path) -> list[Waypoint]:
    """Items of a QGC WPL 110 file; WaypointFileError if it cannot be read or is malformed."""
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise WaypointFileError(f"{path}: cannot read: {getattr(e, 'strerror', None) or e}") from None
    return parse(text, str(path))


def renumbered(items: list[Waypoint]) -> list[Waypoint]:
    """The items with seq 0..n-1 in list order (for building missions in code)."""
    return [replace(w, seq=i) for i, w in enumerate(items)]
