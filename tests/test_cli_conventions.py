"""The command lines follow common conventions: global options before or after the subcommand, JSON errors
under --json (usage errors too), --version on every command, bash and zsh completion scripts that a shell
loads."""
from __future__ import annotations

import json
import shutil
import subprocess

import pytest

from gcs_tools.cli import build_parser
from tests.gcs_helpers import ROV_GCS, VENV_BIN, free_port

COMMANDS = ("rov-gcs", "rov-lab", "rov-vehicle")


def run(*args: str, command: str = ROV_GCS) -> subprocess.CompletedProcess:
    return subprocess.run([command, *args], capture_output=True, text=True, timeout=60)


def test_global_options_parse_before_or_after_the_subcommand():
    before = build_parser().parse_args(["--json", "--timeout", "3", "status"])
    after = build_parser().parse_args(["status", "--json", "--timeout", "3"])
    neither = build_parser().parse_args(["status"])
    assert (before.json, before.timeout) == (after.json, after.timeout) == (True, 3.0)
    assert (neither.json, neither.timeout) == (False, 10.0)
    # a subcommand's own option of the same name keeps its meaning: wait --timeout is the wait's
    waited = build_parser().parse_args(["--timeout", "4", "wait", "armed", "--timeout", "30"])
    assert (waited.timeout, waited.wait_timeout) == (4.0, 30.0)


@pytest.mark.parametrize("where", ["before", "after"])
def test_errors_under_json_are_one_json_object(where):
    port = str(free_port())
    args = (["--json", "--timeout", "1", "--connect", f"udpin:127.0.0.1:{port}", "status"] if where == "before"
            else ["status", "--json", "--timeout", "1", "--connect", f"udpin:127.0.0.1:{port}"])
    p = run(*args)
    assert p.returncode == 3 and p.stdout == ""
    error = json.loads(p.stderr)
    assert error["exit_code"] == 3 and "no vehicle heartbeat" in error["error"]


def test_usage_errors_under_json_are_json_and_plain_otherwise():
    p = run("--json", "no-such-command")
    assert p.returncode == 2 and json.loads(p.stderr)["exit_code"] == 2
    assert "invalid choice" in json.loads(p.stderr)["error"]
    p = run("no-such-command")
    assert p.returncode == 2 and "invalid choice" in p.stderr and not p.stderr.lstrip().startswith("{")


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_a_version(command):
    p = run("--version", command=str(VENV_BIN / command))
    assert p.returncode == 0 and p.stdout.startswith(f"{command} 0.")


@pytest.mark.parametrize("args", [("status", "--version"), ("mission", "--version"), ("record", "--version")])
def test_version_works_after_a_subcommand_too(args):
    p = run(*args)
    assert p.returncode == 0 and p.stdout.startswith("rov-gcs 0."), p.stderr


@pytest.mark.parametrize("command", COMMANDS)
def test_bash_loads_the_completion_script(command, tmp_path):
    p = run("--print-completion", "bash", command=str(VENV_BIN / command))
    assert p.returncode == 0
    script = tmp_path / f"{command}.bash"
    script.write_text(p.stdout)
    shell = subprocess.run(["bash", "-c", f"source {script} && complete -p {command}"], capture_output=True,
                           text=True, timeout=30)
    assert shell.returncode == 0 and command in shell.stdout, shell.stderr


def test_the_completion_scripts_know_the_subcommands():
    bash = run("--print-completion", "bash").stdout
    zsh = run("--print-completion", "zsh").stdout
    assert zsh.startswith("#compdef rov-gcs")
    for name in ("status", "record", "convert", "view", "plot"):
        assert name in bash and name in zsh
    if shutil.which("zsh"):
        assert subprocess.run(["zsh", "-n", "-c", zsh], timeout=30).returncode == 0


@pytest.mark.parametrize("build", ["gcs", "lab"])
def test_every_options_default_is_in_its_help(build):
    """rov-gcs and rov-lab: each subcommand's option with a default shows it in `--help` (rov-lab showed none)."""
    import argparse

    from gcs_tools.lab.cli import parser as lab_parser
    top = build_parser() if build == "gcs" else lab_parser()
    subs = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction)).choices
    checked = 0
    for name, sub in subs.items():
        text = " ".join(sub.format_help().split())
        for action in sub._actions:
            if (action.option_strings and action.default not in (None, False, argparse.SUPPRESS)
                    and "default" not in (action.help or "")):
                assert f"(default: {action.default})" in text, f"{name} {action.option_strings[0]}"
                checked += 1
    assert checked > 10
