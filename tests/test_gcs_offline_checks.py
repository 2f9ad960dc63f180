"""rov-gcs judges what needs no vehicle before it connects: a bad link form, a wrong operand count, a value that is
no number, an unknown mode, a parameter or mission file that cannot be read, or a folder that is not there, is
answered at once in one line with exit 2, not after a wait for a heartbeat that ends in "no vehicle" (exit 3).
Nothing listens on the link here: a run that waited would end with 3 after its --timeout."""
from __future__ import annotations

import pytest

from gcs_tools import cli
from gcs_tools.processes import free_port


@pytest.fixture
def rov_gcs(capsys):
    url = f"udpin:127.0.0.1:{free_port()}"

    def run(*args: str, connect: str = url) -> tuple[int, str]:
        code = cli.main(["--connect", connect, "--timeout", "30", *args])
        return code, capsys.readouterr().err.strip()
    return run


@pytest.mark.parametrize("args, reason", [
    (["mode", "FOO"], "unknown mode 'FOO' (one of STABILIZE"),
    (["wait", "mode", "FOO"], "unknown mode 'FOO'"),
    (["wait", "depth"], "usage: wait depth D"),
    (["wait", "position", "1", "2"], "usage: wait position N E D"),
    (["wait", "depth", "x"], "expected numbers, got x"),
    (["param", "set"], "usage: param set NAME VALUE"),
    (["param", "set", "PSC_POSZ_P", "y"], "expected numbers, got y"),
    (["param", "get"], "usage: param get NAME"),
    (["param", "load", "/nonexistent/defaults.parm"], "cannot read: No such file or directory"),
    (["param", "diff", "/nonexistent/defaults.parm"], "cannot read: No such file or directory"),
    (["param", "save", "/nonexistent/saved.parm"], "no folder /nonexistent"),
    (["mission", "upload", "/nonexistent/survey.waypoints"], "cannot read: No such file or directory"),
    (["mission", "download", "/nonexistent/survey.waypoints"], "no folder /nonexistent"),
    (["mission", "upload"], "usage: mission upload FILE"),
])
def test_bad_operands_are_answered_before_connecting(rov_gcs, args, reason):
    code, err = rov_gcs(*args)
    assert code == 2 and len(err.splitlines()) == 1 and reason in err, err


def test_a_parameter_file_with_a_bad_line_is_refused_before_connecting(rov_gcs, tmp_path):
    bad = tmp_path / "bad.parm"
    bad.write_text("PSC_POSZ_P 2.5\nATC_RAT_RLL_P not-a-number\n")
    code, err = rov_gcs("param", "load", str(bad))
    assert code == 2 and "line 2" in err and len(err.splitlines()) == 1, err


@pytest.mark.parametrize("url, reason", [
    ("foo:bar", "unknown kind 'foo'"),
    ("udpin:127.0.0.1:x", "expected udpin:HOST:PORT with PORT a number 0..65535"),
    ("tcp:127.0.0.1:99999", "expected tcp:HOST:PORT with PORT a number 1..65535"),
    ("udpout:127.0.0.1:0", "PORT a number 1..65535"),
])
def test_a_link_that_is_no_pymavlink_form_is_named_without_pythons_words(rov_gcs, url, reason):
    code, err = rov_gcs("status", connect=url)
    assert code == 2 and reason in err and "invalid literal" not in err, err
