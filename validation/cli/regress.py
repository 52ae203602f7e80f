"""`gyroval regress`: a run's metrics (a report's metrics.json or an envelope_metrics.json, or the
ROM side recomputed against the FEM reference stored in the baseline) against a baseline; exit 1
if worse; ``--create`` writes a baseline from a metrics file."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Callable

from gyroval.validation.cli import inputs as checks
from gyroval.validation.cli.common import add_device_options, add_json_option, device_params, emit
from gyroval.validation.cli.inputs import CliError
from gyroval.validation.files import atomic_write_json

NAME = "regress"
HELP = "compare a run's metrics with a stored baseline; exit 1 if worse"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_device_options(p)
    add_json_option(p)
    p.add_argument("--baseline", required=True, metavar="FILE", help="baseline JSON (validation/baselines/)")
    p.add_argument("--metrics", metavar="FILE", help="metrics.json of a report run (default: recompute the "
                                                     "ROM side against the FEM reference stored in the baseline)")
    p.add_argument("--create", action="store_true", help="write --baseline from --metrics with default tolerances")


def load_json_input(path: str, option: str) -> dict:
    """A report's metrics file or baseline (validation.report.metrics_file.load_json) on a checked
    regular file; its "cannot read / not valid JSON" errors (ValueError) are usage errors naming
    the option."""
    from gyroval.validation.report.metrics_file import load_json

    checks.check_input_file(path, option)
    try:
        return load_json(path, option)
    except ValueError as exc:
        raise CliError(str(exc)) from None


def load_envelope_input(path: str, option: str) -> dict:
    """An envelope_metrics.json or envelope baseline on a checked regular file."""
    from gyroval.validation.envelope import metrics as envelope_file

    return envelope_file.load(checks.check_input_file(path, option), option)


def _create(args: argparse.Namespace, load: Callable[[str, str], dict], check: Callable[[dict], None],
            what: str) -> None:
    """--create: --baseline written from --metrics (its producer's check first) with default tolerances."""
    from gyroval.validation.baseline import make_baseline

    checks.check_name_lengths(Path(args.baseline), "--baseline")
    if Path(args.baseline).is_dir():
        raise CliError(f"--baseline {args.baseline}: is a directory (--create writes a file)")
    checks.check_out_dir(str(Path(args.baseline).parent), "--baseline")
    doc = load(args.metrics, "--metrics")
    check(doc)
    base = make_baseline(doc)
    atomic_write_json(Path(args.baseline), base)
    n = sum("tolerance" in m for m in base["metrics"].values())
    emit(args, {"baseline": args.baseline, "metrics_with_tolerance": n},
         f"wrote {what} {args.baseline} ({n} metrics with tolerances)")


def _compare(args: argparse.Namespace, load: Callable[[str, str], dict], recompute: Callable[[dict], dict]) -> None:
    """The run (--metrics, or the ROM side recomputed against the baseline's FEM reference) against
    the baseline; exit 1 if a metric is worse or missing."""
    from gyroval.validation.baseline import check_baseline, compare_to_baseline, summary_lines

    baseline = load(args.baseline, "--baseline")
    check_baseline(baseline, f"--baseline {args.baseline}")
    run_doc = load(args.metrics, "--metrics") if args.metrics else recompute(baseline)
    result = compare_to_baseline(run_doc, baseline)
    emit(args, result, "\n".join(summary_lines(result)))
    if result["worse"] or result["missing"] or not result["checked"]:
        raise SystemExit(1)


#: device options regress has no use for: the run is compared at the baseline's device
_IGNORED = (("vdc", "--vdc"), ("vdc_drive", "--vdc-drive"), ("vac", "--vac"), ("omega", "--omega"), ("q", "--q"))


def _refuse_ignored_options(args: argparse.Namespace) -> None:
    """A device option regress would not use is a usage error naming it (the baseline fixes the
    operating point its FEM reference was computed at; --params only replaces the ROM's device
    when the ROM side is recomputed)."""
    for dest, option in _IGNORED:
        if getattr(args, dest, None) is not None:
            raise CliError(f"{option} = {getattr(args, dest)!r}: regress compares at the baseline's operating "
                           f"point (its FEM reference), so {option} would be ignored; drop it")
    if args.params and (args.metrics or args.create):
        raise CliError(f"--params {args.params}: used only when regress recomputes the ROM side (no --metrics); "
                       f"it would be ignored here")


def run(args: argparse.Namespace) -> None:
    from gyroval.validation.envelope import metrics as envelope_file
    from gyroval.validation.envelope.rescore import rom_against_reference
    from gyroval.validation.report.metrics_file import check_baseline_source
    from gyroval.validation.report.rescore import rom_metrics_against_baseline

    _refuse_ignored_options(args)
    for option, path in (("--metrics", args.metrics), ("--baseline", None if args.create else args.baseline)):
        if path is not None:   # a regular file before anything reads it (a FIFO would block)
            checks.check_input_file(path, option)
    if envelope_file.is_envelope_file(args.metrics if args.create else args.baseline):
        if args.create:
            _create(args, load_envelope_input, lambda doc: None, "envelope baseline")
        else:
            _compare(args, load_envelope_input, rom_against_reference)
        return
    if args.create:
        if not args.metrics:
            raise CliError("--create needs --metrics FILE (a report's metrics.json)")
        _create(args, load_json_input, check_baseline_source, "baseline")
    else:
        _compare(args, load_json_input,
                 lambda baseline: rom_metrics_against_baseline(baseline, device_params(args) if args.params else None))
