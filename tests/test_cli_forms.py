"""One spelling of each command-line quantity across rov-vehicle, rov-lab and rov-gcs: a current is N,E,D (the
older 'N E D' of rov-lab still read), a helix's descent is given per turn or per radian on both helix commands."""
from __future__ import annotations

import math

import pytest

from gcs_tools import cli as gcs_cli
from gcs_tools.lab import cli as lab_cli
from sim.sitl import main as vehicle_main


@pytest.mark.parametrize("words", [["0.1,0.05,0.02"], ["0.1", "0.05", "0.02"]])
def test_rov_lab_reads_a_current_as_rov_vehicle_writes_it(words):
    assert lab_cli.parser().parse_args(["helix", "--current", *words]).current == (0.1, 0.05, 0.02)
    assert vehicle_main.build_parser().parse_args(["--current", "0.1,0.05,0.02"]).current == (0.1, 0.05, 0.02)


def test_rov_lab_refuses_a_current_that_is_not_three_numbers(capsys):
    with pytest.raises(SystemExit):
        lab_cli.parser().parse_args(["helix", "--current", "1,2"])
    assert "--current must be three numbers N,E,D" in capsys.readouterr().err


def test_both_helix_commands_take_the_descent_per_turn_or_per_radian():
    gcs = gcs_cli.build_parser()
    assert gcs.parse_args(["helix", "--depth-per-rad", "0.2"]).depth_per_rad == 0.2
    assert gcs.parse_args(["helix", "--depth-per-turn", "1.2566"]).depth_per_turn == 1.2566
    lab = lab_cli.parser()
    assert lab.parse_args(["helix", "--depth-per-turn", "1.2566"]).depth_per_turn == 1.2566
    with pytest.raises(SystemExit):
        gcs.parse_args(["helix", "--depth-per-rad", "0.2", "--depth-per-turn", "1"])
    with pytest.raises(SystemExit):
        lab.parse_args(["helix", "--depth-per-rad", "0.2", "--depth-per-turn", "1"])
    assert math.isclose(2 * math.pi * 0.2, 1.2566, rel_tol=1e-4)


@pytest.mark.parametrize("words, message", [
    (["helix", "--radius", "-1"], "argument --radius: expected a number > 0, got '-1'"),
    (["helix", "--speed", "0"], "argument --speed: expected a number > 0, got '0'"),
    (["helix", "--turns", "nan"], "argument --turns: expected a finite number, got 'nan'"),
    (["sweep", "--band", "-1"], "argument --band: expected a number > 0, got '-1'"),
])
def test_rov_lab_refuses_a_quantity_out_of_range_before_it_flies(capsys, words, message):
    """Before, `rov-lab helix --radius -1` printed its flight plan, then failed with exit 1."""
    with pytest.raises(SystemExit) as stop:
        lab_cli.parser().parse_args(words)
    assert stop.value.code == 2 and message in capsys.readouterr().err


def test_rov_gcs_and_rov_lab_say_the_same_of_a_bad_helix_radius(capsys):
    for parser in (gcs_cli.build_parser(), lab_cli.parser()):
        with pytest.raises(SystemExit):
            parser.parse_args(["helix", "--radius", "-1"])
        assert "argument --radius: expected a number > 0, got '-1'" in capsys.readouterr().err


@pytest.mark.parametrize("turns, message", [("-1", "expected a number > 0, got '-1'"),
                                            ("0", "expected a number > 0, got '0'"),
                                            ("nan", "expected a finite number, got 'nan'")])
def test_rov_lab_all_refuses_bad_turns_before_it_tunes(capsys, tmp_path, turns, message):
    """Before, `rov-lab all --turns -1` ran tune, step and sweep (minutes) and failed in helix with exit 1; and
    `if args.turns` would have passed --turns 0 over as helix's default."""
    out = tmp_path / "all"
    with pytest.raises(SystemExit) as stop:
        lab_cli.main(["all", "--out", str(out), "--turns", turns, "--quiet"])
    assert stop.value.code == 2
    assert f"rov-lab all: error: argument --turns: {message}" in capsys.readouterr().err
    assert not out.exists()                     # nothing ran
