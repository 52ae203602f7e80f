"""`gyroval` command line: parses, calls, prints; no physics here.

Every command takes ``--params FILE`` and the overrides ``--vdc --vac --omega --q``.
Inputs (ranges, files, output directories) are checked before any computation
(validation.cli_checks); exit codes and the clean stdout are validation.console's:
0 result, 1 numerical failure or regression, 2 usage error (one line), 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Callable

import numpy as np

from gyroval.rom.errors import EXIT_USAGE, NumericalFailure
from gyroval.rom.params import DeviceParams, default_params, load_params
from gyroval.validation import cli_checks as checks
from gyroval.validation.cli_checks import CliError
from gyroval.validation.console import run as run_command
from gyroval.validation.jsonutil import jsonable


# --- shared options ---------------------------------------------------------------------
def _add_device_options(p: argparse.ArgumentParser, vac: bool = True) -> None:
    g = p.add_argument_group("device")
    g.add_argument("--params", metavar="FILE", help="device TOML (default: the seed's Table 1 device)")
    g.add_argument("--vdc", type=float, metavar="V", help="DC bias on both electrodes, V")
    if vac:
        g.add_argument("--vac", type=float, metavar="V", help="AC amplitude on the drive electrode, V")
    g.add_argument("--omega", type=float, metavar="RAD_S", help="base spin rate Omega, rad/s")
    g.add_argument("--q", type=float, metavar="Q", help="quality factor of each first mode")


def _device(args: argparse.Namespace, vac: float | None = None, check_vac: bool = True) -> DeviceParams:
    """The device of ``--params`` (or Table 1) with the overrides; V_DC, v_ac and Omega checked
    against their physical ranges (cli_checks.check_operating_point)."""
    overrides = {"v_dc_v": args.vdc, "v_ac_v": getattr(args, "vac", None) if vac is None else vac,
                 "omega_rad_s": args.omega, "quality_factor": args.q}
    if args.params:
        params = load_params(args.params, **overrides)
    else:
        params = default_params().replace(**{k: v for k, v in overrides.items() if v is not None})
    given = {"vdc": args.vdc is not None, "vac": overrides["v_ac_v"] is not None, "omega": args.omega is not None,
             "q": args.q is not None}
    checks.check_operating_point(params, given, args.params, vac=check_vac)
    return params


def _emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    """Queue the command's result for stdout (written once the command is done: console.run)."""
    args.outputs.append((json.dumps(jsonable(data), indent=2) if getattr(args, "json", False) else text) + "\n")


# --- commands ---------------------------------------------------------------------------
def cmd_params(args: argparse.Namespace) -> None:
    args.outputs.append(_device(args).to_toml())


#: FEM transient outcomes under the ROM's names (same JSON interface for both models)
_FEM_OUTCOME = {"steady": "steady", "pull-in": "pull-in", "max-periods": "not-converged",
                "solver-failure": "failed"}


def _check_elements(args: argparse.Namespace) -> int:
    n = args.elements
    if n < 1 or n > 256:
        raise CliError(f"--elements = {n}: must be in [1, 256]")
    return n


def _rom(args: argparse.Namespace, params: DeviceParams):
    """The ROM with ``--modes`` modes per bending plane."""
    from gyroval.rom.model import MAX_MODES, GyroscopeROM

    n = args.modes
    if not 1 <= n <= MAX_MODES:
        raise CliError(f"--modes = {n}: must be an integer in [1, {MAX_MODES}]")
    return GyroscopeROM(params, n_modes=n)


def cmd_modes(args: argparse.Namespace) -> None:
    from gyroval.rom.frequencies import linear_frequencies

    params = _device(args)
    checks.need_equilibrium(params, "modes")
    if args.model == "fem":
        return _fem_modes(args, params)
    res = linear_frequencies(params, _rom(args, params)) | {"modes": args.modes}
    text = (f"sense  {res['sense_hz']:.6f} Hz   (uncoupled {res['sense_uncoupled_hz']:.6f} Hz,"
            f" mechanical {res['sense_mechanical_hz']:.6f} Hz)\n"
            f"drive  {res['drive_hz']:.6f} Hz   (uncoupled {res['drive_uncoupled_hz']:.6f} Hz,"
            f" mechanical {res['drive_mechanical_hz']:.6f} Hz)")
    _emit(args, res, text)


def _fem_modes(args: argparse.Namespace, params: DeviceParams) -> None:
    """FEM frequencies: eigen solve at Omega = 0, ring-down fit of the two split modes otherwise."""
    from gyroval.fem import modes, ringdown
    from gyroval.rom.frequencies import linear_frequencies

    n = _check_elements(args)
    if params.omega_rad_s == 0.0:
        try:
            res = modes(params, n_elements=n)
        except ValueError as exc:  # gyroval.fem.modes: V_DC between the FEM's and the ROM's pull-in
            if not str(exc).startswith("no static equilibrium"):
                raise
            raise CliError(f"--vdc = {params.v_dc_v:g}: {exc}; FEM modes need V_DC below it") from None
        data = {"sense_hz": res.sense_hz, "drive_hz": res.drive_hz, "method": "eigen (Omega = 0)"}
    else:
        rd = ringdown(params, n_elements=n)
        rom = linear_frequencies(params)
        lo, hi = (float(f) for f in rd.natural_frequencies_hz)  # undamped, integrator error removed
        sense, drive = (lo, hi) if rom["sense_hz"] <= rom["drive_hz"] else (hi, lo)
        data = {"sense_hz": sense, "drive_hz": drive, "quality_factors": rd.quality_factors,
                "method": "ring-down fit (two damped modes, rotating frame)", "fit_rms": rd.fit_rms,
                "wall_s": rd.wall_s, "fit_quality": rd.fit_quality, "fit_message": rd.fit_message}
    data |= {"model": "fem", "elements": n, "omega_rad_s": params.omega_rad_s, "v_dc_v": params.v_dc_v}
    _emit(args, data, f"sense  {data['sense_hz']:.6f} Hz\ndrive  {data['drive_hz']:.6f} Hz"
                      f"   (exudyn, {n} elements, {data['method']})"
                      + (f"\n{data['fit_quality']}: {data['fit_message']}" if data.get("fit_message") else ""))


def _fem_static(args: argparse.Namespace, params: DeviceParams) -> None:
    from gyroval.fem import static_equilibrium, static_pullin

    n = _check_elements(args)
    st = static_equilibrium(params, n_elements=n)
    pi = static_pullin(params, n_elements=n)
    data = {"pullin_voltage_v": pi.pullin_voltage_v, "pullin_bracket_v": pi.bracket_v,
            "v_dc_v": params.v_dc_v, "has_equilibrium": st.has_equilibrium,
            "sense_deflection_m": st.sense_deflection_m if st.has_equilibrium else None,
            "drive_deflection_m": st.drive_deflection_m if st.has_equilibrium else None,
            "message": st.reason, "model": "fem", "elements": n, "has_pullin": pi.has_pullin,
            "pullin_message": pi.message}
    state = (f"sense CoM deflection {st.sense_deflection_m:.6e} m, drive CoM deflection "
             f"{st.drive_deflection_m:.6e} m at V_DC = {params.v_dc_v:g} V" if st.has_equilibrium else st.reason)
    head = f"static pull-in voltage {pi.pullin_voltage_v:.6f} V" if pi.has_pullin else pi.message
    _emit(args, data, f"{head} (exudyn, {n} elements)\n{state}")


def cmd_static(args: argparse.Namespace) -> None:
    from gyroval.rom.statics import static_equilibrium

    params = _device(args)
    if args.model == "fem":
        return _fem_static(args, params)
    st = static_equilibrium(_rom(args, params))
    data = {
        "pullin_voltage_v": st.pullin_voltage_v,
        "sense_pullin_voltage_v": st.sense.pullin_voltage_v,
        "drive_pullin_voltage_v": st.drive.pullin_voltage_v,
        "pullin_deflection_m": st.sense.pullin_deflection_m,
        "v_dc_v": params.v_dc_v,
        "has_equilibrium": st.has_equilibrium,
        "sense_deflection_m": st.sense.deflection_m,
        "drive_deflection_m": st.drive.deflection_m,
        "message": "; ".join(r for r in (st.sense.reason, st.drive.reason) if r),
        "modes": args.modes,
    }
    if st.has_equilibrium:
        state = (f"sense CoM deflection {st.sense.deflection_m:.6e} m, "
                 f"drive CoM deflection {st.drive.deflection_m:.6e} m at V_DC = {params.v_dc_v:g} V")
    else:
        state = data["message"]
    _emit(args, data, f"static pull-in voltage {st.pullin_voltage_v:.6f} V\n{state}")


def cmd_simulate(args: argparse.Namespace) -> None:
    from gyroval.rom.simulate import SimulationOptions, simulate_steady

    params = _device(args)
    checks.check_frequency(args.freq_hz, "--freq-hz", params)
    min_periods = 1 if args.model == "fem" else SimulationOptions.min_periods
    checks.check_count(args.max_periods, "--max-periods", min_periods, checks.MAX_PERIODS_LIMIT)
    rom = _rom(args, params)
    if args.model == "fem":
        return _fem_simulate(args, params, rom)
    opts = SimulationOptions(max_periods=args.max_periods, start=args.start)
    _progress_note(args, f"ROM transient at {args.freq_hz:g} Hz, up to {args.max_periods} periods",
                   args.max_periods * max(1.0, checks.mechanical_frequency_hz(params) / args.freq_hz) > 2000)
    res = simulate_steady(rom, args.freq_hz, options=opts)
    data = res.to_dict() | {"v_ac_v": params.v_ac_v, "model": "rom", "modes": args.modes}
    text = (f"{res.outcome} after {res.periods} periods at {res.freq_hz:.6f} Hz"
            f" (v_ac = {params.v_ac_v:g} V)\n"
            f"p in [{res.p_min:.9g}, {res.p_max:.9g}], q in [{res.q_min:.9g}, {res.q_max:.9g}]"
            + (f"\n{res.message}" if res.message else ""))
    _emit(args, data, text)
    _raise_if_failed(data, "ROM transient (scipy solve_ivp)")


def _progress_note(args: argparse.Namespace, text: str, long: bool = True) -> None:
    """One line on stderr before a run that may take more than a few seconds."""
    if long:
        print(f"gyroval {args.command}: {text} ...", file=sys.stderr, flush=True)


def _frc_options(args: argparse.Namespace, params: DeviceParams):
    from gyroval.rom.frc import FrcOptions

    checks.check_frc_range(args.freq_min_hz, args.freq_max_hz, params)
    return FrcOptions(freq_min_hz=args.freq_min_hz, freq_max_hz=args.freq_max_hz,
                      discretisation=args.discretisation)


def cmd_frc(args: argparse.Namespace) -> None:
    from gyroval.rom.frc import frequency_response
    from gyroval.validation.plots import plot_frc
    from gyroval.validation.tasks import atomic_write_text

    params = _device(args)
    out = checks.check_out_dir(args.out)
    vacs = checks.check_vac_list(args.vac_list, params) or [params.v_ac_v]
    opts = _frc_options(args, params)
    checks.make_out_dir(out)
    rom = _rom(args, params)
    if args.model == "fem" and not 1 <= args.elements <= 64:
        raise CliError(f"--elements = {args.elements}: must be an integer in [1, 64]")
    curves, rom_curves = [], []
    for vac in vacs:
        if args.model == "fem":   # FEM orbits continued by Newton-Picard; the ROM curve for the figure
            from gyroval.fem.frc import fem_frequency_response
            curve = fem_frequency_response(params, vac, n_elements=args.elements, freq_min_hz=opts.freq_min_hz,
                                           freq_max_hz=opts.freq_max_hz)
            rom_curves.append(frequency_response(rom, vac, opts).to_dict())
        else:
            curve = frequency_response(rom, vac, opts)
            if curve.branch is not None:  # None: no orbit reachable (stop_reason)
                curve.branch.to_csv(out / f"frc_vac{vac:g}_branch.csv")
        curves.append(curve.to_dict())
        rows = ["freq_hz,p_max,p_min,q_max,q_min,stable"] + [
            f"{p.freq_hz!r},{p.p_max!r},{p.p_min!r},{p.q_max!r},{p.q_min!r},{int(p.stable)}" for p in curve.points]
        atomic_write_text(out / f"frc_vac{vac:g}.csv", "\n".join(rows) + "\n")
    data = {"device": params.to_dict(), "curves": curves, "modes": args.modes, "model": args.model}
    if args.model == "fem":
        data.update(elements=args.elements, rom_curves=rom_curves)
    atomic_write_text(out / "frc.json", json.dumps(jsonable(data), indent=1))
    if args.model == "fem":
        from gyroval.validation.plots import plot_frc_models
        plot_frc_models(curves, rom_curves, out / "frc.png")
    else:
        plot_frc(curves, out / "frc.png")
    lines = []
    for c in curves:
        folds = [sp for sp in c["special_points"] if sp["type"] == "fold"]
        unstable = sum(not p["stable"] for p in c["points"])
        lines.append(f"v_ac = {c['vac_v']:g} V: {len(c['points'])} points, {unstable} unstable, "
                     f"{len(folds)} folds" + "".join(f"\n  fold at {sp['freq_hz']:.6f} Hz, q_max = {sp['q_max']:.6g}"
                                                    for sp in folds)
                     + f"\n  end: {c['stop_reason']}")
    lines.append(f"wrote {out / 'frc.json'}, {out / 'frc.png'} and CSV tables")
    _emit(args, data, "\n".join(lines))


#: default fixed drive amplitude of the (f, V_DC) fold map, V
FOLDS_VAC_V = 1.0


def _fold_map(fold_map, what: str, *a, **kw):
    """rom.frc.fold_map; its NoFoldError (naming its internal argument) is a usage error
    naming the CLI options."""
    from gyroval.rom.frc import NoFoldError

    try:
        return fold_map(*a, **kw)
    except NoFoldError as exc:
        raise CliError(f"{what} has no fold to start the fold curve from ({exc.reason}): raise it (the default "
                       f"device folds above v_ac ~ 0.91 V at V_DC = 10 V)") from None


def cmd_folds(args: argparse.Namespace) -> None:
    from gyroval.rom.frc import fold_map
    from gyroval.validation.plots import plot_fold_map
    from gyroval.validation.tasks import atomic_write_text

    params = _device(args)
    out = checks.check_out_dir(args.out)
    v_pi = checks.pullin_voltage_v(params)
    if not (np.isfinite(args.vac_max) and 0 < args.vac_max <= checks.VOLTAGE_LIMIT_PULLINS * v_pi):
        raise CliError(f"--vac-max = {args.vac_max}: out of range, allowed (0, "
                       f"{checks.VOLTAGE_LIMIT_PULLINS * v_pi:.6g}] V")
    # the (f, V_DC) map at the fixed drive amplitude --vac (default 1 V: the default device's
    # 0.1 V curve does not fold)
    fixed_vac = args.vac if args.vac is not None else FOLDS_VAC_V
    if fixed_vac <= 0:
        raise CliError(f"--vac = {fixed_vac!r}: out of range, the (f, V_DC) fold map needs v_ac > 0")
    if not 0 <= params.v_dc_v < 0.99 * v_pi:
        raise CliError(f"--vdc = {params.v_dc_v!r}: out of range, the fold maps start at V_DC in "
                       f"[0, {0.99 * v_pi:.6g}) V (below static pull-in)")
    rom = _rom(args, params)
    opts = _frc_options(args, params)
    checks.make_out_dir(out)
    start_ac = min(1.0, args.vac_max)
    maps, texts = [], []
    _progress_note(args, "fold continuation in (f, v_ac) and (f, V_DC)")
    fm_ac = _fold_map(fold_map, f"--vac-max = {args.vac_max!r}: the FRC at v_ac = {start_ac:g} V",
                      rom, "v_ac", start_v=start_ac, bounds_v=(0.0, args.vac_max), options=opts)
    fm_dc = _fold_map(fold_map, f"--vac = {fixed_vac!r}, --vdc = {params.v_dc_v!r}: the FRC at these voltages",
                      rom, "v_dc", start_v=params.v_dc_v, bounds_v=(0.0, 0.99 * v_pi), options=opts,
                      fixed_vac_v=fixed_vac)
    for fm, key, label, fname in ((fm_ac, "v_ac_v", "v_ac (V)", "folds_vac.png"),
                                  (fm_dc, "v_dc_v", "V_DC (V)", "folds_vdc.png")):
        maps.append(fm.to_dict())
        fixed = ", ".join(f"{k} = {v:g}" for k, v in fm.fixed.items())
        plot_fold_map([{"label": c["label"], "x": c["freq_hz"], "y": c[key],
                        "special_points": ([{"type": "cusp", "x": fm.cusp["freq_hz"], "y": fm.cusp[key]}]
                                           if fm.cusp else [])} for c in fm.curves],
                      out / fname, "excitation frequency (kHz)", label, f"fold curves at {fixed}: bistable between them")
        texts.append(f"({fm.second}, {fixed}) cusp (onset of bistability) at {fm.second} = {fm.cusp[key]:.6f} V, "
                     f"{fm.cusp['freq_hz']:.3f} Hz" if fm.cusp else f"({fm.second}) no cusp found in range")
    data = {"device": params.to_dict(), "maps": maps, "modes": args.modes}
    atomic_write_text(out / "folds.json", json.dumps(jsonable(data), indent=1))
    text = "\n".join(texts) + f"\nwrote {out / 'folds.json'}, {out / 'folds_vac.png'}, {out / 'folds_vdc.png'}"
    _emit(args, data, text)


def _fem_simulate(args: argparse.Namespace, params: DeviceParams, rom) -> None:
    """FEM transient; ``--start linear`` maps the ROM's linear response onto the beam."""
    from gyroval.fem import RomState, simulate
    from gyroval.rom.simulate import start_state

    n = _check_elements(args)
    _progress_note(args, f"exudyn transient ({n} elements) at {args.freq_hz:g} Hz, up to {args.max_periods} periods")
    initial = None
    start = None
    if args.start == "linear":
        start = start_state(rom, rom.par(args.freq_hz), "linear")  # rest if the orbit nears the gap
        x, nd = start.x, rom.n_dof  # x = (p, q, higher modes..., p', q', ...)
        initial = RomState(x[0], x[1], x[nd] / rom.kappa_s, x[nd + 1] / rom.kappa_s)
    res = simulate(params, args.freq_hz, n_elements=n, initial=initial, max_periods=args.max_periods)
    replaced = start.replaced if start is not None else ""
    message = "; ".join(m for m in ((start.message if start is not None else ""), res.message) if m)
    data = {"outcome": _FEM_OUTCOME.get(res.outcome, res.outcome), "freq_hz": args.freq_hz,
            "periods": res.periods, "p_max": res.p_max, "p_min": res.p_min, "q_max": res.q_max,
            "q_min": res.q_min, "wall_s": res.wall_s, "steps": res.steps, "steps_per_s": res.steps_per_s,
            "steps_per_period": res.steps_per_period, "message": message, "v_ac_v": params.v_ac_v,
            "model": "fem", "elements": n, "start_replaced": replaced}
    _emit(args, data, f"{data['outcome']} after {res.periods} periods at {args.freq_hz:.6f} Hz (exudyn, {n} "
                      f"elements, {res.steps} steps in {res.wall_s:.1f} s)\n"
                      f"p in [{res.p_min:.9g}, {res.p_max:.9g}], q in [{res.q_min:.9g}, {res.q_max:.9g}]"
                      + (f"\n{message}" if message else ""))
    _raise_if_failed(data, f"exudyn transient ({n} elements)")


def _raise_if_failed(data: dict[str, Any], where: str) -> None:
    """An integrator failure is a numerical failure (exit 1), not an outcome; the result stays
    on stdout (its ``outcome`` is "failed")."""
    if data["outcome"] == "failed":
        raise NumericalFailure(f"{where} at {data['freq_hz']:g} Hz failed after {data['periods']} periods: "
                               f"{data['message'] or 'no message'}")


def cmd_orbit(args: argparse.Namespace) -> None:
    """Periodic orbit at one frequency by Newton-Krylov shooting (gyroval.fem.orbit)."""
    from gyroval.fem.orbit import periodic_orbit

    params = _device(args)
    checks.check_frequency(args.freq_hz, "--freq-hz", params)
    n = _check_elements(args) if args.model == "fem" else 0
    res = periodic_orbit(params, args.freq_hz, model=args.model, n_elements=max(n, 1), start=args.start)
    mults = [[float(m.real), float(m.imag)] for m in res.multipliers]
    data = {"outcome": res.outcome, "freq_hz": res.freq_hz, "v_ac_v": res.v_ac_v, "model": res.model,
            "start": res.start, "p_max": res.p_max, "p_min": res.p_min, "q_max": res.q_max, "q_min": res.q_min,
            "stable": res.stable, "multipliers": mults, "residual": res.residual,
            "periods_integrated": res.periods_integrated, "newton_steps": res.newton_steps, "wall_s": res.wall_s,
            "message": res.message, **({"elements": n} if args.model == "fem" else {})}
    mu = ", ".join(f"{abs(m):.6f}" for m in res.multipliers[:4])
    _emit(args, data, f"{res.outcome}: {res.model} orbit at {res.freq_hz:.6f} Hz (v_ac = {res.v_ac_v:g} V, start "
                      f"{res.start}), residual {res.residual:.3g} after {res.periods_integrated} periods\n"
                      f"p in [{res.p_min:.9g}, {res.p_max:.9g}], q in [{res.q_min:.9g}, {res.q_max:.9g}]\n"
                      f"|multipliers| {mu}: {'stable' if res.stable else 'unstable' if res.stable is False else '?'}"
                      + (f"\n{res.message}" if res.message else ""))


def cmd_converge(args: argparse.Namespace) -> None:
    from gyroval.fem.convergence import FORMULATIONS, rates, run_study, write_outputs

    unused = [opt for opt, v in (("--vdc", args.vdc), ("--vac", args.vac), ("--omega", args.omega),
                                 ("--q", args.q)) if v is not None and not (args.nonlinear and opt == "--vac")]
    if unused:
        raise CliError(f"{unused[0]} = {getattr(args, unused[0][2:])!r}: not used by converge (the study "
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
    import json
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
    from gyroval.rom.model import MAX_MODES
    from gyroval.validation.mode_study import ModeStudySettings, run_study, table, write_outputs

    params = _device(args)
    out = checks.check_out_dir(args.out)
    for n in args.modes_list:
        if not 1 <= n <= MAX_MODES:
            raise CliError(f"--modes = {n}: must be an integer in [1, {MAX_MODES}]")
    if len(set(args.modes_list)) != len(args.modes_list):
        raise CliError(f"--modes = {' '.join(map(str, args.modes_list))}: each mode count at most once")
    settings = ModeStudySettings(modes=tuple(args.modes_list), elements=_check_elements(args))
    checks.make_out_dir(out)
    rows = run_study(params, settings, fem=not args.no_fem)
    paths = write_outputs(rows, out)
    data = {"rows": rows, "files": {k: str(v) for k, v in paths.items()}, "modes": list(args.modes_list)}
    _emit(args, data, table(rows) + f"\nwrote {', '.join(str(p) for p in paths.values())}")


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
          "sweep_max_periods": args.sweep_max_periods, "fold_continuation": args.fold_continuation or None}
    settings = (ReportSettings.quick_settings(**kw) if args.quick
                else ReportSettings(**{k: v for k, v in kw.items() if v is not None}))
    out = checks.check_out_dir(args.out)
    executor = checks.scheduler_executor(args.scheduler, dask_executor) if args.scheduler else None
    source = checks.device_source(args.params)
    metrics = Report(params, settings, Path(out), workers=args.workers, executor=executor,
                     progress=not args.json, device_source=source).run()
    m = metrics["metrics"]
    lines = [f"wrote {out / 'report.html'}, {out / 'report.md'}, {out / 'metrics.json'}"]
    for key in sorted(k for k in m if k.startswith("frc.max_rel_err") or "jump" in k or "width_hz" in k):
        lines.append(f"{key}: {m[key]['value']}")
    lines.append(f"total wall time {m['cost.total_s']['value']:.1f} s")
    _emit(args, metrics, "\n".join(lines))


def cmd_regress(args: argparse.Namespace) -> None:
    from gyroval.validation.regress import compare_to_baseline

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


# --- parser -----------------------------------------------------------------------------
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
        _add_device_options(p, vac)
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
    p.add_argument("--steps-per-period", type=int, metavar="N", help="FEM time steps per forcing period (600)")
    p.add_argument("--max-periods", type=int, metavar="N", help="FEM transient length limit (600)")
    p.add_argument("--fold-continuation", action="store_true", help="also the FEM folds by Newton-Picard "
                   "continuation at the folding v_ac (~1600 periods per fold: ~75 s CPU each at 8 elements)")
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
