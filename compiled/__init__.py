"""numba kernels compiled ahead of time when they can be, just in time otherwise: `njit`, numba.njit's stand-in.

Every numba kernel of `sim` and `autopilot` is decorated with `compiled.njit` (same arguments as numba.njit).
`make install` runs sim/sitl/aot.py, which flies rov-vehicle's warm-up under numba's JIT and compiles each kernel
the vehicle calls from Python, with the one signature it called it with, into the extension module
compiled._aot (numba.pycc), beside a manifest (_aot.json) of the sources it was built from. Then:

- AOT mode (the default, when compiled._aot is built and every source in its manifest is unchanged): `njit` returns
  the extension's function for a kernel the vehicle calls, and a lazy `Kernel` for the others. numba is not
  imported: rov-vehicle starts without numba's import, registries, scipy.linalg (which numba imports for its BLAS)
  and cache loads, about 0.6 s of CPU of its 1.0 s (bench/startup_breakdown.py). The first use of a lazy Kernel (the
  lab's batch kernels, a test, `.py_func`-free attribute access) switches the process to JIT (`jit_everywhere`).
- JIT mode (ROV_KERNELS=jit, or no fresh extension): `njit` is numba.njit, as before.

An exported function checks its arguments less than numba's dispatcher does: it takes the types it was built for
(float64 arrays of the given layout; an int64 array is read as float64 bits). The vehicle passes the types its
warm-up passed, which is what it was built from; tests/test_compiled.py holds every export equal, bit for bit, to
numba's JIT on the arguments a flight passes, and the readable twins' tests hold both equal to the readable code.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import sys
from pathlib import Path

log = logging.getLogger(__name__)

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
MANIFEST = HERE / "_aot.json"
MODE_ENV = "ROV_KERNELS"        # "jit" forces numba's JIT; anything else: AOT when built and fresh

_mode: str | None = None        # "aot" or "jit", decided at the first decoration
reason = ""                     # why the mode is JIT, in words (for the vehicle's console)
_extension = None               # the extension module compiled._aot
_kernels: list[Kernel] = []     # every kernel decorated so far (AOT mode), in order
_warn_on_switch = False         # a switch to the JIT is a warning (warn_on_switch), else a debug line


def export_name(func) -> str:
    """The extension's name for a kernel: module and function, e.g. autopilot_rotations__rotation_into."""
    return f"{func.__module__.replace('.', '_')}__{func.__name__}"


def file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _choose() -> str:
    """AOT if the extension is built from the sources as they are now, else JIT (and `reason` says why)."""
    global _extension, reason
    if os.environ.get(MODE_ENV) == "jit":
        reason = f"{MODE_ENV}=jit"
        return "jit"
    try:
        manifest = json.loads(MANIFEST.read_text())
    except (OSError, ValueError):
        reason = "compiled._aot is not built (make kernels)"
        return "jit"
    import numpy
    if manifest.get("numpy") != numpy.__version__ or manifest.get("python") != sys.version:
        reason = "compiled._aot was built for another numpy or Python (make kernels)"
        return "jit"
    for rel, digest in manifest["sources"].items():
        try:
            same = file_digest(ROOT / rel) == digest
        except OSError:
            same = False
        if not same:
            reason = f"{rel} changed since compiled._aot was built (make kernels)"
            return "jit"
    try:
        import importlib
        module = importlib.import_module("compiled._aot")
    except ImportError as e:
        reason = f"compiled._aot does not load ({e}; make kernels)"
        return "jit"
    _extension = module
    reason = ""
    return "aot"


def mode() -> str:
    """"aot" or "jit": how this process runs its kernels (decided at the first kernel)."""
    global _mode
    if _mode is None:
        _mode = _choose()
    return _mode


class Kernel:
    """A kernel the extension does not hold (AOT mode): numba compiles it, in JIT mode for the whole process,
    at its first call or attribute access."""

    def __init__(self, py_func, args: tuple, kwargs: dict) -> None:
        self.py_func = py_func
        self.args = args
        self.kwargs = kwargs
        self.aot = getattr(_extension, export_name(py_func), None)
        self.dispatcher = None
        self.__name__ = py_func.__name__
        self.__doc__ = py_func.__doc__
        self.__module__ = py_func.__module__

    def __call__(self, *args):
        if self.dispatcher is None:
            jit_everywhere(f"{self.__module__}.{self.__name__} is not compiled ahead of time")
        return self.dispatcher(*args)

    def __getattr__(self, name: str):
        # only for names __init__ did not set: numba's Dispatcher attributes (signatures, overloads, ...)
        if self.__dict__.get("dispatcher") is None:
            jit_everywhere(f"{self.__module__}.{self.__name__}.{name} asked for")
        return getattr(self.dispatcher, name)


def njit(*args, **kwargs):
    """numba.njit's stand-in (called form: njit(cache=True), njit(signature, cache=True))."""
    def decorate(func):
        if mode() == "jit":
            import numba
            return numba.njit(*args, **kwargs)(func)
        kernel = Kernel(func, args, kwargs)
        _kernels.append(kernel)
        return kernel.aot if kernel.aot is not None else kernel
    return decorate


def warn_on_switch() -> None:
    """From now on a switch to the JIT (a kernel the extension lacks, first called) is logged as a warning: after
    rov-vehicle's warm-up it means a compile or cache load in flight (hundreds of ms, +120 MB), which the console
    must say. The lab switches on purpose (its batch kernels are not exported) and keeps the debug line."""
    global _warn_on_switch
    _warn_on_switch = True


def jit_everywhere(why: str) -> None:
    """Switch this process to numba's JIT: a dispatcher for every kernel, put in place of its Kernel and of its
    extension function in the kernels' modules (numba resolves a kernel's callees there when it compiles it).
    A Kernel another module imported forwards to its dispatcher; an extension function it imported stays in use
    (tests/test_compiled.py: the same bits)."""
    global _mode, reason
    if _mode == "jit":
        return
    log.log(logging.WARNING if _warn_on_switch else logging.DEBUG, "numba JIT from here on: %s%s", why,
            " (mid-flight: make kernels rebuilds the extension with it)" if _warn_on_switch else "")
    _mode, reason = "jit", why
    import numba
    by_id = {}
    scopes = {id(k.py_func.__globals__): k.py_func.__globals__ for k in _kernels}
    # kernels without a signature first: those with one compile at once, and find their callees in place
    for eager in (False, True):
        for k in _kernels:
            if bool(k.args) == eager:
                k.dispatcher = numba.njit(*k.args, **k.kwargs)(k.py_func)
                by_id[id(k)] = k.dispatcher
                if k.aot is not None:
                    by_id[id(k.aot)] = k.dispatcher
        for names in scopes.values():
            for name, value in list(names.items()):
                new = by_id.get(id(value))
                if new is not None:
                    names[name] = new


def exports() -> list[Kernel]:
    """The kernels decorated so far in AOT mode (for tests/test_compiled.py)."""
    return list(_kernels)
