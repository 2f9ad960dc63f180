"""The persistent mission: the stored item list in the vehicle's store directory (beside params.parm), so a
mission survives a reboot or a crash as ArduPilot's AP_Mission keeps it in its storage.

`mission.json` holds every MissionItem field by name; floats are written with Python's repr, so they come
back bit for bit (NaN as the NaN literal, which json reads back). Every write goes through
`atomic_write_text` (temp file in the same directory, fsync, os.replace, fsync of the directory): a crash
or SIGKILL at any instant leaves the old mission or the new one, never a torn or partial one.

On load, a file that cannot be read or parsed, or whose items the mission checks refuse, is moved aside
(mission.json.corrupt-<time>), reported (a logging warning, and a short message in `messages` that the
autopilot sends as STATUSTEXT) and the vehicle starts with no mission.
"""
from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path

from autopilot.mission.items import MissionItem
from autopilot.params.storage import atomic_write_text, fsync_directory, move_aside

log = logging.getLogger(__name__)

MISSION_FILE = "mission.json"
FORMAT = "rov-sitl mission 1"
_FIELDS = tuple(f.name for f in dataclasses.fields(MissionItem))


class MissionStore:
    """The mission file in a store directory (the directory's lock is the parameter store's)."""

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)
        self.path = self.directory / MISSION_FILE
        self.messages: list[str] = []      # short reports for STATUSTEXT, oldest first

    def load(self) -> tuple[MissionItem, ...]:
        """The stored items ((): none stored, or the file was unreadable and has been moved aside)."""
        for tmp in self.directory.glob(f"{MISSION_FILE}.tmp-*"):
            try:
                tmp.unlink()               # left by a writer killed before its rename: never the mission
            except OSError:
                pass
        try:
            text = self.path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return ()
        except (OSError, UnicodeDecodeError) as e:
            self.set_aside(f"cannot be read ({getattr(e, 'strerror', None) or e})")
            return ()
        try:
            data = json.loads(text)
            if data.get("format") != FORMAT:
                raise ValueError(f"format {data.get('format')!r}, expected {FORMAT!r}")
            items = tuple(MissionItem(**{name: row[name] for name in _FIELDS}) for row in data["items"])
        except (ValueError, TypeError, KeyError, AttributeError) as e:
            self.set_aside(f"is corrupt ({type(e).__name__}: {e})")
            return ()
        return items

    def save(self, items: tuple[MissionItem, ...]) -> None:
        """Replace the stored mission with items, atomically (OSError if the disk refuses; nothing changes)."""
        rows = [{name: getattr(item, name) for name in _FIELDS} for item in items]
        atomic_write_text(self.path, json.dumps({"format": FORMAT, "items": rows}, indent=0) + "\n")

    def wipe(self) -> None:
        """Erase the stored mission (rov-vehicle -w, as ArduPilot SITL's -w wipes its storage)."""
        try:
            self.path.unlink()
        except FileNotFoundError:
            return
        fsync_directory(self.directory)

    def set_aside(self, why: str, text: str = "Mission store corrupt, no mission") -> None:
        """Move the file out of the way and report why: `why` in the log, `text` (a STATUSTEXT, <= 50
        characters) to the ground station."""
        log.warning("%s: %s; %s; starting with no mission", self.path, why, move_aside(self.path))
        self.messages.append(text)
