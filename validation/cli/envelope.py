"""`gyroval envelope`: the trust map (validation.envelope) over a (V_DC, v_ac, Omega) grid for
several mode counts; envelope.json, envelope.csv, figures and envelope_metrics.json in --out."""

from __future__ import annotations

import argparse

from gyroval.rom.params import DeviceParams, default_params, load_params
from gyroval.validation.cli import inputs as checks
from gyroval.validation.cli.common import check_range, emit
from gyroval.validation.cli.inputs import CliError

NAME = "envelope"
HELP = ("the trust map: ROM against FEM over a (V_DC, v_ac, Omega) grid for several mode counts; "
        "colour maps of the worst relative error, tolerance contour, pull-in and bistability")


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("device")
    g.add_argument("--params", metavar="FILE", help="device TOML (default: the seed's Table 1 device)")
    g.add_argument("--q", type=float, metavar="Q", help="quality factor of each first mode")
    p.add_argument("--vdc", type=float, nargs="+", metavar="V",
                   help="DC biases, V (default: 6 from 0 to 90 %% of the static pull-in)")
    p.add_argument("--vac", type=float, nargs="+", metavar="V",
                   help="drive amplitudes, V (default: 6 logarithmic from 0.05 to 2)")
    p.add_argument("--omega", type=float, nargs="+", metavar="RAD_S", help="spin rates, rad/s (default: the device's)")
    p.add_argument("--modes", type=int, nargs="+", metavar="N", help="ROM modes per plane (default 1 3)")
    p.add_argument("--tolerance", type=float, metavar="T", help="relative error tolerance (default 1e-3)")
    p.add_argument("--elements", type=int, metavar="N", help="FEM beam elements (default 8)")
    p.add_argument("--resolution", metavar="DV,DA", default="1V,10%",
                   help="the tolerance contour's refinement target: V_DC step in V and v_ac step in %% "
                        "(default 1V,10%%)")
    p.add_argument("--budget", type=int, metavar="POINTS", help="new points the refinement may add "
                   "(each scored for every N; default 80, 0: the grid alone)")
    p.add_argument("--frc-max-span", type=float, metavar="X", help="widest FRC window, detuning from the linear "
                   "resonance (default 0.36; 0.03: the +-3 %% window only)")
    p.add_argument("--model", choices=("fem", "solid"), default="fem",
                   help="the reference model: the beam FEM (default) or the 3D solid (extra 'solid')")
    p.add_argument("--mesh-size", type=float, metavar="M", help="solid: Netgen maxh, m (default 5e-6)")
    p.add_argument("--order", type=int, metavar="P", help="solid: element order (default 2)")
    p.add_argument("--solid-modes", type=int, metavar="N", help="solid: clamped modes of the reduced basis (default 2)")
    p.add_argument("--workers", type=int, default=2, metavar="N", help="local worker processes (default 2)")
    p.add_argument("--scheduler", metavar="ADDR", help="Dask scheduler tcp://host:port (extra 'dask')")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory (its cache/ makes a rerun resume)")
    p.add_argument("--json", action="store_true", help="machine-readable output")


def _device(args: argparse.Namespace) -> DeviceParams:
    over = {"quality_factor": args.q}
    if args.params:
        return load_params(args.params, **over)
    return default_params().replace(**{k: v for k, v in over.items() if v is not None})


def run(args: argparse.Namespace) -> None:
    emit(args, *command(args))


def command(args: argparse.Namespace) -> tuple[dict, str]:
    """Run the envelope; (envelope.json, the text summary)."""
    from gyroval.validation.envelope.run import run_envelope
    from gyroval.validation.envelope.settings import default_settings
    from gyroval.validation.models import rom_pullin_voltage_v
    from gyroval.validation.ranges import WORKERS
    from gyroval.validation.tasks.executors import dask_executor

    params = _device(args)
    if params.quality_factor < checks.MIN_QUALITY_FACTOR:
        name = "--q" if args.q is not None else f"quality_factor in '{args.params}'"
        raise CliError(f"{name} = {params.quality_factor!r}: out of range, allowed [{checks.MIN_QUALITY_FACTOR:g}, inf) "
                       f"(underdamped first modes)")
    check_range(WORKERS, args.workers, "--workers")
    v_pi = rom_pullin_voltage_v(params)
    for v in args.vdc or []:
        checks.check_voltage(v, "--vdc", v_pi)
    checks.check_distinct_names(list(args.vdc or []), "--vdc")
    checks.check_distinct_names(list(args.omega or []), "--omega")
    checks.check_vac_list(args.vac, params)
    for om in args.omega or []:
        lim = checks.spin_limit_rad_s(params)
        if not abs(om) < lim:
            raise CliError(f"--omega = {om}: out of range, |Omega| must be below the spin limit {lim:.6g} rad/s")
    from gyroval.validation.envelope.settings import parse_resolution

    res_v, res_vac = parse_resolution(args.resolution)
    settings = default_settings(params, vdcs=args.vdc, vacs=args.vac, omegas=args.omega, modes=args.modes,
                                tolerance=args.tolerance, elements=args.elements, model=args.model,
                                resolution_v=res_v, resolution_vac=res_vac, refine_budget=args.budget,
                                frc_max_span=args.frc_max_span,
                                solid_mesh_size_m=args.mesh_size, solid_order=args.order, solid_modes=args.solid_modes)
    if settings.model == "solid":
        from gyroval.fem.solid import _ngsolve

        _ngsolve.ngsolve()   # a missing NGSolve: the one-line error naming the extra, before any file
    out = checks.check_out_dir(args.out)
    executor = None if args.scheduler is None else checks.scheduler_executor(args.scheduler, dask_executor)
    checks.make_out_dir(out)
    doc = run_envelope(params, settings, out, workers=args.workers, executor=executor, progress=not args.json)
    return doc, "\n".join(summary_lines(doc))


def summary_lines(doc: dict) -> list[str]:
    """The text of `gyroval envelope`: per N the points within tolerance, the outcomes, the worst error."""
    from gyroval.validation.envelope.settings import OUTCOMES

    lines = []
    for n in doc["settings"]["modes"]:
        pts = [p for p in doc["points"] if p["modes"] == n]
        counts = {o: sum(p["outcome"] == o for p in pts) for o in OUTCOMES}
        ok = sum(p["within_tolerance"] for p in pts)
        worst = [p["worst_rel_error"] for p in pts if p["worst_rel_error"] is not None]
        unscored = sum(p["outcome"] == "ok" and bool(p.get("missing")) for p in pts)
        sc = (doc.get("scoring") or {}).get(f"N{n}")
        lines.append(f"N = {n}: {ok} of {len(pts)} points within {doc['tolerance']:g}; "
                     + ", ".join(f"{v} {k}" for k, v in counts.items() if v)
                     + f"; {unscored} unscored (an error missing)"
                     + (f"; worst error {max(worst):.3g}, best {min(worst):.3g}" if worst else "")
                     + (f"; with the refined points {sc['scored']} of {sc['points']} scored, {sc['unscored']} unscored"
                        if sc else ""))
        for u in (sc or {}).get("unscored_points", []):
            lines.append(f"  unscored: V_DC {u['v_dc_v']:g} V, v_ac {u['v_ac_v']:g} V"
                         f"{' (refined)' if u['refined'] else ''}: {u['reason']}")
    rf = doc.get("refinement") or {}
    if rf:
        res = rf["resolution"]
        contour = rf["contour"]
        lines.append(f"refinement to {res['v_dc_v']:g} V, x{res['v_ac_ratio']:g} in v_ac: {rf['new_points']} of "
                     f"{rf['budget_points']} new points in {len(rf['rounds'])} rounds; contour cells resolved: "
                     + ", ".join(f"{k} {sum(c['resolved'] for c in v)} of {len(v)}" for k, v in contour.items())
                     + ("; budget exhausted" if rf["budget_exhausted"] else ""))
    lines.append(f"wall time {doc['cost_s']['total']:.1f} s; wrote " + ", ".join(doc["files"].values()))
    return lines
