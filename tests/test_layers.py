"""The layering rules of docs/architecture.md, checked on every import statement in the tree."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
OURS = {"sim", "autopilot", "gcs_tools", "compiled"}
# The one bridge rule: nothing in sim/ outside the package sim/sitl/ imports autopilot.
BRIDGE_PACKAGE = "sim/sitl/"
# The lab (gcs_tools/lab) reproduces the paper's experiments on the plant itself: it may use sim's public
# API (load_vehicle, Plant, BatchPlant from `sim`) and the bridges sim.sitl / sim.sitl.lab; the rest of
# gcs_tools talks to the vehicle only over MAVLink and Zenoh.
LAB_SIM_MODULES = {"sim", "sim.sitl", "sim.sitl.lab"}


def imported_packages(path: Path) -> set[str]:
    """Top-level names of every module the file imports (absolute imports only; we use no relative ones)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def files(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


def allowed(rel: str) -> set[str]:
    if rel.startswith(BRIDGE_PACKAGE):
        return {"sim", "autopilot", "compiled"}
    top = rel.split("/")[0]
    if top == "compiled":
        return {"compiled"}             # the kernels' loader, beneath sim and autopilot: imports nothing of ours
    if top == "sim":
        return {"sim", "compiled"}
    if top == "autopilot":
        return {"autopilot", "compiled"}
    if top == "gcs_tools":
        return {"gcs_tools", "sim"}     # sim only through sim.sitl, for the lab: checked below
    raise AssertionError(rel)


@pytest.mark.parametrize("path", [p for pkg in sorted(OURS) for p in files(pkg)],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_imports_point_one_way(path: Path) -> None:
    rel = str(path.relative_to(ROOT))
    ours = imported_packages(path) & OURS
    assert ours <= allowed(rel), f"{rel} imports {sorted(ours - allowed(rel))}, which its layer may not"


def test_gcs_tools_use_sim_only_in_the_lab_and_only_its_public_api() -> None:
    for path in files("gcs_tools"):
        rel = str(path.relative_to(ROOT))
        allowed_sim = LAB_SIM_MODULES if rel.startswith("gcs_tools/lab/") else set()
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            modules = []
            if isinstance(node, ast.ImportFrom) and node.module:
                modules = [node.module]
            elif isinstance(node, ast.Import):
                modules = [alias.name for alias in node.names]
            for module in modules:
                if module.split(".")[0] == "sim":
                    assert module in allowed_sim, f"{rel} imports {module}"
