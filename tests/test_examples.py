"""Every script in examples/ runs, in a short variant, and prints figures that are true of the flight; bad input
is one line and changes nothing. The scripts fly one after the other against one rov-vehicle of this module's
own (own store, own port), as a user runs them against `make run`: each arms, flies and disarms, so each
starts from where the one before left the vehicle, which is part of what they must handle."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from gcs_tools import waypoints
from gcs_tools.client import Vehicle
from tests.gcs_helpers import free_port, start_vehicle, stop_vehicle

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
NUMBER = r"([-+]?\d+(?:\.\d+)?)"
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    """A rov-vehicle of the module's own (own store) at 10x on a free port, up and heard before the first example
    starts (a loaded machine can take tens of seconds to start one); yields the udpin URL the examples
    --connect to."""
    port = free_port()
    proc = start_vehicle(tmp_path_factory.mktemp("examples") / "store", port, "--no-zenoh")
    url = f"udpin:127.0.0.1:{port}"
    try:
        with Vehicle(url, timeout=120) as v:
            v.wait_ready(timeout=120)
        yield url
    finally:
        stop_vehicle(proc)


def run_example(name: str, *args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True,
                          timeout=timeout)


def figures(pattern: str, text: str) -> list[float]:
    m = re.search(pattern, text)
    assert m, f"{pattern!r} not in {text!r}"
    return [float(g) for g in m.groups()]


def test_every_example_has_a_test():
    tested = set(re.findall(r'run_example\("(\w+\.py)"', Path(__file__).read_text()))
    assert tested == {p.name for p in EXAMPLES.glob("*.py")}


def test_dive_and_hold_reports_the_hold_against_the_depth_it_entered_at(vehicle):
    p = run_example("dive_and_hold.py", "--connect", vehicle, "--depth", "1.5", "--hold", "8")
    assert p.returncode == 0, p.stderr
    entry, asked, hold, mean, std, worst, drift = figures(
        rf"ALT_HOLD entered at {NUMBER} m \(asked {NUMBER} m\), held for {NUMBER} s: deviation mean {NUMBER} m, "
        rf"std {NUMBER} m, worst {NUMBER} m, drift {NUMBER} m", p.stdout)
    assert asked == 1.5 and hold == 8 and abs(entry - asked) <= 0.1 + 1e-9     # GUIDED's tolerance
    assert abs(mean) <= worst < 0.15 and std <= worst and abs(drift) <= 2 * worst


def test_gain_change_step_compares_two_steps_and_restores_the_gain(vehicle, tmp_path):
    with Vehicle(vehicle, timeout=60) as v:
        v.wait_ready(timeout=60)
        before = v.param_get("PSC_POSZ_P")
    p = run_example("gain_change_step.py", "--connect", vehicle, "--depth", "1", "--step", "1", "--seconds", "10")
    assert p.returncode == 0, p.stderr
    step = rf"step 1 -> 2 m: rise {NUMBER} s, overshoot {NUMBER} %, settling \(5 %\) (?:{NUMBER} s|not settled)"
    rise_before = figures("before: " + step, p.stdout)[0]
    rise_after = figures("after: " + step, p.stdout)[0]
    assert rise_after > 2 * rise_before > 0                  # PSC_POSZ_P 0.5: below the speed limit, slower
    assert f"restored: PSC_POSZ_P {before:g}" in p.stdout
    with Vehicle(vehicle, timeout=60) as v:
        v.wait_ready(timeout=60)
        assert v.param_get("PSC_POSZ_P") == before            # the store is left as it was


def test_gain_change_step_with_a_missing_file_is_one_line_and_changes_nothing(tmp_path):
    p = run_example("gain_change_step.py", "--connect", f"udpin:127.0.0.1:{free_port()}",
                    "--params", str(tmp_path / "stiff.parm"))
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("gain_change_step: ") and "stiff.parm" in p.stderr


def test_paper_helix_prints_its_tracking_error(vehicle):
    p = run_example("paper_helix.py", "--connect", vehicle, "--scale", "0.02", "--speed", "0.3", "--depth", "1")
    assert p.returncode == 0, p.stderr
    samples, radial_rms, radial_worst, depth_rms, depth_worst = figures(
        rf"tracking error \(actual - reference, (\d+) samples\): radial RMS {NUMBER} m, worst {NUMBER} m; "
        rf"depth RMS {NUMBER} m, worst {NUMBER} m", p.stdout)
    assert samples > 50                                       # 3 Hz over ~45 s of helix
    assert radial_rms <= radial_worst < 0.5 and depth_rms <= depth_worst < 0.3
    off_circle, off_depth = figures(rf"ended {NUMBER} m off the circle, {NUMBER} m off the final depth", p.stdout)
    assert abs(off_circle) <= radial_worst + 0.05 and abs(off_depth) < 0.3


def test_waypoint_survey_flies_and_reads_back_its_file(vehicle, tmp_path):
    out = tmp_path / "survey.waypoints"
    p = run_example("waypoint_survey.py", "--connect", vehicle, "--width", "2", "--length", "3", "--spacing", "2",
                    "--depth", "1", "--out", str(out))
    assert p.returncode == 0, p.stderr
    flown, n, e, d, wn, we, wd, back = figures(
        rf"(\d+) waypoints flown \(.*\); ended at {NUMBER} {NUMBER} {NUMBER} m, last waypoint {NUMBER} {NUMBER} "
        rf"{NUMBER}; (\d+) items read back", p.stdout)
    assert flown == 4 and back == flown + 1 == len(waypoints.read(out))      # home + the legs
    assert (n - wn) ** 2 + (e - we) ** 2 + (d - wd) ** 2 < 1.0
