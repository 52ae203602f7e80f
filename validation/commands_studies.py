"""`gyroval converge`, `modes-study`, `report`, `regress`, `envelope`: studies over many runs."""

from __future__ import annotations

import argparse
import json

from gyroval.validation import cli_checks as checks
from gyroval.validation.cli_checks import CliError
from gyroval.validation.cli_common import (
    device_params as _device, emit as _emit, check_elements as _check_elements,
    progress_note as _progress_note, mode_counts as _mode_counts)


def cmd_converge(args: argparse.Namespace) -> None:
    from gyroval.fem.convergence import FORMULATIONS, rates, run_study, write_outputs

    unused = [opt for opt, v in (("--vdc", args.vdc), ("--vdc-drive", args.vdc_drive), ("--vac", args.vac),
                                 ("--omega", args.omega), ("--q", args.q))
              if v is not None and not (args.nonlinear and opt == "--vac")]
    if unused:
        raise CliError(f"{unused[0]} = {getattr(args, unused[0][2:].replace('-', '_'))!r}: not used by converge (the study "
                       f"compares the beam's first frequencies and static deflection at Omega = 0 without "
                       f"electrostatics or damping with their exact values); drop it")
    nl_elements = args.nonlinear_elements or [2, 4, 8, 16]
    if args.nonlinear and (len(set(nl_elements)) != len(nl_elements) or len(nl_elements) < 3
                           or not all(1 <= n <= 64 for n in nl_elements)):
        raise CliError(f"--nonlinear-elements = {' '.join(map(str, nl_elements))}: give at least three different "
                       f"meshes in [1, 64] (errors against the finest, a rate across the others)")
    params = _device(args)
    out = checks.check_out_dir(args.out)
    for n in args.elements_list:
        if n < 1 or n > 256:
            raise CliError(f"--elements = {n}: must be in [1, 256]")
    if len(set(args.elements_list)) < len(args.elements_list) or len(args.elements_list) < 2:
        raise CliError(f"--elements = {' '.join(map(str, args.elements_list))}: give at least two different "
                       f"meshes, each once (a convergence rate is fitted across meshes)")
    forms = args.formulations or list(FORMULATIONS)
    checks.make_out_dir(out)
    _progress_note(args, f"{len(forms) * len(args.elements_list)} exudyn linear and static analyses")
    rows = run_study(params, elements=tuple(args.elements_list), formulations=tuple(forms))
    paths = write_outputs(rows, out)
    rt = rates(rows)
    data = {"rates": rt, "rows": [r.__dict__ for r in rows], "files": {k: str(v) for k, v in paths.items()}}
    lines = [f"{'formulation':<10} {'elements':>8} {'sense rel err':>14} {'drive rel err':>14} {'static y':>12}"]
    lines += [f"{r.formulation:<10} {r.n_elements:>8} {r.sense_rel_error:>14.3e} {r.drive_rel_error:>14.3e} "
              f"{r.static_y_rel_error:>12.3e}" for r in rows]
    lines += [f"observed rate ({f}): frequency {rt[f]['sense_rel_error']:.2f}" for f in rt]
    if args.nonlinear:
        data["nonlinear"] = _converge_nonlinear(args, params, nl_elements, out, lines)
    lines.append(f"wrote {', '.join(str(p) for p in paths.values())}")
    _emit(args, data, "\n".join(lines))


def _converge_nonlinear(args, params, elements: list[int], out, lines: list[str]) -> dict:
    """--nonlinear: FEM folds and peak drive amplitude vs elements (gyroval.fem.fold_convergence)."""
    from dataclasses import asdict

    from gyroval.fem.fold_convergence import fold_rates, fold_study

    vac = params.v_ac_v if args.vac is None else float(args.vac)
    _progress_note(args, f"FEM fold continuations and peak orbits at v_ac = {vac:g} V on {len(elements)} meshes")
    rows = fold_study(params, vac, tuple(elements))
    res = {"v_ac_v": vac, "rows": [asdict(r) for r in rows], "rates": fold_rates(rows)}
    (out / "convergence_nonlinear.json").write_text(json.dumps(res, indent=1))
    lines.append(f"{'elements':>8} {'fold1 (Hz)':>14} {'fold2 (Hz)':>14} {'peak drive amp':>15}")
    lines += [f"{r.n_elements:>8} {_nz(r.fold1_hz, '.4f'):>14} {_nz(r.fold2_hz, '.4f'):>14} "
              f"{_nz(r.peak_drive_amplitude, '.6f'):>15}" for r in rows]
    lines += [f"observed rate ({k}): {_nz(v['rate'], '.2f')}" for k, v in res["rates"].items()]
    return res


def _nz(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def cmd_modes_study(args: argparse.Namespace) -> None:
    from gyroval.validation.mode_study import ModeStudySettings, run_study, table, write_outputs

    params = _device(args)
    out = checks.check_out_dir(args.out)
    _mode_counts(args.modes_list)
    settings = ModeStudySettings(modes=tuple(args.modes_list), elements=_check_elements(args))
    if args.frc and (args.no_fem or len(args.modes_list) < 2):
        raise CliError("--frc: needs the FEM (drop --no-fem) and at least two --modes")
    if args.frc and not 1 <= args.frc_elements <= 64:
        raise CliError(f"--frc-elements = {args.frc_elements}: must be an integer in [1, 64]")
    checks.make_out_dir(out)
    rows = run_study(params, settings, fem=not args.no_fem)
    paths = write_outputs(rows, out)
    data = {"rows": rows, "files": {k: str(v) for k, v in paths.items()}, "modes": list(args.modes_list)}
    text = table(rows)
    if args.frc:
        from gyroval.validation.mode_study import frc_rows, frc_table, run_frc_study, write_frc_outputs

        _progress_note(args, f"FRC check points per N: the quick report at {args.frc_elements} elements")
        metrics = run_frc_study(params, tuple(args.modes_list), out, args.frc_elements, progress=not args.json)
        paths |= write_frc_outputs(metrics, out)
        data.update(frc_rows=frc_rows(metrics), files={k: str(v) for k, v in paths.items()})
        text += "\n\n" + frc_table(data["frc_rows"])
    _emit(args, data, text + f"\nwrote {', '.join(str(p) for p in paths.values())}")


def cmd_report(args: argparse.Namespace) -> None:
    from pathlib import Path

    from gyroval.validation.report import Report, ReportSettings
    from gyroval.validation.tasks import dask_executor

    params = _device(args)
    if args.workers < 1:
        raise CliError(f"--workers = {args.workers}: must be >= 1")
    vacs = checks.check_vac_list(args.vac_list, params)
    kw = {"vacs": tuple(vacs) if vacs else None, "points": args.points,
          "elements": args.elements, "steps_per_period": args.steps_per_period, "max_periods": args.max_periods,
          "sweep": args.sweep or None, "sweep_vac": args.sweep_vac, "sweep_step_hz": args.sweep_step_hz,
          "sweep_refine_hz": args.sweep_refine_hz, "sweep_elements": args.sweep_elements,
          "sweep_max_periods": args.sweep_max_periods, "fold_continuation": args.fold_continuation,
          "rate": args.rate or None}
    settings = (ReportSettings.quick_settings(**kw) if args.quick
                else ReportSettings(**{k: v for k, v in kw.items() if v is not None}))
    out = checks.check_out_dir(args.out)
    executor = checks.scheduler_executor(args.scheduler, dask_executor) if args.scheduler else None
    source = checks.device_source(args.params)
    modes = _mode_counts(args.modes_list)
    from gyroval.validation.envelope_report import load_for_report
    metrics = Report(params, settings, Path(out), workers=args.workers, executor=executor,
                     progress=not args.json, device_source=source, modes=modes,
                     envelope_doc=load_for_report(args.envelope)).run()
    m = metrics["metrics"]
    lines = [f"wrote {out / 'report.html'}, {out / 'report.md'}, {out / 'metrics.json'}"]
    for key in sorted(k for k in m if k.startswith(("frc.max_rel_err", "rate.scale_factor_rel_diff")) or "jump" in k or "width_hz" in k):
        lines.append(f"{key}: {m[key]['value']}")
    lines.append(f"total wall time {m['cost.total_s']['value']:.1f} s")
    _emit(args, metrics, "\n".join(lines))


def cmd_regress(args: argparse.Namespace) -> None:
    from gyroval.validation import envelope_regress
    from gyroval.validation.regress import compare_to_baseline

    if envelope_regress.is_envelope_file(args.metrics if args.create else args.baseline):
        data, text, failed = envelope_regress.regress_command(args)
        _emit(args, data, text)
        if failed:
            raise SystemExit(1)
        return

    if args.create:
        from pathlib import Path

        from gyroval.validation.regress import make_baseline
        from gyroval.validation.tasks import atomic_write_text
        if not args.metrics:
            raise CliError("--create needs --metrics FILE (a report's metrics.json)")
        if Path(args.baseline).is_dir():
            raise CliError(f"--baseline {args.baseline}: is a directory (--create writes a file)")
        checks.check_out_dir(str(Path(args.baseline).parent), "--baseline")
        base = make_baseline(checks.load_json_input(args.metrics, "--metrics"))
        atomic_write_text(Path(args.baseline), json.dumps(base, indent=1) + "\n")
        n = sum("tolerance" in m for m in base["metrics"].values())
        _emit(args, {"baseline": args.baseline, "metrics_with_tolerance": n},
              f"wrote baseline {args.baseline} ({n} metrics with tolerances)")
        return
    baseline = checks.load_json_input(args.baseline, "--baseline")
    if args.metrics:
        run = checks.load_json_input(args.metrics, "--metrics")
    else:
        from gyroval.validation.regress import rom_metrics_against_baseline
        run = rom_metrics_against_baseline(baseline, _device(args) if args.params else None)
    from gyroval.validation.regress import summary_lines

    result = compare_to_baseline(run, baseline)
    _emit(args, result, "\n".join(summary_lines(result)))
    if result["worse"] or result["missing"]:
        raise SystemExit(1)


def cmd_envelope(args: argparse.Namespace) -> None:
    from gyroval.validation.envelope_cli import command

    _emit(args, *command(args))
