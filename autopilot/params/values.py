"""Params: the parameter values the whole autopilot reads, validated on every write, optionally persisted.

Reads are a dict lookup (`p["FS_GCS_TIMEOUT"]`: float for REAL32, int for integer types), cheap enough
for the control loop; modules that read many values per tick may cache them and `subscribe` to changes.
Writes (`p[name] = v`, `set`, `set_many`, `load_file`, `reset_defaults`) check everything first and
change nothing on error; each is written to the store (if any) before it takes effect, in one atomic
write, then subscribers hear of every value that changed.

Errors: an unknown name raises UnknownParameterError, a subclass of both KeyError (it is a lookup)
and ValueError (the architecture's "bad write raises ValueError"); every other refused write raises
ValueError with the reason. A failing store write raises OSError and also changes nothing.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator, Mapping

from autopilot.params import files, registry
from autopilot.params.definition import ParamDef
from autopilot.params.storage import ParamStore, atomic_write_text

BOOT_COUNT = "STAT_BOOTCNT"

Callback = Callable[[str, "int | float"], None]


class UnknownParameterError(KeyError, ValueError):
    """No parameter has this name."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else "unknown parameter"


@dataclass(frozen=True, slots=True)
class LoadResult:
    """What load_file did: names changed, read-only names in the file left alone (as MAVProxy's
    `param load` skips STAT_* and other read-only values), and changed names needing a reboot."""

    changed: tuple[str, ...]
    skipped_read_only: tuple[str, ...]
    reboot_required: tuple[str, ...]


class Params:
    """The parameter values.

    definitions: the ParamDefs to hold (default: registry.collect(), every module's PARAMS).
    store: a ParamStore, or a directory path for one (then Params owns it and close() closes it),
      or None for values that live only in memory. With a store, the stored values are loaded and
      STAT_BOOTCNT counts this start; the store's `messages` tell of anything it had to skip.
    wipe: erase the store's values first (ArduPilot SITL's -w: every parameter at its default, the
      statistics from zero); the store's `messages` say so.
    Names are held sorted; a name's index (MAVLink param_index) is its position and is stable.
    """

    def __init__(self, definitions: Iterable[ParamDef] | None = None,
                 store: ParamStore | str | Path | None = None, wipe: bool = False):
        defs = registry.collect() if definitions is None else registry.check_unique(definitions)
        self._defs: dict[str, ParamDef] = {d.name: d for d in defs}
        self._names: tuple[str, ...] = tuple(self._defs)  # already sorted by check_unique/collect
        self._index = {n: i for i, n in enumerate(self._names)}
        self._values: dict[str, int | float] = {d.name: d.default for d in defs}
        self._subscribers: list[tuple[Callback, frozenset[str] | None]] = []
        self._owns_store = isinstance(store, (str, Path))
        self._store: ParamStore | None = ParamStore(store) if self._owns_store else store
        if self._store is not None:
            if wipe:
                self._store.wipe()
            self._values.update(self._store.load(self._defs))
            if BOOT_COUNT in self._defs:
                d = self._defs[BOOT_COUNT]
                self._values[BOOT_COUNT] = min(self._values[BOOT_COUNT] + 1, d.max)
            self._store.save(self._rows(self._values))

    # --- reading ---
    def __getitem__(self, name: str) -> int | float:
        try:
            return self._values[name]
        except KeyError:
            raise UnknownParameterError(f"unknown parameter {name!r}") from None

    def get(self, name: str, default=None):
        return self._values.get(name, default)

    def __contains__(self, name: object) -> bool:
        return name in self._values

    def __len__(self) -> int:
        return len(self._names)

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def names(self) -> tuple[str, ...]:
        """Every name, sorted; position = index."""
        return self._names

    def index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise UnknownParameterError(f"unknown parameter {name!r}") from None

    def definition(self, name: str) -> ParamDef:
        try:
            return self._defs[name]
        except KeyError:
            raise UnknownParameterError(f"unknown parameter {name!r}") from None

    def items(self) -> Iterator[tuple[str, int | float]]:
        """(name, value) in index order."""
        return ((n, self._values[n]) for n in self._names)

    @property
    def store(self) -> ParamStore | None:
        return self._store

    # --- writing ---
    def __setitem__(self, name: str, value: float) -> None:
        self.set(name, value)

    def set(self, name: str, value: float, force: bool = False) -> int | float:
        """Validated write; returns the value as stored. force=True lets the autopilot itself write a
        read-only value (e.g. a statistic); ranges are still enforced."""
        return self.set_many({name: value}, force=force)[name]

    def set_many(self, values: Mapping[str, float], force: bool = False) -> dict[str, int | float]:
        """Write several values all or nothing, with one store write (for bursts). Returns them as stored."""
        checked: dict[str, int | float] = {}
        problems = []
        for name, value in values.items():
            d = self._defs.get(name)
            if d is None:
                problems.append(UnknownParameterError(f"unknown parameter {name!r}"))
            elif d.read_only and not force:
                problems.append(ValueError(f"{name} is read-only"))
            else:
                try:
                    checked[name] = d.check(value)
                except ValueError as e:
                    problems.append(e)
        if problems:
            if len(problems) == 1:
                raise problems[0]
            raise ValueError("; ".join(str(p) for p in problems))
        self._commit({n: v for n, v in checked.items() if v != self._values[n]})
        return checked

    def reset_defaults(self) -> tuple[str, ...]:
        """Every writable parameter back to its default (persisted; read-only statistics are kept,
        as ArduSub's PREFLIGHT_STORAGE reset keeps its counters). Returns the names that changed."""
        changes = {n: d.default for n, d in self._defs.items()
                   if not d.read_only and self._values[n] != d.default}
        self._commit(changes)
        return tuple(sorted(changes))

    def load_file(self, path: str | Path) -> LoadResult:
        """Apply a .parm or .params file (format by extension), all or nothing.

        The whole file is checked first; any bad line (syntax, unknown name, duplicate, wrong type,
        out of range, NaN/Inf) raises files.ParamFileError (a ValueError) listing every problem
        with its line number, and nothing changes. Read-only parameters in the file are skipped with a
        note (LoadResult.skipped_read_only): the rule of files.py's docstring, the ground's too.
        """
        todo = files.plan(files.read(path, self._defs), self._values)
        changes = todo.changes
        self._commit(changes)
        return LoadResult(tuple(sorted(changes)), todo.skipped_read_only,
                          tuple(sorted(n for n in changes if self._defs[n].reboot_required)))

    def save_file(self, path: str | Path) -> None:
        """Write every parameter to a .parm or .params file (format by extension), atomically."""
        text = files.render(path, self._rows(self._values), sysid=int(self._values.get("MAV_SYSID", 1)))
        atomic_write_text(path, text)

    # --- changes ---
    def subscribe(self, callback: Callback, names: Iterable[str] | None = None) -> Callable[[], None]:
        """Call callback(name, value) after each change of a value (of `names` only, if given).
        Returns a function that unsubscribes."""
        wanted = None if names is None else frozenset(names)
        for n in wanted or ():
            self.definition(n)  # unknown names fail now, not silently never
        entry = (callback, wanted)
        self._subscribers.append(entry)

        def unsubscribe() -> None:
            if entry in self._subscribers:
                self._subscribers.remove(entry)
        return unsubscribe

    def close(self) -> None:
        """Release the store if this Params opened it."""
        if self._owns_store and self._store is not None:
            self._store.close()

    def _rows(self, values: Mapping[str, int | float]) -> list[tuple[ParamDef, int | float]]:
        return [(self._defs[n], values[n]) for n in self._names]

    def _commit(self, changes: Mapping[str, int | float]) -> None:
        if not changes:
            return
        if self._store is not None:
            self._store.save(self._rows({**self._values, **changes}))  # before memory: OSError changes nothing
        self._values.update(changes)
        errors = []
        for name, value in changes.items():
            for callback, wanted in tuple(self._subscribers):
                if wanted is None or name in wanted:
                    try:
                        callback(name, value)
                    except Exception as e:  # every subscriber hears; the first failure is raised after
                        errors.append(e)
        if errors:
            raise errors[0]
