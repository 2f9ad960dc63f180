"""The figures docs/lab.md quotes, rendered from one committed run of `rov-lab all` (docs/lab_figures.json).

    python -m gcs_tools.lab.docs            # rewrite docs/lab.md's figure blocks from docs/lab_figures.json
    python -m gcs_tools.lab.docs --run      # first re-run the figures (rov-lab all, below; ~2-5 min)

The blocks sit between `<!-- lab-figures:NAME -->` and `<!-- /lab-figures:NAME -->`; everything else in the
page is written by hand. tests/test_lab_docs.py holds the page equal to this rendering, and re-runs a short
part of the experiments (the tuning, one set point per axis, the default helix, one step) against the JSON.
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

from gcs_tools.lab.paper import DOFS, HELIX_PATH_CORRECTION_PCT, TABLE4, fmt

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "lab.md"
FIGURES = ROOT / "docs" / "lab_figures.json"
# The run the figures come from, from the repository's root (the .parm path in the JSON is relative to it).
COMMAND = ["rov-lab", "all", "--out", "lab_reports/all", "--json", "docs/lab_figures.json", "--workers", "2",
           "--quiet"]
REGENERATE = "python -m gcs_tools.lab.docs --run"
_BLOCK = re.compile(r"(<!-- lab-figures:(\w+) -->\n)(.*?)(<!-- /lab-figures:\2 -->)", re.S)


def _settle(v) -> str:
    return "not settled" if v is None else f"{fmt(v)} s"


def _tune(d: dict) -> str:
    rows = ["| DOF | linear: rise / settle / overshoot | nonlinear + EKF: rise / settle / overshoot | meets on the plant |",
            "|---|---|---|---|"]
    for dof in DOFS:
        lm, nm = d["tune"]["linear"][dof], d["tune"]["nonlinear"][dof]
        end = (f" (true end error {100 * nm['truth_end_error_m']:+.1f} cm)" if dof in ("x", "y") else "")
        rows.append(f"| {dof} | {fmt(lm['rise_time_s'])} s / {_settle(lm['settling_time_s'])} / "
                    f"{fmt(lm['overshoot_pct'])} % | {fmt(nm['rise_time_s'])} s / {_settle(nm['settling_time_s'])} / "
                    f"{fmt(nm['overshoot_pct'])} %{end} | {'yes' if nm['meets'] else 'no'} |")
    return "\n".join(rows)


def _step(d: dict) -> str:
    rows = ["| DOF | rise | overshoot | peak time | settling (5 %) | steady error |", "|---|---|---|---|---|---|"]
    for dof in DOFS:
        s = d["step"][dof]
        peak = "none (no overshoot)" if s["peak_time_s"] is None else f"{fmt(s['peak_time_s'])} s"
        rows.append(f"| {dof} | {fmt(s['rise_time_s'])} s | {fmt(s['overshoot_pct'])} % | {peak} | "
                    f"{_settle(s['settling_time_s'])} | {fmt(s['steady_error_pct'])} % |")
    return "\n".join(rows)


def _sweep(d: dict) -> str:
    s = d["sweep"]
    rows = ["| axis | average error | max error | not settled | paper (Table 4) |", "|---|---|---|---|---|"]
    for dof in DOFS:
        if dof not in s["avg_error_pct"]:
            continue
        n = sum(1 for r in s["runs"] if r["dof"] == dof)
        bad = s["not_settled"][dof]
        unit = "m" if DOFS.index(dof) < 3 else "deg"
        miss = f"{len(bad)} of {n}" + (f" ({', '.join(f'{x:g}' for x in bad)} {unit})" if bad else "")
        rows.append(f"| {dof} | {fmt(s['avg_error_pct'][dof])} % | {fmt(s['max_error_pct'][dof])} % | {miss} | "
                    f"{fmt(TABLE4[dof])} % |")
    return "\n".join(rows)


def _helix(d: dict) -> str:
    h = d["helix"]
    rows = ["| axis | RMS error | mean error | max abs error | std | path correction (paper) |",
            "|---|---|---|---|---|---|"]
    for a in ("x", "y", "z"):
        rows.append(f"| {a} | {fmt(h['rms_m'][a])} m | {fmt(h['mean_m'][a])} m | {fmt(h['max_abs_m'][a])} m | "
                    f"{fmt(h['std_m'][a])} m | {fmt(h['path_correction_pct'][a])} % ({fmt(HELIX_PATH_CORRECTION_PCT[a])} %) |")
    return "\n".join(rows)


def _params(d: dict) -> str:
    p = d["params"]
    return (f"Flown on `{p['file']}` (sha256 `{p['sha256'][:12]}`), the gains the run's own tune wrote, "
            f"from `{' '.join(COMMAND)}`.")


RENDER = {"params": _params, "tune": _tune, "step": _step, "sweep": _sweep, "helix": _helix}


def render(doc: str, data: dict) -> str:
    """doc with every figure block replaced by its rendering from data (the JSON of `rov-lab all`)."""
    def block(m):
        return m.group(1) + RENDER[m.group(2)](data) + "\n" + m.group(4)
    return _BLOCK.sub(block, doc)


def blocks(doc: str) -> list[str]:
    return [m.group(2) for m in _BLOCK.finditer(doc)]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gcs_tools.lab.docs", description=__doc__.split("\n")[0])
    ap.add_argument("--run", action="store_true", help=f"re-run the figures first: {' '.join(COMMAND)}")
    args = ap.parse_args(argv)
    if args.run:
        exe = str(Path(sys.executable).parent / COMMAND[0])
        subprocess.run([exe, *COMMAND[1:]], cwd=ROOT, check=True)
    DOC.write_text(render(DOC.read_text(), json.loads(FIGURES.read_text())))
    print(f"{DOC.relative_to(ROOT)}: {', '.join(blocks(DOC.read_text()))} rendered from {FIGURES.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
