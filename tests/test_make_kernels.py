"""`make kernels` (and so `make run` / `make test`, which depend on it) without a C compiler: one line says the vehicle
will use numba's JIT and make goes on (exit 0), as the README promises; the manifest is not written, so a later make
tries again. Run in a copy of the repository (tracked files, their times kept), so the real compiled/ stays."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import compiled

ROOT = compiled.ROOT
VENV = Path(sys.prefix)


def copy_of_repository(to: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for rel in filter(None, files.decode().split("\0")):
        (to / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, to / rel)      # mtimes kept: make sees this venv's install as up to date


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("make") is None or not (ROOT / ".git").exists(), reason="needs make and git")
def test_make_kernels_without_a_compiler_goes_on_and_says_the_jit_is_used(tmp_path):
    copy_of_repository(tmp_path)
    # numba.pycc's Toolchain takes the compiler from distutils, which takes $CC first: one that does not exist
    env = dict(os.environ, CC=str(tmp_path / "no-such-cc"))
    env.pop("ROV_KERNELS", None)
    for attempt in (1, 2):      # the second make tries again: nothing marked the failed build as done
        done = subprocess.run(["make", f"VENV={VENV}", "-o", f"{VENV}/.installed", "kernels"], cwd=tmp_path,
                              env=env, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, (attempt, done.stdout, done.stderr)
        assert "make: the kernels were not compiled ahead of time; rov-vehicle will use numba's JIT" in done.stdout
        assert "sim.sitl.aot: building compiled._aot failed" in done.stderr
        assert not (tmp_path / "compiled" / "_aot.json").exists()
