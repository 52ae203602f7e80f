"""`gyroval converge`: the beam-element convergence study of the exudyn model against exact values
(gyroval.fem.convergence), optionally the FEM folds and peak amplitude against elements;
``--model solid``: the solid model's p-, h- and mode-count study (validation.cli.converge_solid)."""

from __future__ import annotations

import argparse
import csv
import io
from dataclasses import asdict
from pathlib import Path

from gyroval.validation.cli import inputs as checks
from gyroval.validation.cli.converge_solid import add_solid_arguments, run_solid
from gyroval.validation.cli.common import (
    add_device_options, add_json_option, check_range, device_params, emit, progress_note)
from gyroval.validation.cli.inputs import CliError
from gyroval.validation.files import atomic_write_json, atomic_write_text, save_figure

NAME = "converge"
HELP = "beam-element convergence study of the exudyn model vs exact values (--model solid: the solid's study)"

#: options of the solid study only (the beam study refuses them)
SOLID_ONLY = ("orders", "mesh_size", "mesh_sizes", "order", "mode_order", "grading_levels", "solid_modes", "mode_counts",
              "sequences", "freq_hz", "steps_per_period", "no_orbits", "folds", "cache_dir")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_device_options(p)
    add_json_option(p)
    p.add_argument("--model", choices=("fem", "solid"), default="fem",
                   help="fem: the beam elements against exact values (default); solid: the 3D solid's p-, h- and "
                        "mode-count study against its extrapolated limits (optional extra 'solid')")
    p.add_argument("--elements", dest="elements_list", type=int, nargs="+", default=[2, 4, 8, 16, 32, 64],
                   metavar="N", help="meshes (default 2 4 8 16 32 64)")
    p.add_argument("--formulations", nargs="+", choices=("cable", "cable2d", "ancf_beam", "ge_beam"),
                   help="exudyn beam formulations (default: all)")
    p.add_argument("--nonlinear", action="store_true", help="also the FEM folds and peak drive amplitude at "
                   "--vac (default the device's) vs elements (slow: ~20 min at 2 4 8 16)")
    p.add_argument("--nonlinear-elements", type=int, nargs="+", metavar="N",
                   help="meshes of --nonlinear (default 2 4 8 16; errors against the finest)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    add_solid_arguments(p)


def run(args: argparse.Namespace) -> None:
    from gyroval.validation.ranges import ELEMENTS

    if args.model == "solid":
        beam = [o for o, v in (("--formulations", args.formulations), ("--nonlinear", args.nonlinear or None),
                               ("--nonlinear-elements", args.nonlinear_elements)) if v is not None]
        if beam or args.elements_list != [2, 4, 8, 16, 32, 64]:
            raise CliError(f"{(beam or ['--elements'])[0]}: an option of the beam study, not of --model solid")
        return run_solid(args, device_params(args))
    given = [o for o in SOLID_ONLY if getattr(args, o) not in (None, False)]
    if given:
        raise CliError(f"--{given[0].replace('_', '-')}: an option of --model solid, not of the beam study")
    from gyroval.fem.convergence import FORMULATIONS, rates, run_study  # exudyn loads here

    unused = [opt for opt, v in (("--vdc", args.vdc), ("--vdc-drive", args.vdc_drive), ("--vac", args.vac),
                                 ("--omega", args.omega), ("--q", args.q))
              if v is not None and not (args.nonlinear and opt == "--vac")]
    if unused:
        raise CliError(f"{unused[0]} = {getattr(args, unused[0][2:].replace('-', '_'))!r}: not used by converge (the study "
                       f"compares the beam's first frequencies and static deflection at Omega = 0 without "
                       f"electrostatics or damping with their exact values); drop it")
    nl_elements = args.nonlinear_elements or [2, 4, 8, 16]
    if args.nonlinear and (len(set(nl_elements)) != len(nl_elements) or len(nl_elements) < 3
                           or not all(ELEMENTS.contains(n) for n in nl_elements)):
        raise CliError(f"--nonlinear-elements = {' '.join(map(str, nl_elements))}: give at least three different "
                       f"meshes in {ELEMENTS.text()} (errors against the finest, a rate across the others)")
    params = device_params(args)
    out = checks.check_out_dir(args.out)
    for n in args.elements_list:
        check_range(ELEMENTS, n, "--elements")
    if len(set(args.elements_list)) < len(args.elements_list) or len(args.elements_list) < 2:
        raise CliError(f"--elements = {' '.join(map(str, args.elements_list))}: give at least two different "
                       f"meshes, each once (a convergence rate is fitted across meshes)")
    forms = args.formulations or list(FORMULATIONS)
    checks.make_out_dir(out)
    progress_note(args, f"{len(forms) * len(args.elements_list)} exudyn linear and static analyses")
    rows = run_study(params.device, elements=tuple(args.elements_list), formulations=tuple(forms))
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
    emit(args, data, "\n".join(lines))


def _converge_nonlinear(args, params, elements: list[int], out, lines: list[str]) -> dict:
    """--nonlinear: FEM folds and peak drive amplitude vs elements (gyroval.fem.fold_convergence)."""
    from gyroval.fem.fold_convergence import fold_rates, fold_study  # exudyn loads here

    vac = params.v_ac_v if args.vac is None else float(args.vac)
    progress_note(args, f"FEM fold continuations and peak orbits at v_ac = {vac:g} V on {len(elements)} meshes")
    rows = fold_study(params.device, params.operating.replace(v_ac_v=vac), tuple(elements))
    res = {"v_ac_v": vac, "rows": [asdict(r) for r in rows], "rates": fold_rates(rows)}
    atomic_write_json(out / "convergence_nonlinear.json", res)
    lines.append(f"{'elements':>8} {'fold1 (Hz)':>14} {'fold2 (Hz)':>14} {'peak drive amp':>15}")
    lines += [f"{r.n_elements:>8} {_nz(r.fold1_hz, '.4f'):>14} {_nz(r.fold2_hz, '.4f'):>14} "
              f"{_nz(r.peak_drive_amplitude, '.6f'):>15}" for r in rows]
    lines += [f"observed rate ({k}): {_nz(v['rate'], '.2f')}" for k, v in res["rates"].items()]
    return res


def _nz(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def write_outputs(rows, out: Path) -> dict[str, Path]:
    """convergence.csv, convergence.json (rows + rates; a non-finite number is null) and
    convergence.png (log-log errors against element length), each written atomically."""
    from gyroval.fem.convergence import rates

    paths = {"csv": out / "convergence.csv", "json": out / "convergence.json", "png": out / "convergence.png"}
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(asdict(rows[0]).keys()), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(asdict(r))
    atomic_write_text(paths["csv"], buf.getvalue())
    atomic_write_json(paths["json"], {"rows": [asdict(r) for r in rows], "rates": rates(rows)}, indent=2)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for form in sorted({r.formulation for r in rows}):
        rs = [r for r in rows if r.formulation == form]
        h = [r.h_m * 1e6 for r in rs]
        axes[0].loglog(h, [max(abs(r.sense_rel_error), 1e-16) for r in rs], "o-", label=form)
        axes[1].loglog(h, [max(abs(r.static_y_rel_error), 1e-16) for r in rs], "o-", label=form)
    for ax, title in zip(axes, ("first sense frequency", "static CoM deflection (y)")):
        ax.set_xlabel("element length h (um)")
        ax.set_ylabel("|relative error| vs exact Euler-Bernoulli")
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    save_figure(fig, paths["png"], dpi=120)
    plt.close(fig)
    return paths
