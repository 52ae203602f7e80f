"""`gyroval modes-study`: ROM accuracy against mode count (validation.studies.mode_study):
statics, pull-in and frequencies for several N against the FEM and the closed form, optionally the
FRC check points per N."""

from __future__ import annotations

import argparse

from gyroval.validation.cli import inputs as checks
from gyroval.validation.cli.common import (
    add_device_options, add_json_option, check_elements, check_range, device_params, emit, mode_counts, progress_note)
from gyroval.validation.cli.inputs import CliError

NAME = "modes-study"
HELP = ("ROM accuracy against mode count: statics, pull-in and frequencies for N = 1, 2, 3 vs the FEM and the "
        "closed form (Omega = 0)")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_device_options(p)
    add_json_option(p)
    p.add_argument("--modes", dest="modes_list", type=int, nargs="+", default=[1, 2, 3], metavar="N",
                   help="mode counts per bending plane (default 1 2 3)")
    p.add_argument("--elements", type=int, default=8, metavar="N", help="FEM beam elements (default 8)")
    p.add_argument("--no-fem", action="store_true", help="ROM and closed form only")
    p.add_argument("--frc", action="store_true", help="also the FRC check points (0.1 V, 1 V: extrema, folds) per N "
                   "against FEM periodic orbits: the quick report, errors per N (a few minutes)")
    p.add_argument("--frc-elements", type=int, default=4, metavar="N", help="FEM elements of --frc (default 4)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")


def run(args: argparse.Namespace) -> None:
    from gyroval.validation.ranges import ELEMENTS
    from gyroval.validation.studies.mode_study import ModeStudySettings, frc_rows, frc_table, run_frc_study, run_study, table, write_frc_outputs, write_outputs

    params = device_params(args)
    out = checks.check_out_dir(args.out)
    mode_counts(args.modes_list)
    settings = ModeStudySettings(modes=tuple(args.modes_list), elements=check_elements(args))
    if args.frc and (args.no_fem or len(args.modes_list) < 2):
        raise CliError("--frc: needs the FEM (drop --no-fem) and at least two --modes")
    if args.frc:
        check_range(ELEMENTS, args.frc_elements, "--frc-elements")
    checks.make_out_dir(out)
    rows = run_study(params, settings, fem=not args.no_fem)
    paths = write_outputs(rows, out)
    data = {"rows": rows, "files": {k: str(v) for k, v in paths.items()}, "modes": list(args.modes_list)}
    text = table(rows)
    if args.frc:
        progress_note(args, f"FRC check points per N: the quick report at {args.frc_elements} elements")
        metrics = run_frc_study(params, tuple(args.modes_list), out, args.frc_elements, progress=not args.json)
        paths |= write_frc_outputs(metrics, out)
        data.update(frc_rows=frc_rows(metrics), files={k: str(v) for k, v in paths.items()})
        text += "\n\n" + frc_table(data["frc_rows"])
    emit(args, data, text + f"\nwrote {', '.join(str(p) for p in paths.values())}")
