"""`gyroval converge --model solid`: the solid model's p-, h- and mode-count convergence study
(validation.studies.solid_convergence; docs/solid-model.md, "The convergence study"): its
options, their checks (validation.ranges, before any work or file) and its outputs
(solid_convergence.json, .csv, .png; one line per setting on stdout)."""

from __future__ import annotations

import argparse
import csv
import io
import math
from pathlib import Path

from gyroval.validation.cli import inputs as checks
from gyroval.validation.cli.common import emit, progress_note
from gyroval.validation.cli.inputs import CliError
from gyroval.validation.cli.solid import _cache_dir
from gyroval.validation.files import atomic_write_json, atomic_write_text, save_figure

SEQUENCES = ("p", "h", "modes")


def add_solid_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("solid study (--model solid)")
    g.add_argument("--orders", type=int, nargs="+", metavar="P", help="orders of the p sequence (default 2 3 4 5)")
    g.add_argument("--mesh-size", type=float, metavar="M",
                   help="mesh size (Netgen maxh) of the p and mode sequences, m (default 5e-06)")
    g.add_argument("--mesh-sizes", type=float, nargs="+", metavar="M",
                   help="mesh sizes of the h sequence, m (default 1e-05 7.07e-06 5e-06 3.54e-06 2.5e-06)")
    g.add_argument("--order", type=int, metavar="P", help="order of the h sequence (default 2)")
    g.add_argument("--mode-order", type=int, metavar="P", help="order of the mode sequence (default 3)")
    g.add_argument("--grading-levels", type=int, metavar="N", help="grading layers of every mesh (default 3)")
    g.add_argument("--solid-modes", type=int, metavar="N", help="clamped modes of the p and h sequences (default 2)")
    g.add_argument("--mode-counts", type=int, nargs="+", metavar="N",
                   help="clamped modes of the mode sequence (default 1 2 4 8)")
    g.add_argument("--sequences", nargs="+", choices=SEQUENCES, help="which sequences (default all)")
    g.add_argument("--freq-hz", type=float, metavar="F",
                   help="check point of the 1 V orbits, Hz (default 34669.114)")
    g.add_argument("--steps-per-period", type=int, metavar="N", help="time steps per period of orbits and "
                   "folds (default 600)")
    g.add_argument("--no-orbits", action="store_true", help="skip the check-point orbits (and folds)")
    g.add_argument("--folds", action="store_true", help="also the two folds of the solid's FRC at --vac "
                   "(fem.solid.folds, from the ROM's folds at equal detuning; ~100 periods per setting)")
    g.add_argument("--cache-dir", metavar="DIR", help="disk cache of the reduced basis (default "
                   "$XDG_CACHE_HOME/gyroval/solid); 'none': no cache")


def _distinct(values, option: str, rng, least: int) -> tuple:
    for v in values:
        _checked(rng, v, option)
    if len(set(values)) != len(values) or len(values) < least:
        raise CliError(f"{option} = {' '.join(f'{v:g}' for v in values)}: give at least {least} different "
                       f"values, each once (a rate and a limit are fitted across them)")
    return tuple(values)


def _checked(rng, value, option: str):
    """``value`` in the validation.ranges range ``rng`` (CliError naming ``option`` otherwise)."""
    from gyroval.rom.errors import UsageError

    try:
        return rng.check(value, option)
    except UsageError as exc:
        raise CliError(str(exc)) from None


def study_settings(args: argparse.Namespace, params):
    """StudySettings of the options (each checked; CliError naming the option otherwise)."""
    from gyroval.validation.ranges import GRADING_LEVELS, MESH_SIZE, ORDER, SOLID_MODES, STEPS_PER_PERIOD

    for opt in ("--vdc-drive", "--q"):
        if getattr(args, opt[2:].replace("-", "_")) is not None:
            raise CliError(f"{opt}: not used by converge --model solid (common bias --vdc, drive --vac, spin --omega)")
    kw = {}
    if args.orders is not None:
        kw["orders"] = tuple(sorted(_distinct(args.orders, "--orders", ORDER, 3)))
    if args.mesh_sizes is not None:
        kw["mesh_sizes_m"] = _distinct(args.mesh_sizes, "--mesh-sizes", MESH_SIZE, 3)
    if args.mode_counts is not None:
        kw["mode_counts"] = tuple(sorted(_distinct(args.mode_counts, "--mode-counts", SOLID_MODES, 3)))
    for opt, key, rng in (("--mesh-size", "mesh_size_m", MESH_SIZE), ("--order", "h_order", ORDER),
                          ("--grading-levels", "grading_levels", GRADING_LEVELS),
                          ("--solid-modes", "solid_modes", SOLID_MODES), ("--mode-order", "mode_order", ORDER),
                          ("--steps-per-period", "steps_per_period", STEPS_PER_PERIOD)):
        v = getattr(args, opt[2:].replace("-", "_"))
        if v is not None:
            kw[key] = _checked(rng, v, opt)
    if args.mesh_size is not None:
        kw["mode_mesh_size_m"] = kw["mesh_size_m"]
    if args.freq_hz is not None:
        kw["check_freq_hz"] = checks.check_frequency(args.freq_hz, "--freq-hz", params)
    if args.folds and args.no_orbits:
        raise CliError("--folds with --no-orbits: the folds are orbits; drop one")
    from gyroval.validation.studies.solid_convergence import StudySettings

    return StudySettings(**kw, v_dc_v=float(params.v_dc_v) if args.vdc is not None else 10.0,
                         v_ac_v=float(params.v_ac_v) if args.vac is not None else 1.0,
                         omega_rad_s=float(params.omega_rad_s), orbits=not args.no_orbits, folds=bool(args.folds),
                         sequences=tuple(args.sequences or SEQUENCES))


def run_solid(args: argparse.Namespace, params) -> None:
    """The study (resumable from --out/rows/), its files and one line per setting."""
    from gyroval.fem.solid import _ngsolve

    study = study_settings(args, params)
    cache = _cache_dir(args.cache_dir)
    out = checks.check_out_dir(args.out)
    _ngsolve.ngsolve()   # a missing extra: the one-line usage error, before any file
    checks.make_out_dir(out)
    from gyroval.validation.studies.solid_convergence import run_study

    n = sum(len(study.solid(s)) for s in study.sequences)
    progress_note(args, f"{n} solid settings (resumed from {out / 'rows'} where finished)")
    lines = [f"settings: {_echo(study)}", f"{'setting':<12} {'dofs':>8} {'sense (Hz)':>16} {'drive (Hz)':>16} "
             f"{'CoM y (m)':>14} {'pull-in (V)':>12} {'q_max up':>10} {'fold lo (Hz)':>12} {'fold up (Hz)':>12}  basis"]

    def line(row, resumed: bool) -> None:
        v = row.values
        lines.append(f"{row.sequence + ':' + row.label:<12} {row.ndof:>8} {_f(v.get('sense_hz'), '.6f'):>16} "
                     f"{_f(v.get('drive_hz'), '.6f'):>16} {_f(v.get('sense_deflection_m'), '.8e'):>14} "
                     f"{_f(v.get('pullin_v'), '.7f'):>12} {_f(v.get('upper_q_max'), '.6f'):>10} "
                     f"{_f(v.get('lower_fold_hz'), '.4f'):>12} {_f(v.get('upper_fold_hz'), '.4f'):>12}  "
                     f"{'resumed' if resumed else row.basis_source}")

    data = run_study(params.device, study, out / "rows", cache, line)
    for seq, res in data["sequences"].items():
        for q, fit in res["fits"].items():
            lines.append(f"{seq}: {q}: " + _fit_text(fit))
    data["files"] = {k: str(v) for k, v in write_solid_outputs(data, out).items()}
    lines.append(f"wrote {', '.join(data['files'].values())}")
    emit(args, data, "\n".join(lines))


def _echo(study) -> str:
    d = study.to_dict()
    def text(v) -> str:
        return " ".join(map(text, v)) if isinstance(v, (tuple, list)) else (f"{v:g}" if isinstance(v, float) else str(v))

    return ", ".join(f"{k}={text(v)}" for k, v in d.items())


def _f(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _fit_text(fit: dict) -> str:
    if "reference_modes" in fit:
        return (f"against {fit['reference_modes']} modes: " + " ".join("-" if e is None else f"{e:+.1e}"
                                                                     for e in fit["errors"]))
    if fit.get("best") is None:
        return f"no fit ({fit.get('reason')})"
    b = fit[fit["best"]]
    shape = f"rate {b['rate']:.2f} in h" if fit["best"] == "algebraic" else f"contraction {b['contraction']:.3f}"
    text = (f"{fit['best']} ({shape}, fit residual {b['residual']:.2g}), limit {fit['limit']:.10g}, "
            f"finest error {fit['errors'][-1]:+.2e}, two-fit spread {fit['spread']:.1e}")
    if not fit.get("contracting", True):
        text += "; the steps do not shrink: pre-asymptotic, the limit is not to be trusted"
    if fit.get("errors_vs_p_limit"):
        text += f"; finest vs the p limit {fit['errors_vs_p_limit'][-1]:+.2e}"
    return text


def write_solid_outputs(data: dict, out: Path) -> dict[str, Path]:
    """solid_convergence.json (rows, fits, settings), .csv (one row per setting: values and errors
    against the limit) and .png (|error| vs DOFs per quantity and sequence), atomically."""
    from gyroval.validation.studies.solid_convergence import QUANTITIES

    paths = {"json": out / "solid_convergence.json", "csv": out / "solid_convergence.csv",
             "png": out / "solid_convergence.png"}
    atomic_write_json(paths["json"], data, indent=1)
    buf = io.StringIO()
    cols = ["sequence", "label", "mesh_size_m", "order", "solid_modes", "grading_levels", "ndof", "mesh_elements", "h"]
    cols += [c for q in QUANTITIES for c in (q, f"{q}_rel_error")]
    w = csv.DictWriter(buf, fieldnames=cols + ["cpu_s", "wall_s"], lineterminator="\n")
    w.writeheader()
    for seq, res in data["sequences"].items():
        for i, r in enumerate(res["rows"]):
            row = {"sequence": seq, "label": r["label"], **{k: r["settings"][k] for k in cols[2:6]},
                   "ndof": r["ndof"], "mesh_elements": r["mesh_elements"], "h": r["h"], "cpu_s": r["cpu_s"],
                   "wall_s": r["wall_s"]}
            for q in QUANTITIES:
                fit = res["fits"].get(q, {})
                row[q] = r["values"].get(q)
                row[f"{q}_rel_error"] = fit["errors"][i] if fit.get("errors") else None   # modes: vs the largest count
            w.writerow({k: ("" if v is None else v) for k, v in row.items()})
    atomic_write_text(paths["csv"], buf.getvalue())
    _plot(data, paths["png"])
    return paths


def _plot(data: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seqs = list(data["sequences"])
    fig, axes = plt.subplots(1, len(seqs), figsize=(5 * len(seqs), 4), squeeze=False)
    for ax, seq in zip(axes[0], seqs):
        res = data["sequences"][seq]
        xs = [r["ndof"] if seq != "modes" else r["settings"]["solid_modes"] for r in res["rows"]]
        for q, fit in res["fits"].items():
            errs = fit.get("errors_vs_p_limit") or fit.get("errors")   # h: against the p limit when there is one
            if not errs:
                continue
            e = [None if x is None else abs(x) for x in errs]
            pts = [(x, y) for x, y in zip(xs, e) if y is not None and y > 0 and math.isfinite(y)]
            if pts:
                ax.loglog(*zip(*pts), "o-", label=q)
        ax.set_xlabel("DOFs" if seq != "modes" else "clamped modes")
        ax.set_ylabel({"p": "|relative error| vs the limit", "h": "|relative error| vs the p sequence's limit",
                       "modes": "|relative difference| vs the most modes"}[seq])
        ax.set_title(f"solid, {seq} sequence")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)
