"""`gyroval` command line: parses, calls, prints; no physics here.

Every command takes ``--params FILE`` and the overrides ``--vdc --vdc-drive --vac --omega --q``.
Inputs (ranges, files, output directories) are checked before any computation
(validation.cli.inputs, ranges from validation.ranges); exit codes and the clean stdout are
validation.cli.console's: 0 result, 1 numerical failure or regression, 2 usage error (one line),
130 interrupted (Ctrl-C, or SIGTERM: handled as Ctrl-C).

Each command is one module of validation.cli with ``NAME``, ``HELP``, ``add_arguments(parser)``
and ``run(args)``; :data:`COMMANDS` lists them in the order of ``gyroval --help``.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import tomllib
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from gyroval.rom.errors import EXIT_USAGE
from gyroval.validation.cli import (
    converge, envelope, folds, frc, modes, modes_study, orbit, params, rate, regress, report, simulate, static, tune)
from gyroval.validation.cli.console import run as run_command

#: the commands, in the order of `gyroval --help`
COMMANDS = (params, modes, static, simulate, orbit, frc, folds, modes_study, report, regress, rate, tune, envelope,
            converge)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit code 2, no usage dump)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def package_version() -> str:
    """The installed package's version (its metadata); in a source tree without an installation,
    pyproject.toml's."""
    try:
        return version("gyroval")
    except PackageNotFoundError:
        pyproject = Path(__file__).resolve().parents[2] / "pyproject.toml"
        return tomllib.loads(pyproject.read_text())["project"]["version"]


def _add_ranges(name: str, p: argparse.ArgumentParser) -> None:
    """Each numeric option's help ends with its unit and range from validation.ranges.RANGES."""
    from gyroval.validation.ranges import range_for

    for a in p._actions:
        rng = next((range_for(name, o) for o in a.option_strings if range_for(name, o)), None)
        if rng is not None and a.type in (int, float) and a.help:
            a.help = f"{a.help} {rng.help()}"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="gyroval", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"gyroval {package_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for command in COMMANDS:
        p = sub.add_parser(command.NAME, help=command.HELP, description=command.HELP)
        command.add_arguments(p)
        _add_ranges(command.NAME, p)
        p.set_defaults(func=command.run)
    return parser


def _terminate_as_interrupt(main_pid: int):
    """SIGTERM handler: in the command's own process a KeyboardInterrupt (the Ctrl-C path: one
    line, exit 130, nothing the interrupt touched cached); in a forked worker the default action."""
    def handler(signum, frame):
        if os.getpid() != main_pid:
            signal.signal(signum, signal.SIG_DFL)
            os.kill(os.getpid(), signum)
            return
        raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")
    return handler


def main(argv: list[str] | None = None) -> int:
    """Run one command; SIGTERM is the Ctrl-C path while it runs (the previous handler is back
    afterwards, for a caller that runs commands in its own process)."""
    ours = threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
    if ours:
        signal.signal(signal.SIGTERM, _terminate_as_interrupt(os.getpid()))
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # argparse already printed its one-line usage error
            return int(exc.code or 0)
        args.outputs = []  # what the command prints on stdout, written after it (console.run)
        return run_command(args.command, lambda: args.func(args), args.outputs)
    finally:
        if ours:
            signal.signal(signal.SIGTERM, signal.SIG_DFL)


if __name__ == "__main__":
    sys.exit(main())
