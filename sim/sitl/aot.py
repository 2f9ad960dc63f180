"""Build compiled._aot: the numba kernels rov-vehicle calls, compiled ahead of time (numba.pycc), so that the
vehicle starts without importing numba (compiled/__init__.py says how they are used).

    .venv/bin/python -m sim.sitl.aot         # `make install` and `make kernels` run it

It flies rov-vehicle's warm-up (sim/sitl/main.py warm_up) for every vehicle file under numba's JIT, takes each
kernel that gained a signature (the ones Python calls; the others are inlined into them) with that one signature,
and compiles them for this machine's CPU (as numba's JIT does) into compiled._aot. The manifest
compiled/_aot.json, written last, lists the sources the kernels and the constants they read come from, with their
SHA-256: an edited source makes the vehicle fall back to the JIT, and say so, until this is run again.
Needs a C compiler (gcc) and Python's headers; about a minute.
"""
from __future__ import annotations

import ast
import json
import os
import sys
import tempfile
import time
import warnings
from pathlib import Path

import compiled
from compiled import HERE, MANIFEST, MODE_ENV, ROOT, export_name, file_digest

OURS = ("sim", "autopilot")     # the packages whose kernels and constants are compiled in


def sources(modules: set[str]) -> list[str]:
    """The files of these modules and of every module of ours they import, transitively (repository-relative):
    the kernels' code and the constants numba froze into them (e.g. sim.truth's indices)."""
    seen: set[str] = set()
    todo = list(modules)
    while todo:
        name = todo.pop()
        if name in seen or name.split(".")[0] not in OURS:
            continue
        seen.add(name)
        path = Path(sys.modules[name].__file__) if name in sys.modules else None
        if path is None:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                todo.append(node.module)
                todo += [f"{node.module}.{a.name}" for a in node.names]     # `from sim import _rk4`
            elif isinstance(node, ast.Import):
                todo += [a.name for a in node.names]
    return sorted(str(Path(sys.modules[n].__file__).resolve().relative_to(ROOT))
                  for n in seen if n in sys.modules and getattr(sys.modules[n], "__file__", None))


def failed(e: Exception) -> int:
    """Say in one line why compiled._aot was not built; the exit status for it."""
    first = str(e).splitlines()[0] if str(e) else ""
    print(f"sim.sitl.aot: building compiled._aot failed ({type(e).__name__}: {first}); it needs a C compiler "
          f"(gcc) and Python's headers; rov-vehicle will use numba's JIT (about 0.6 s more start-up)",
          file=sys.stderr)
    return 1


def main() -> int:
    if compiled.mode() != "jit" or os.environ.get(MODE_ENV) != "jit":
        # `-m sim.sitl.aot` imported sim (and its kernels) first: build from numba's dispatchers in a process that
        # has never loaded the extension it is about to replace
        os.execve(sys.executable, [sys.executable, "-m", "sim.sitl.aot"], dict(os.environ, **{MODE_ENV: "jit"}))
    import numba
    import numpy
    from llvmlite import binding
    from numba.core.registry import CPUDispatcher
    from sim.sitl.main import warm_up
    from sim.vehicle import VEHICLE_DIR

    from numba.core.dispatcher import Dispatcher

    # The argument types of every call from Python, caught at the dispatcher's __call__ (the calls between
    # kernels are typed inside numba and do not come here; they are compiled into their callers). Not at
    # _compile_for_args, which sees only a call no overload matches: a kernel first compiled as another's callee
    # (step_sense inside step_sense_many) then went unrecorded, and a fresh clone's build lacked it.
    calls: dict[CPUDispatcher, set[tuple]] = {}
    call = Dispatcher.__call__

    def recorded(self, *args, **kws):
        calls.setdefault(self, set()).add(tuple(self.typeof_pyval(a) for a in args))
        return call(self, *args, **kws)

    t0 = time.monotonic()
    # the compiler first: without one (numba.pycc's Toolchain finds none) make fails in a second, not after the
    # warm-up's minute, and so does every later make that retries; nothing is written, the manifest stays
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", numba.NumbaPendingDeprecationWarning)    # pycc: no successor yet
        try:
            from numba.pycc import CC
        except ImportError as e:
            print(f"sim.sitl.aot: numba {numba.__version__} has no numba.pycc ({e}); rov-vehicle will use numba's "
                  f"JIT (about 0.6 s more start-up)", file=sys.stderr)
            return 1
    try:
        cc = CC("_aot")                                 # raises when distutils finds no working C compiler
    except Exception as e:
        return failed(e)
    Dispatcher.__call__ = recorded
    try:
        for toml in sorted(VEHICLE_DIR.glob("*.toml")):
            warm_up(toml.stem)
    finally:
        del Dispatcher.__call__
    kernels = {}       # export name -> the signature Python calls it with
    for name, module in list(sys.modules.items()):
        if name.split(".")[0] not in OURS:
            continue
        for value in vars(module).values():
            if not isinstance(value, CPUDispatcher) or value.py_func.__module__ != name:
                continue
            if not value._can_compile:          # a declared signature: Python calls that one
                seen = set(value.overloads)
            else:
                seen = calls.get(value, set())
            if len(seen) > 1:
                print(f"sim.sitl.aot: {name}.{value.py_func.__name__} is called with {len(seen)} signatures; "
                      f"an export takes one", file=sys.stderr)
                return 1
            if seen:
                kernels[export_name(value.py_func)] = (value, value.overloads[seen.pop()].signature)
    if not kernels:
        print("sim.sitl.aot: the warm-up called no kernel under numba's JIT; nothing to build", file=sys.stderr)
        return 1
    MANIFEST.unlink(missing_ok=True)                    # no stale manifest beside a half-written extension
    try:
        cc.output_dir = str(HERE)
        cc.target_cpu = binding.get_host_cpu_name()     # as numba's JIT: the same instructions, the same bits
        for name, (dispatcher, signature) in sorted(kernels.items()):
            cc.export(name, signature)(dispatcher.py_func)
        cc.compile()
    except Exception as e:      # distutils' CompileError / LinkError (no headers), OSError
        return failed(e)
    manifest = {
        "numpy": numpy.__version__, "python": sys.version, "numba": numba.__version__,
        "exports": sorted(kernels),
        "sources": {rel: file_digest(ROOT / rel)
                    for rel in sources({d.py_func.__module__ for d, _ in kernels.values()})},
    }
    fd, tmp = tempfile.mkstemp(dir=HERE, prefix=".aot-", suffix=".json")
    with os.fdopen(fd, "w") as f:
        json.dump(manifest, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, MANIFEST)
    print(f"compiled/{cc.output_file}: {len(kernels)} kernels compiled ahead of time in "
          f"{time.monotonic() - t0:.0f} s ({', '.join(sorted(kernels))})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
