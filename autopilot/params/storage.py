"""The persistent per-vehicle parameter store: a directory holding one `.parm` file of the values that
differ from their defaults (ArduPilot's AP_Param keeps only non-default values in its EEPROM too).

Every write is atomic (temp file in the same directory, flush, fsync, os.replace, fsync the directory),
so a crash or SIGKILL at any moment leaves either the old file or the new one, never a torn one.
The directory is locked (flock) while a ParamStore is open, so a second process (another vehicle
with the same --store) is refused instead of overwriting this one's values.

On load, a store that cannot be read or parsed is moved aside (params.parm.corrupt-<time>), reported
(a logging warning with the details, and a short message in `messages` for the vehicle to send as
STATUSTEXT), and the vehicle starts on defaults. Names the store holds but the software no longer
defines, or values outside today's ranges, are reported and skipped.
"""
from __future__ import annotations

import errno
import fcntl
import logging
import os
import tempfile
import time
from pathlib import Path
from typing import Iterable, Mapping

from autopilot.params import files
from autopilot.params.definition import ParamDef

log = logging.getLogger(__name__)

STORE_FILE = "params.parm"
LOCK_FILE = "lock"
_HEADER = "rov-sitl parameter store: values that differ from their defaults.\nWritten atomically by autopilot.params.storage; edit only while the vehicle is stopped."


class StoreLockedError(RuntimeError):
    """Another process has the store directory open."""


def atomic_write_text(path: str | Path, text: str) -> None:
    """Replace `path` with `text` so that a crash at any point leaves the old or the new content.

    Temp file in the same directory (os.replace is atomic only within one file system), fsync of
    the data before the rename and of the directory after it (so the rename itself is durable).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f"{path.name}.tmp-", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    fsync_directory(path.parent)


def fsync_directory(directory: Path) -> None:
    """Make a rename or removal in directory durable (POSIX: fsync of the directory itself)."""
    dir_fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)


def move_aside(path: Path) -> str:
    """Rename an unreadable store file to NAME.corrupt-<time> (kept for a post-mortem); says what happened."""
    stamp = time.strftime("%Y%m%dT%H%M%S")
    target = path.with_name(f"{path.name}.corrupt-{stamp}")
    n = 1
    while target.exists():
        target = path.with_name(f"{path.name}.corrupt-{stamp}-{n}")
        n += 1
    try:
        os.replace(path, target)
    except OSError as e:
        return f"could not be moved aside ({e.strerror or e})"
    return f"moved to {target.name}"


# Directory locks held by this process: real path -> [descriptor, number of open ParamStores].
# flock keeps other processes out; inside one process the stores on one directory share the lock,
# because a reboot opens the new Params on the store before the old one has been dropped.
_LOCKS: dict[str, list[int]] = {}


def _acquire(directory: Path) -> str:
    key = os.path.realpath(directory)
    held = _LOCKS.get(key)
    if held is not None:
        held[1] += 1
        return key
    fd = os.open(os.path.join(key, LOCK_FILE), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as e:
        os.close(fd)
        if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN):
            raise StoreLockedError(f"parameter store {directory} is in use by another process "
                                   "(another vehicle with the same --store?)") from None
        raise
    _LOCKS[key] = [fd, 1]
    return key


def _release(key: str) -> None:
    held = _LOCKS[key]
    held[1] -= 1
    if held[1] == 0:
        del _LOCKS[key]
        os.close(held[0])  # closing the descriptor releases the flock


class ParamStore:
    """A vehicle's parameter directory, locked against other processes; close() (or `with`) releases it."""

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)
        self.path = self.directory / STORE_FILE
        self.messages: list[str] = []  # short reports for STATUSTEXT, oldest first
        self._key: str | None = None    # set first: __del__ runs even when the lock below is refused
        self.directory.mkdir(parents=True, exist_ok=True)
        self._key = _acquire(self.directory)

    def close(self) -> None:
        if self._key is not None:
            _release(self._key)
            self._key = None

    def __enter__(self) -> "ParamStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:
        if getattr(self, "_key", None) is not None:    # a store whose __init__ failed holds nothing
            self.close()

    def _report(self, short: str, detail: str) -> None:
        log.warning("%s: %s", self.path, detail)
        self.messages.append(short)

    def load(self, definitions: Mapping[str, ParamDef]) -> dict[str, int | float]:
        """The stored values that are still valid, by name. Never raises for bad content."""
        self._remove_stale_temp_files()
        try:
            data = self.path.read_bytes()
        except FileNotFoundError:
            return {}
        except OSError as e:
            self._set_aside(f"cannot be read ({e.strerror or e})")
            return {}
        entries, problems = files.parse(data, files.PARM)
        names = [e.name for e in entries]
        if len(set(names)) != len(names):
            problems.append((0, "a name appears twice"))
        if problems:
            self._set_aside("is corrupt: " + "; ".join(f"line {n}: {why}" for n, why in problems[:5]))
            return {}
        values: dict[str, int | float] = {}
        for e in entries:
            d = definitions.get(e.name)
            if d is None:
                self._report(f"Param {e.name} unknown, skipped",
                             f"line {e.line}: {e.name} is not a parameter of this software; skipped")
                continue
            try:
                values[e.name] = d.check(e.value)
            except ValueError as err:
                self._report(f"Param {e.name} invalid, default used", f"line {e.line}: {err}; default used")
        return values

    def wipe(self) -> None:
        """Erase the stored values (the file goes; the lock stays held): the next load finds defaults."""
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass
        fsync_directory(self.directory)      # the removal itself is durable, as a write's rename is
        log.info("%s: wiped (every parameter at its default)", self.path)
        self.messages.append("Param store wiped: defaults")

    def save(self, rows: Iterable[tuple[ParamDef, int | float]]) -> None:
        """Write the values that differ from their defaults (atomically; about 1 ms with fsync on ext4)."""
        text = files.format_parm(((d, v) for d, v in rows if v != d.default), header=_HEADER)
        atomic_write_text(self.path, text)

    def _set_aside(self, why: str) -> None:
        self._report("Param store corrupt, defaults used", f"{why}; {move_aside(self.path)}; starting on defaults")

    def _remove_stale_temp_files(self) -> None:
        # Left by a writer killed between mkstemp and os.replace: never a valid store, only litter.
        for tmp in self.directory.glob(f"{STORE_FILE}.tmp-*"):
            try:
                tmp.unlink()
            except OSError:
                pass
