"""Wall time of `rov-lab sweep` (all six axes, the whole Table 4: 159 runs) and `rov-lab helix` at default
settings, plus the sweep with the EKF on one axis for comparison. Prints figures; asserts nothing.

    .venv/bin/python bench/lab.py [--workers 2]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "gcs_tools.lab.cli", *args, "--quiet"], cwd=ROOT, check=True)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    print(f"cores: {os.cpu_count()}, workers: {a.workers}")
    with tempfile.TemporaryDirectory() as tmp:
        w = ["--workers", str(a.workers)]
        t = timed(["sweep", "--out", f"{tmp}/sweep", *w])
        print(f"rov-lab sweep (6 axes, 159 runs, EKF in the loop): {t:6.1f} s wall  (goal < 60 s)")
        t = timed(["helix", "--out", f"{tmp}/helix"])
        print(f"rov-lab helix (default: R 10 m, 1 turn, 0.5 m/s, EKF): {t:6.1f} s wall")
        t = timed(["sweep", "--out", f"{tmp}/sweep_truth", "--feedback", "truth", *w])
        print(f"rov-lab sweep --feedback truth (159 runs):           {t:6.1f} s wall")


if __name__ == "__main__":
    main()
