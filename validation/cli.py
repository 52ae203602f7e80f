"""`gyroval` command line: parses, calls, prints; no physics here.

Every command takes ``--params FILE`` and the overrides ``--vdc --vdc-drive --vac --omega --q``.
Inputs (ranges, files, output directories) are checked before any computation
(validation.cli_checks); exit codes and the clean stdout are validation.console's:
0 result, 1 numerical failure or regression, 2 usage error (one line), 130 interrupted.

This module is the parser and ``main``; the commands are in validation/commands_*.py (models,
continuation, gyro, studies), what they share in validation/cli_common.py.
"""

from __future__ import annotations

import argparse
import sys
from typing import Callable

from gyroval.rom.errors import EXIT_USAGE
from gyroval.validation.cli_common import add_device_options
from gyroval.validation.commands_continuation import cmd_folds, cmd_frc
from gyroval.validation.commands_gyro import cmd_rate, cmd_tune
from gyroval.validation.commands_models import cmd_modes, cmd_orbit, cmd_params, cmd_simulate, cmd_static
from gyroval.validation.commands_studies import cmd_converge, cmd_envelope, cmd_modes_study, cmd_regress, cmd_report
from gyroval.validation.console import run as run_command


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit code 2, no usage dump)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="gyroval", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def add(name: str, func: Callable, help_text: str, json_flag: bool = True,
            vac: bool = True) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text)
        add_device_options(p, vac)
        if json_flag:
            p.add_argument("--json", action="store_true", help="machine-readable output")
        p.set_defaults(func=func)
        return p

    add("params", cmd_params, "print the effective device parameters as TOML (the --params format)",
        json_flag=False)
    def add_modes(p):
        p.add_argument("--modes", type=int, default=1, metavar="N",
                       help="ROM modes per bending plane, 1..8 (default 1: the seed's single-mode model)")
        return p

    def add_model(p):
        p.add_argument("--model", choices=("rom", "fem"), default="rom", help="ROM (default) or exudyn FEM")
        p.add_argument("--elements", type=int, default=8, metavar="N", help="FEM beam elements (default 8)")
        add_modes(p)

    add_model(add("modes", cmd_modes, "first linear natural frequencies (gyroscopic, about the static state)"))
    add_model(add("static", cmd_static, "static equilibrium under V_DC and the static pull-in voltage"))
    p = add("simulate", cmd_simulate, "transient to steady state at one excitation frequency")
    add_model(p)
    p.add_argument("--freq-hz", type=float, required=True, metavar="F", help="excitation frequency, Hz")
    p.add_argument("--max-periods", type=int, default=5000, metavar="N", help="give up after N periods")
    p.add_argument("--start", choices=("linear", "rest"), default="linear",
                   help="initial state: linear steady response (default) or rest")

    p = add("orbit", cmd_orbit, "periodic orbit at one excitation frequency (Newton-Krylov) and its multipliers")
    add_model(p)
    p.add_argument("--freq-hz", type=float, required=True, metavar="F", help="excitation frequency, Hz")
    p.add_argument("--start", choices=("rom-upper", "rom-lower", "rom-unstable", "rest"), default="rom-upper",
                   help="start: a ROM orbit at F (default: the upper, resonant branch) or rest")

    def add_range(p):
        p.add_argument("--freq-min-hz", type=float, metavar="F", help="lower end (default: -3 %% of resonance)")
        p.add_argument("--freq-max-hz", type=float, metavar="F", help="upper end (default: +3 %% of resonance)")
        p.add_argument("--discretisation", choices=("collocation", "shooting"), default="collocation")
        p.add_argument("--out", required=True, metavar="DIR", help="output directory")

    p = add("frc", cmd_frc, "frequency-response curves with stability and special points (continuation)",
            vac=False)
    p.add_argument("--vac", dest="vac_list", type=float, action="append", metavar="V",
                   help="AC amplitude, V (repeat for several curves; default: the device's)")
    add_range(p)
    add_model(p)
    p = add("folds", cmd_folds, "fold curves in (excitation frequency, v_ac): the bistable region")
    p.add_argument("--vac-max", type=float, default=2.0, metavar="V", help="largest v_ac, V (default 2)")
    add_range(p)
    add_modes(p)
    p = add("modes-study", cmd_modes_study, "ROM accuracy against mode count: statics, pull-in and "
            "frequencies for N = 1, 2, 3 vs the FEM and the closed form (Omega = 0)")
    p.add_argument("--modes", dest="modes_list", type=int, nargs="+", default=[1, 2, 3], metavar="N",
                   help="mode counts per bending plane (default 1 2 3)")
    p.add_argument("--elements", type=int, default=8, metavar="N", help="FEM beam elements (default 8)")
    p.add_argument("--no-fem", action="store_true", help="ROM and closed form only")
    p.add_argument("--frc", action="store_true", help="also the FRC check points (0.1 V, 1 V: extrema, folds) per N "
                   "against FEM periodic orbits: the quick report, errors per N (a few minutes)")
    p.add_argument("--frc-elements", type=int, default=4, metavar="N", help="FEM elements of --frc (default 4)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p = add("report", cmd_report, "validate the ROM against the exudyn model; HTML + Markdown + JSON + figures",
            vac=False)
    p.add_argument("--out", default="gyroval-report", metavar="DIR", help="output directory (default gyroval-report)")
    p.add_argument("--vac", dest="vac_list", type=float, action="append", metavar="V",
                   help="drive amplitudes of the checked FRCs (repeat; default 0.1 and 1.0)")
    p.add_argument("--points", type=int, metavar="N", help="FEM-checked points per curve (default 10, quick 3)")
    p.add_argument("--elements", type=int, metavar="N", help="FEM beam elements (default 8)")
    p.add_argument("--workers", type=int, default=2, metavar="N", help="local worker processes (default 2)")
    p.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler tcp://host:port (extra 'dask')")
    p.add_argument("--quick", action="store_true", help="smaller run, about a minute")
    p.add_argument("--envelope", metavar="DIR", help="add the section of a `gyroval envelope --out DIR` run")
    p.add_argument("--steps-per-period", type=int, metavar="N", help="FEM time steps per forcing period (600)")
    p.add_argument("--max-periods", type=int, metavar="N", help="FEM transient length limit (600)")
    p.add_argument("--fold-continuation", action=argparse.BooleanOptionalAction, default=None,
                   help="the FEM folds by Newton-Picard continuation at the folding v_ac (default: on; "
                        "~300-400 periods per fold: ~15-21 s CPU each at 8 elements)")
    p.add_argument("--rate", action="store_true", help="also the rate response against FEM periodic orbits at 3 "
                   "rates per v_ac (off by default: 6 more FEM orbits, metrics rate.*)")
    p.add_argument("--modes", dest="modes_list", type=int, nargs="+", default=[1], metavar="N",
                   help="ROM modes per plane (default 1); several: the report's ROM has the first, and every "
                        "error is repeated per N against the same FEM runs (metrics modes.N<n>.*)")
    g = p.add_argument_group("frequency sweeps (off by default: about 10 min more on 2 cores)")
    g.add_argument("--sweep", action="store_true",
                   help="FEM and ROM stepwise sweeps up and down through the bistable band")
    g.add_argument("--sweep-vac", type=float, metavar="V", help="drive amplitude swept (default: largest folding one)")
    g.add_argument("--sweep-step-hz", type=float, metavar="HZ", help="grid step (default 5)")
    g.add_argument("--sweep-refine-hz", type=float, metavar="HZ", help="jump bisected to this (default 0.5)")
    g.add_argument("--sweep-elements", type=int, metavar="N", help="FEM elements of the sweeps (default 4)")
    g.add_argument("--sweep-max-periods", type=int, metavar="N", help="periods per sweep step at most (1000)")
    p = add("regress", cmd_regress, "compare a run's metrics with a stored baseline; exit 1 if worse")
    p.add_argument("--baseline", required=True, metavar="FILE", help="baseline JSON (validation/baselines/)")
    p.add_argument("--metrics", metavar="FILE", help="metrics.json of a report run (default: recompute the "
                                                     "ROM side against the FEM reference stored in the baseline)")
    p.add_argument("--create", action="store_true", help="write --baseline from --metrics with default tolerances")
    from gyroval.validation.rate_command import add_arguments as add_rate_arguments
    add_rate_arguments(add("rate", cmd_rate, "sense response against the rotation rate (continuation in Omega): "
                                            "scale factor, nonlinearity, quadrature; rate.json/csv/png"))
    from gyroval.validation.tune_command import add_arguments as add_tune_arguments
    add_tune_arguments(add("tune", cmd_tune, "mode matching by electrostatic tuning: both first frequencies "
                                            "against one electrode's bias, the matching bias; tune.json/csv/png"))
    from gyroval.validation import envelope_cli
    p = sub.add_parser("envelope", help=envelope_cli.HELP, description=envelope_cli.HELP)
    envelope_cli.add_arguments(p)
    p.set_defaults(func=cmd_envelope)
    p = add("converge", cmd_converge, "beam-element convergence study of the exudyn model vs exact values")
    p.add_argument("--elements", dest="elements_list", type=int, nargs="+", default=[2, 4, 8, 16, 32, 64],
                   metavar="N", help="meshes (default 2 4 8 16 32 64)")
    p.add_argument("--formulations", nargs="+", choices=("cable", "cable2d", "ancf_beam", "ge_beam"),
                   help="exudyn beam formulations (default: all)")
    p.add_argument("--nonlinear", action="store_true", help="also the FEM folds and peak drive amplitude at "
                   "--vac (default the device's) vs elements (slow: ~20 min at 2 4 8 16)")
    p.add_argument("--nonlinear-elements", type=int, nargs="+", metavar="N",
                   help="meshes of --nonlinear (default 2 4 8 16; errors against the finest)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return int(exc.code or 0)
    args.outputs = []  # what the command prints on stdout, written after it (console.run)
    return run_command(args.command, lambda: args.func(args), args.outputs)


if __name__ == "__main__":
    sys.exit(main())
