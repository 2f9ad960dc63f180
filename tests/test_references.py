"""Every repository path named in a docstring, a comment or a document exists.

Scanned: the docstrings and comments of every *.py, and the whole text of every *.md, *.toml, *.parm and
the Makefile. A name counts as a repository path when it starts with one of the repository's top-level
entries (`sim/`, `docs/parameters.md`, `README.md`, ...) or with `shared/` (a directory beside the repository
on the authors' machine, not in it: name what a figure is and where it comes from instead), or when it is
a relative file name ending in .py, .md, .toml or .parm (`estimator/kernels.py`); those resolve against the
repository, the naming file's directory and its ancestors. Not ours to check: names under other projects'
trees (ArduPilot's `libraries/`, ...), places beside the repository named as such (`../shared/tools/ardusub`,
where the real ArduSub SITL is installed), placeholders (`DIR/report.md`, `<out>/report.md`) and what commands
write into the folders .gitignore lists (`lab_reports/...`, `demo-out/...`).
"""
from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SKIP_DIRS = {".git", ".venv", "__pycache__", "build", "demo-out", ".pytest_cache"}
DOC_SUFFIXES = {".md", ".toml", ".parm"}
FILE_SUFFIXES = (".py", ".md", ".toml", ".parm")
# Top-level names of other projects' trees that our comments cite (ArduPilot, PX4, pymavlink, MAVProxy).
FOREIGN = {"ArduSub", "ArduCopter", "libraries", "Tools", "src", "msg", "pymavlink", "MAVProxy", "modules",
           "mavproxy_modules", "site-packages", "dialects", "generator"}


_PATH = re.compile(r"(?<![\w./:@~$-])((?:\.\./)*(?:[A-Za-z_][\w.-]*/)+[\w.-]*)")


def top_level(root: Path = ROOT) -> set[str]:
    return {p.name for p in root.iterdir() if p.name not in SKIP_DIRS and not p.name.endswith(".egg-info")}


def texts_of(path: Path) -> list[tuple[int, str]]:
    """(line, text) of the prose in a file: docstrings and comments of Python, all of anything else."""
    source = path.read_text(errors="replace")
    if path.suffix != ".py":
        return list(enumerate(source.splitlines(), start=1))
    out = []
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            out.append((tok.start[0], tok.string))
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            doc = ast.get_docstring(node, clean=False)
            if doc is not None:
                first = node.body[0].lineno
                out.extend((first + i, line) for i, line in enumerate(doc.splitlines()))
    return out


def outputs(root: Path = ROOT) -> set[str]:
    """Top-level folders the repository ignores (.gitignore): where commands write (lab_reports/, demo-out/, ...)."""
    ignore = root / ".gitignore"
    lines = ignore.read_text().splitlines() if ignore.is_file() else []
    return {ln.strip().strip("/") for ln in lines if ln.strip().endswith("/") and "*" not in ln}


def named_paths(text: str, tops: set[str], made: set[str] = frozenset()) -> list[str]:
    """The repository paths a piece of prose names (see the module docstring); `made`: output folders."""
    found = []
    for match in _PATH.finditer(text):
        name = match.group(1).rstrip(".,:;")
        if any(c in text[match.end(1):match.end(1) + 1] for c in "*<{"):
            continue                                   # a pattern (docs/*.md, rov/<sysid>/...), not a path
        if name.startswith("../"):
            continue                                   # beside the repository (../shared/tools/ardusub): not ours
        first = name.lstrip("./").split("/")[0]
        if first in FOREIGN or first.isupper() or first in made:
            continue                                   # another project's tree, a placeholder (DIR/report.md), output
        if first in tops or first == "shared" or name.endswith(FILE_SUFFIXES):
            found.append(name)
    return found


def resolves(name: str, where: Path, root: Path = ROOT) -> bool:
    """Whether `name`, named in file `where`, exists in the repository (never outside it)."""
    bases = [root] + [d for d in where.parents if d == root or root in d.parents]
    head, _, last = name.rpartition("/")
    # sim/_rk4.rk4_step names a function of sim/_rk4.py
    candidates = [name] + ([f"{head}/{last.split('.')[0]}.py"] if "." in last and head else [])
    for base in bases:
        for candidate in candidates:
            target = (base / candidate).resolve()
            if (target == root or root in target.parents) and target.exists():
                return True
    return False


def sources(root: Path = ROOT) -> list[Path]:
    out = []
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root).parts
        if path == Path(__file__).resolve():
            continue                                   # this file names made-up paths on purpose
        if any(part in SKIP_DIRS or part.endswith(".egg-info") for part in rel) or not path.is_file():
            continue
        if path.suffix == ".py" or path.suffix in DOC_SUFFIXES or path.name == "Makefile":
            out.append(path)
    return out


def unresolved(root: Path = ROOT) -> list[str]:
    tops, made = top_level(root), outputs(root)
    bad = []
    for path in sources(root):
        for line, text in texts_of(path):
            for name in named_paths(text, tops, made):
                if not resolves(name, path, root):
                    bad.append(f"{path.relative_to(root)}:{line}: {name}")
    return bad


def test_every_path_named_in_docstrings_comments_and_docs_exists():
    bad = unresolved()
    assert not bad, "names of files that are not in the repository:\n" + "\n".join(bad)


def test_a_made_up_path_is_caught(tmp_path):
    """The check on a small tree: real names pass, made-up ones (and shared/...) are reported with their line."""
    (tmp_path / "sim").mkdir()
    (tmp_path / "docs").mkdir()
    (tmp_path / "sim" / "plant.py").write_text('"""The plant; see docs/real.md and kinetics.py."""\n'
                                               "# the floor's reaction: sim/made_up.py (a made-up file)\n")
    (tmp_path / "sim" / "kinetics.py").write_text("# plant.py names this file\n")
    (tmp_path / ".gitignore").write_text("out/\n")
    (tmp_path / "docs" / "real.md").write_text("Figures from shared/reference/x.md; code in sim/plant.py,\n"
                                               "ArduPilot's libraries/AP_Baro/AP_Baro.cpp, topics rov/<sysid>/...,\n"
                                               "out/run/report.md, ../shared/tools/ardusub and docs/gone.md\n")
    assert unresolved(tmp_path) == ["docs/real.md:1: shared/reference/x.md", "docs/real.md:3: docs/gone.md",
                                    "sim/plant.py:2: sim/made_up.py"]


@pytest.mark.parametrize("text,names", [
    ("see `sim/sitl/` and tests/test_pid.py::test_x.", ["sim/sitl/", "tests/test_pid.py"]),
    ("https://github.com/ArduPilot/ardupilot/blob/master/ArduSub/Parameters.cpp", []),
    ("units m/s/s, 1/s and rad/s", []),
    ("docs/*.md and estimator/kernels.py", ["estimator/kernels.py"]),
    ("--out DIR/report.md, sim/_rk4.rk4_step", ["sim/_rk4.rk4_step"]),
])
def test_what_counts_as_a_repository_path(text, names):
    assert named_paths(text, top_level()) == names
