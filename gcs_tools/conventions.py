"""Command-line conventions shared by rov-gcs and rov-lab (docs/view.md, "The command line"):

- global options work before or after the subcommand (`rov-gcs --json status` = `rov-gcs status --json`):
  each subcommand also accepts the global options whose flags it does not define itself, without a default
  of its own, so the value given before the subcommand stands unless one is given after it;
- under --json every error is one JSON object on stderr, {"error": text, "exit_code": n}, usage errors too, and
  every note (a line for people: what a recorder does, which vehicle answered) one {"note": text}, so that each
  line of stderr parses;
- `--version` (also after a subcommand), and `--print-completion bash|zsh` (shtab: the script is generated from
  the parser, so it cannot fall behind it);
- every option's default is in its help line (DefaultsHelp), unless the help says it already;
- a quantity that must be positive or finite is checked by the parser (`positive`, `finite`), so a bad value
  is refused before anything runs, in argparse's one line and exit 2.
"""
from __future__ import annotations

import argparse
import copy
import json
import math
import sys
from importlib import metadata

import shtab

PACKAGE = "rov-sitl"


def finite(text: str) -> float:
    """argparse type: a finite number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def positive(text: str) -> float:
    """argparse type: a finite number > 0."""
    v = finite(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return v


def version(prog: str) -> str:
    try:
        return f"{prog} {metadata.version(PACKAGE)}"
    except metadata.PackageNotFoundError:       # run from a checkout that was never installed
        return f"{prog} (not installed)"


class DefaultsHelp(argparse.HelpFormatter):
    """Every option's default in its help line, as ArgumentDefaultsHelpFormatter writes it, but not for
    flags and options whose help already says what happens without them."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("default" in text or action.default is None or action.default is False
                or action.default == argparse.SUPPRESS or not action.option_strings):
            return text
        return f"{text} (default: %(default)s)"


class RawDefaultsHelp(DefaultsHelp, argparse.RawDescriptionHelpFormatter):
    """DefaultsHelp, with the description's own layout kept (a module docstring as `--help`'s text)."""


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are JSON when `json_errors` is set (subparsers share the class)."""
    json_errors = False

    def error(self, message: str):
        if Parser.json_errors:
            emit_error(f"{self.prog}: {message}", 2)
            sys.exit(2)
        super().error(message)


def emit_error(text: str, code: int, as_json: bool | None = None) -> None:
    """One line on stderr: the text, or {"error", "exit_code"} under --json."""
    as_json = Parser.json_errors if as_json is None else as_json
    print(json.dumps({"error": text, "exit_code": code}) if as_json else text, file=sys.stderr, flush=True)


def note(text: str, as_json: bool | None = None) -> None:
    """A line for people on stderr (not an error): the text, or {"note": text} under --json."""
    as_json = Parser.json_errors if as_json is None else as_json
    print(json.dumps({"note": text}) if as_json else text, file=sys.stderr, flush=True)


def json_requested(argv: list[str] | None) -> bool:
    """--json anywhere on the command line (so that even a usage error before parsing is JSON)."""
    return "--json" in (sys.argv[1:] if argv is None else argv)


def finish(parser: argparse.ArgumentParser, prog: str) -> None:
    """Add --version and --print-completion, repeat the global options on every subcommand, and show every
    option's default in its help (DefaultsHelp, where a parser has argparse's plain formatter)."""
    parser.add_argument("--version", action="version", version=version(prog))
    shtab.add_argument_to(parser, ["--print-completion"], help="print a bash or zsh completion script")
    globals_ = [a for a in parser._actions if a.option_strings and a.dest not in ("help", "version")
                and not isinstance(a, (argparse._VersionAction, argparse._HelpAction))
                and "--print-completion" not in a.option_strings]
    if parser.formatter_class is argparse.HelpFormatter:
        parser.formatter_class = DefaultsHelp
    for sub_action in parser._subparsers._group_actions if parser._subparsers else []:
        for sub in set(sub_action.choices.values()):
            if sub.formatter_class is argparse.HelpFormatter:
                sub.formatter_class = DefaultsHelp
            if "--version" not in sub._option_string_actions:
                sub.add_argument("--version", action="version", version=version(prog), help=argparse.SUPPRESS)
            for action in globals_:
                if any(flag in sub._option_string_actions for flag in action.option_strings):
                    continue              # the subcommand's own option of that name wins (e.g. wait --timeout)
                again = copy.copy(action)
                again.default = argparse.SUPPRESS
                again.help = argparse.SUPPRESS    # listed once, in the main --help
                sub._add_action(again)
