"""Packaging hygiene: the licence in the form setuptools accepts without warning, generated files ignored by git."""
from __future__ import annotations

import re
import subprocess
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_license_is_an_spdx_string_with_a_setuptools_that_reads_it():
    # The TOML-table form `license = {text = ...}` makes setuptools >= 77 warn at every install (PEP 639).
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert project["project"]["license"] == "GPL-3.0-or-later"
    (requirement,) = [r for r in project["build-system"]["requires"] if r.startswith("setuptools")]
    minimum = re.fullmatch(r"setuptools>=(\d+)(\.\d+)*", requirement)
    assert minimum and int(minimum.group(1)) >= 77, requirement


def test_files_the_readme_and_the_lab_generate_are_ignored():
    generated = ["tuned.parm", "survey.waypoints", "demo-out/vehicle.log", "out/step/report.md", "run.npz",
                 "plots/tracking.png", "run.tlog"]
    ignored = subprocess.run(["git", "check-ignore", "--no-index", *generated], cwd=ROOT, capture_output=True,
                             text=True).stdout.split()
    assert sorted(ignored) == sorted(generated)
    tracked = subprocess.run(["git", "ls-files", "params/"], cwd=ROOT, capture_output=True, text=True).stdout
    assert "params/defaults.parm" in tracked          # the shipped parameter files stay tracked
