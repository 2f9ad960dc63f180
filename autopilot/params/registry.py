"""The registry: every module that declares parameters, and the collected, sorted definition list.

Like ArduPilot's var_info tables, each subsystem declares `PARAMS: tuple[ParamDef, ...]` in its own
`params.py`. MODULES is the explicit list of where to look; add a module here when it gains parameters.
A listed module that does not exist (yet) is skipped; one that exists but fails to import fails loudly.
"""
from __future__ import annotations

import importlib
from types import MappingProxyType
from typing import Iterable, Mapping

from autopilot.params.definition import ParamDef

MODULES: tuple[str, ...] = (
    "autopilot.params.core",
    "autopilot.estimator.params",
    "autopilot.control.params",
    "autopilot.mission.params",
    "autopilot.modes.params",
)


class RegistryError(ValueError):
    """The declared parameters are inconsistent (duplicate names, PARAMS of the wrong shape)."""


def _absent(error: ModuleNotFoundError, module: str) -> bool:
    """True when `error` says that `module` itself (or a package on its path) does not exist,
    not that something it imports is missing (which is a real failure to report)."""
    parts = module.split(".")
    return error.name in {".".join(parts[:i]) for i in range(1, len(parts) + 1)}


def load_module_params(module: str) -> tuple[ParamDef, ...] | None:
    """The PARAMS of `module`, or None when the module does not exist."""
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as e:
        if _absent(e, module):
            return None
        raise
    params = getattr(mod, "PARAMS", None)
    if not isinstance(params, tuple) or not all(isinstance(d, ParamDef) for d in params):
        raise RegistryError(f"{module}.PARAMS must be a tuple of ParamDef")
    return params


def collect(modules: Iterable[str] = MODULES) -> tuple[ParamDef, ...]:
    """Every definition from the modules that exist, sorted by name (a name's index is its position)."""
    return tuple(d for _, d in _collect_with_sources(modules))


def sources(modules: Iterable[str] = MODULES) -> Mapping[str, str]:
    """Parameter name -> the module that declares it (for the generated reference)."""
    return MappingProxyType({d.name: m for m, d in _collect_with_sources(modules)})


def check_unique(definitions: Iterable[ParamDef]) -> tuple[ParamDef, ...]:
    """The definitions sorted by name; RegistryError if a name appears twice."""
    seen: dict[str, ParamDef] = {}
    for d in definitions:
        if d.name in seen:
            raise RegistryError(f"parameter {d.name} is declared twice")
        seen[d.name] = d
    return tuple(seen[n] for n in sorted(seen))


def _collect_with_sources(modules: Iterable[str]) -> list[tuple[str, ParamDef]]:
    found: dict[str, tuple[str, ParamDef]] = {}
    for module in modules:
        for d in load_module_params(module) or ():
            if d.name in found:
                raise RegistryError(f"parameter {d.name} is declared by both {found[d.name][0]} "
                                    f"and {module}")
            found[d.name] = (module, d)
    return [found[n] for n in sorted(found)]
