"""`gyroval report`: the ROM against the exudyn model, point by point (validation.report);
HTML, Markdown, JSON and figures in --out."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gyroval.validation.cli import inputs as checks
from gyroval.validation.cli.common import add_device_options, add_json_option, check_range, device_params, emit, mode_counts

NAME = "report"
HELP = "validate the ROM against the exudyn model; HTML + Markdown + JSON + figures"


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_device_options(p, vac=False)
    add_json_option(p)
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
                   help="the FEM folds on the one-period map at the folding v_ac (default: on)")
    p.add_argument("--fold-method", choices=("direct", "continuation"), default=None,
                   help="how: 'direct' (default: orbits on the branch parameterised by the slow Floquet "
                        "direction, ~120-190 periods per fold) or 'continuation' (the reference: a short "
                        "Newton-Picard continuation through the fold, ~300-400 periods per fold)")
    p.add_argument("--unstable-settle", action=argparse.BooleanOptionalAction, default=None,
                   help="run the plain FEM transient at the unstable check point until it settles on a stable "
                        "branch (default: off: it stops once it has left, ~900 periods on the default device instead "
                        "of ~1 800)")
    p.add_argument("--rate", action="store_true", help="also the rate response against FEM periodic orbits at 3 "
                   "rates per v_ac (off by default: 6 more FEM orbits, metrics rate.*)")
    p.add_argument("--tolerance", type=float, metavar="T",
                   help="the verdict's relative error tolerance (default 1e-3, as the envelope's)")
    p.add_argument("--modes", dest="modes_list", type=int, nargs="+", default=[1], metavar="N",
                   help="ROM modes per plane (default 1); several: the report's ROM has the first, and every "
                        "error is repeated per N against the same FEM runs (metrics modes.N<n>.*)")
    p.add_argument("--solid", action=argparse.BooleanOptionalAction, default=None,
                   help="the model-form section: beam FEM against the 3D solid (default: on; extra 'solid'; "
                        "without NGSolve the section says so)")
    g = p.add_argument_group("frequency sweeps (off by default: about 10 min more on 2 cores)")
    g.add_argument("--sweep", action="store_true",
                   help="FEM and ROM stepwise sweeps up and down through the bistable band")
    g.add_argument("--sweep-vac", type=float, metavar="V", help="drive amplitude swept (default: largest folding one)")
    g.add_argument("--sweep-step-hz", type=float, metavar="HZ", help="grid step (default 5)")
    g.add_argument("--sweep-refine-hz", type=float, metavar="HZ", help="jump bisected to this (default 0.5)")
    g.add_argument("--sweep-elements", type=int, metavar="N", help="FEM elements of the sweeps (default 4)")
    g.add_argument("--sweep-max-periods", type=int, metavar="N", help="periods per sweep step at most (1000)")


def run(args: argparse.Namespace) -> None:
    from gyroval.validation.ranges import WORKERS
    from gyroval.validation.report.envelope import load_for_report
    from gyroval.validation.report.settings import ReportSettings
    from gyroval.validation.report.verdict import verdict_text
    from gyroval.validation.tasks.executors import dask_executor

    from gyroval.validation.report.run import Report  # exudyn and matplotlib load only for a report

    params = device_params(args)
    check_range(WORKERS, args.workers, "--workers")
    vacs = checks.check_vac_list(args.vac_list, params)
    kw = {"vacs": tuple(vacs) if vacs else None, "points": args.points,
          "elements": args.elements, "steps_per_period": args.steps_per_period, "max_periods": args.max_periods,
          "sweep": args.sweep or None, "sweep_vac": args.sweep_vac, "sweep_step_hz": args.sweep_step_hz,
          "sweep_refine_hz": args.sweep_refine_hz, "sweep_elements": args.sweep_elements,
          "sweep_max_periods": args.sweep_max_periods, "fold_continuation": args.fold_continuation,
          "fold_method": args.fold_method,
          "unstable_settle": args.unstable_settle, "rate": args.rate or None, "solid": args.solid, "tolerance": args.tolerance}
    settings = (ReportSettings.quick_settings(**kw) if args.quick
                else ReportSettings(**{k: v for k, v in kw.items() if v is not None}))
    out = checks.check_out_dir(args.out)
    executor = None if args.scheduler is None else checks.scheduler_executor(args.scheduler, dask_executor)
    source = checks.device_source(args.params)
    modes = mode_counts(args.modes_list)
    metrics = Report(params, settings, Path(out), workers=args.workers, executor=executor,
                     progress=not args.json, device_source=source, modes=modes,
                     envelope_doc=load_for_report(args.envelope)).run()
    m = metrics["metrics"]
    lines = [f"wrote {out / 'report.html'}, {out / 'report.md'}, {out / 'metrics.json'}",
             verdict_text(json.loads((out / "verdict.json").read_text()))]
    for key in sorted(k for k in m if k.startswith(("frc.max_rel_err", "rate.scale_factor_rel_diff")) or "jump" in k or "width_hz" in k):
        lines.append(f"{key}: {m[key]['value']}")
    lines.append(f"total wall time {m['cost.total_s']['value']:.1f} s")
    emit(args, metrics, "\n".join(lines))
