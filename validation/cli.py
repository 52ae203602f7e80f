"""`gyroval` command line: parses, calls, prints; no physics here.

Every command takes ``--params FILE`` and the overrides ``--vdc --vac --omega --q``.
Errors: one line on stderr, exit code 2, no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np

from gyroval.rom.params import DeviceParams, ParameterError, default_params, load_params
from gyroval.validation.jsonutil import jsonable

EXIT_USAGE = 2


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


# --- shared options ---------------------------------------------------------------------
def _add_device_options(p: argparse.ArgumentParser, vac: bool = True) -> None:
    g = p.add_argument_group("device")
    g.add_argument("--params", metavar="FILE", help="device TOML (default: the seed's Table 1 device)")
    g.add_argument("--vdc", type=float, metavar="V", help="DC bias on both electrodes, V")
    if vac:
        g.add_argument("--vac", type=float, metavar="V", help="AC amplitude on the drive electrode, V")
    g.add_argument("--omega", type=float, metavar="RAD_S", help="base spin rate Omega, rad/s")
    g.add_argument("--q", type=float, metavar="Q", help="quality factor of each first mode")


def _device(args: argparse.Namespace, vac: float | None = None) -> DeviceParams:
    overrides = {"v_dc_v": args.vdc, "v_ac_v": getattr(args, "vac", None) if vac is None else vac,
                 "omega_rad_s": args.omega, "quality_factor": args.q}
    if args.params:
        return load_params(args.params, **overrides)
    return default_params().replace(**{k: v for k, v in overrides.items() if v is not None})


def _emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    print(json.dumps(jsonable(data), indent=2) if getattr(args, "json", False) else text)


# --- commands ---------------------------------------------------------------------------
def cmd_params(args: argparse.Namespace) -> None:
    print(_device(args).to_toml(), end="")


#: FEM transient outcomes under the ROM's names (same JSON interface for both models)
_FEM_OUTCOME = {"steady": "steady", "pull-in": "pull-in", "max-periods": "not-converged",
                "solver-failure": "failed"}


def _check_elements(args: argparse.Namespace) -> int:
    n = args.elements
    if n < 1 or n > 256:
        raise CliError(f"--elements = {n}: must be in [1, 256]")
    return n


def cmd_modes(args: argparse.Namespace) -> None:
    from gyroval.rom.frequencies import linear_frequencies

    params = _device(args)
    if args.model == "fem":
        return _fem_modes(args, params)
    res = linear_frequencies(params)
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
        res = modes(params, n_elements=n)
        data = {"sense_hz": res.sense_hz, "drive_hz": res.drive_hz, "method": "eigen (Omega = 0)"}
    else:
        rd = ringdown(params, n_elements=n)
        rom = linear_frequencies(params)
        lo, hi = (float(f) for f in rd.natural_frequencies_hz)  # undamped, integrator error removed
        sense, drive = (lo, hi) if rom["sense_hz"] <= rom["drive_hz"] else (hi, lo)
        data = {"sense_hz": sense, "drive_hz": drive, "quality_factors": rd.quality_factors,
                "method": "ring-down fit (two damped modes, rotating frame)", "fit_rms": rd.fit_rms,
                "wall_s": rd.wall_s}
    data |= {"model": "fem", "elements": n, "omega_rad_s": params.omega_rad_s, "v_dc_v": params.v_dc_v}
    _emit(args, data, f"sense  {data['sense_hz']:.6f} Hz\ndrive  {data['drive_hz']:.6f} Hz"
                      f"   (exudyn, {n} elements, {data['method']})")


def _fem_static(args: argparse.Namespace, params: DeviceParams) -> None:
    from gyroval.fem import static_equilibrium, static_pullin

    n = _check_elements(args)
    st = static_equilibrium(params, n_elements=n)
    pi = static_pullin(params, n_elements=n)
    data = {"pullin_voltage_v": pi.pullin_voltage_v, "pullin_bracket_v": pi.bracket_v,
            "v_dc_v": params.v_dc_v, "has_equilibrium": st.has_equilibrium,
            "sense_deflection_m": st.sense_deflection_m if st.has_equilibrium else None,
            "drive_deflection_m": st.drive_deflection_m if st.has_equilibrium else None,
            "message": st.reason, "model": "fem", "elements": n}
    state = (f"sense CoM deflection {st.sense_deflection_m:.6e} m, drive CoM deflection "
             f"{st.drive_deflection_m:.6e} m at V_DC = {params.v_dc_v:g} V" if st.has_equilibrium else st.reason)
    _emit(args, data, f"static pull-in voltage {pi.pullin_voltage_v:.6f} V (exudyn, {n} elements)\n{state}")


def cmd_static(args: argparse.Namespace) -> None:
    from gyroval.rom.model import GyroscopeROM
    from gyroval.rom.statics import static_equilibrium

    params = _device(args)
    if args.model == "fem":
        return _fem_static(args, params)
    st = static_equilibrium(GyroscopeROM(params))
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
    }
    if st.has_equilibrium:
        state = (f"sense CoM deflection {st.sense.deflection_m:.6e} m, "
                 f"drive CoM deflection {st.drive.deflection_m:.6e} m at V_DC = {params.v_dc_v:g} V")
    else:
        state = data["message"]
    _emit(args, data, f"static pull-in voltage {st.pullin_voltage_v:.6f} V\n{state}")


def cmd_simulate(args: argparse.Namespace) -> None:
    from gyroval.rom.model import GyroscopeROM
    from gyroval.rom.simulate import SimulationOptions, simulate_steady

    params = _device(args)
    if args.freq_hz is None or not np.isfinite(args.freq_hz) or args.freq_hz <= 0:
        raise CliError(f"--freq-hz = {args.freq_hz}: must be a positive excitation frequency in Hz")
    rom = GyroscopeROM(params)
    if args.model == "fem":
        return _fem_simulate(args, params, rom)
    opts = SimulationOptions(max_periods=args.max_periods, start=args.start)
    res = simulate_steady(rom, args.freq_hz, options=opts)
    data = res.to_dict() | {"v_ac_v": params.v_ac_v, "model": "rom"}
    text = (f"{res.outcome} after {res.periods} periods at {res.freq_hz:.6f} Hz"
            f" (v_ac = {params.v_ac_v:g} V)\n"
            f"p in [{res.p_min:.9g}, {res.p_max:.9g}], q in [{res.q_min:.9g}, {res.q_max:.9g}]"
            + (f"\n{res.message}" if res.message else ""))
    _emit(args, data, text)


def _out_dir(path: str) -> Path:
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(f"--out {path}: cannot create directory ({exc.strerror})") from None
    return out


def _frc_options(args: argparse.Namespace):
    from gyroval.rom.frc import FrcOptions

    return FrcOptions(freq_min_hz=args.freq_min_hz, freq_max_hz=args.freq_max_hz,
                      discretisation=args.discretisation)


def cmd_frc(args: argparse.Namespace) -> None:
    from gyroval.rom.frc import frequency_response
    from gyroval.rom.model import GyroscopeROM
    from gyroval.validation.plots import plot_frc
    from gyroval.validation.tasks import atomic_write_text

    params = _device(args)
    out = _out_dir(args.out)
    vacs = args.vac_list or [params.v_ac_v]
    opts = _frc_options(args)
    rom = GyroscopeROM(params)
    curves = []
    for vac in vacs:
        curve = frequency_response(rom, vac, opts)
        curves.append(curve.to_dict())
        curve.branch.to_csv(out / f"frc_vac{vac:g}_branch.csv")
        rows = ["freq_hz,p_max,p_min,q_max,q_min,stable"] + [
            f"{p.freq_hz!r},{p.p_max!r},{p.p_min!r},{p.q_max!r},{p.q_min!r},{int(p.stable)}" for p in curve.points]
        atomic_write_text(out / f"frc_vac{vac:g}.csv", "\n".join(rows) + "\n")
    data = {"device": params.to_dict(), "curves": curves}
    atomic_write_text(out / "frc.json", json.dumps(jsonable(data), indent=1))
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


def cmd_folds(args: argparse.Namespace) -> None:
    from gyroval.rom.frc import fold_map
    from gyroval.rom.model import GyroscopeROM
    from gyroval.validation.plots import plot_fold_map
    from gyroval.validation.tasks import atomic_write_text

    params = _device(args)
    out = _out_dir(args.out)
    if not (np.isfinite(args.vac_max) and args.vac_max > 0):
        raise CliError(f"--vac-max = {args.vac_max}: must be a positive voltage")
    rom = GyroscopeROM(params)
    opts = _frc_options(args)
    from gyroval.rom.statics import static_equilibrium

    maps, texts = [], []
    fm_ac = fold_map(rom, "v_ac", start_v=min(1.0, args.vac_max), bounds_v=(0.0, args.vac_max), options=opts)
    v_pi = static_equilibrium(rom).pullin_voltage_v
    fm_dc = fold_map(rom, "v_dc", start_v=params.v_dc_v, bounds_v=(0.0, 0.99 * v_pi), options=opts,
                     fixed_vac_v=1.0)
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
    data = {"device": params.to_dict(), "maps": maps}
    atomic_write_text(out / "folds.json", json.dumps(jsonable(data), indent=1))
    text = "\n".join(texts) + f"\nwrote {out / 'folds.json'}, {out / 'folds_vac.png'}, {out / 'folds_vdc.png'}"
    _emit(args, data, text)


def _fem_simulate(args: argparse.Namespace, params: DeviceParams, rom) -> None:
    """FEM transient; ``--start linear`` maps the ROM's linear response onto the beam."""
    from gyroval.fem import RomState, simulate
    from gyroval.rom.simulate import linear_response_state

    n = _check_elements(args)
    initial = None
    if args.start == "linear":
        x = linear_response_state(rom, rom.par(args.freq_hz))
        initial = RomState(x[0], x[1], x[2] / rom.kappa_s, x[3] / rom.kappa_s)
    res = simulate(params, args.freq_hz, n_elements=n, initial=initial, max_periods=args.max_periods)
    data = {"outcome": _FEM_OUTCOME.get(res.outcome, res.outcome), "freq_hz": args.freq_hz,
            "periods": res.periods, "p_max": res.p_max, "p_min": res.p_min, "q_max": res.q_max,
            "q_min": res.q_min, "wall_s": res.wall_s, "steps": res.steps, "steps_per_s": res.steps_per_s,
            "steps_per_period": res.steps_per_period, "message": res.message, "v_ac_v": params.v_ac_v,
            "model": "fem", "elements": n}
    _emit(args, data, f"{data['outcome']} after {res.periods} periods at {args.freq_hz:.6f} Hz (exudyn, {n} "
                      f"elements, {res.steps} steps in {res.wall_s:.1f} s)\n"
                      f"p in [{res.p_min:.9g}, {res.p_max:.9g}], q in [{res.q_min:.9g}, {res.q_max:.9g}]"
                      + (f"\n{res.message}" if res.message else ""))


def cmd_orbit(args: argparse.Namespace) -> None:
    """Periodic orbit at one frequency by Newton-Krylov shooting (gyroval.fem.orbit)."""
    from gyroval.fem.orbit import periodic_orbit

    params = _device(args)
    if args.freq_hz is None or not np.isfinite(args.freq_hz) or args.freq_hz <= 0:
        raise CliError(f"--freq-hz = {args.freq_hz}: must be a positive excitation frequency in Hz")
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

    params = _device(args)
    out = _out_dir(args.out)
    for n in args.elements_list:
        if n < 1 or n > 256:
            raise CliError(f"--elements = {n}: must be in [1, 256]")
    forms = args.formulations or list(FORMULATIONS)
    rows = run_study(params, elements=tuple(args.elements_list), formulations=tuple(forms))
    paths = write_outputs(rows, out)
    rt = rates(rows)
    data = {"rates": rt, "rows": [r.__dict__ for r in rows], "files": {k: str(v) for k, v in paths.items()}}
    lines = [f"{'formulation':<10} {'elements':>8} {'sense rel err':>14} {'drive rel err':>14} {'static y':>12}"]
    lines += [f"{r.formulation:<10} {r.n_elements:>8} {r.sense_rel_error:>14.3e} {r.drive_rel_error:>14.3e} "
              f"{r.static_y_rel_error:>12.3e}" for r in rows]
    lines += [f"observed rate ({f}): frequency {rt[f]['sense_rel_error']:.2f}" for f in rt]
    lines.append(f"wrote {', '.join(str(p) for p in paths.values())}")
    _emit(args, data, "\n".join(lines))


def cmd_report(args: argparse.Namespace) -> None:
    from pathlib import Path

    from gyroval.validation.report import Report, ReportSettings
    from gyroval.validation.tasks import dask_executor

    params = _device(args)
    if args.workers < 1:
        raise CliError(f"--workers = {args.workers}: must be >= 1")
    kw = {"vacs": tuple(args.vac_list) if args.vac_list else None, "points": args.points,
          "elements": args.elements, "steps_per_period": args.steps_per_period, "max_periods": args.max_periods,
          "sweep": args.sweep or None, "sweep_vac": args.sweep_vac, "sweep_step_hz": args.sweep_step_hz,
          "sweep_refine_hz": args.sweep_refine_hz, "sweep_elements": args.sweep_elements,
          "sweep_max_periods": args.sweep_max_periods}
    settings = (ReportSettings.quick_settings(**kw) if args.quick
                else ReportSettings(**{k: v for k, v in kw.items() if v is not None}))
    out = _out_dir(args.out)
    executor = dask_executor(args.scheduler) if args.scheduler else None
    metrics = Report(params, settings, Path(out), workers=args.workers, executor=executor,
                     progress=not args.json).run()
    m = metrics["metrics"]
    lines = [f"wrote {out / 'report.html'}, {out / 'report.md'}, {out / 'metrics.json'}"]
    for key in sorted(k for k in m if k.startswith("frc.max_rel_err") or "jump" in k or "width_hz" in k):
        lines.append(f"{key}: {m[key]['value']}")
    lines.append(f"total wall time {m['cost.total_s']['value']:.1f} s")
    _emit(args, metrics, "\n".join(lines))


def cmd_regress(args: argparse.Namespace) -> None:
    from gyroval.validation.regress import compare_to_baseline, load_json

    if args.create:
        from pathlib import Path

        from gyroval.validation.regress import make_baseline
        from gyroval.validation.tasks import atomic_write_text
        if not args.metrics:
            raise CliError("--create needs --metrics FILE (a report's metrics.json)")
        base = make_baseline(load_json(args.metrics, "--metrics"))
        atomic_write_text(Path(args.baseline), json.dumps(base, indent=1) + "\n")
        n = sum("tolerance" in m for m in base["metrics"].values())
        _emit(args, {"baseline": args.baseline, "metrics_with_tolerance": n},
              f"wrote baseline {args.baseline} ({n} metrics with tolerances)")
        return
    baseline = load_json(args.baseline, "--baseline")
    if args.metrics:
        run = load_json(args.metrics, "--metrics")
    else:
        from gyroval.validation.regress import rom_metrics_against_baseline
        run = rom_metrics_against_baseline(baseline, _device(args) if args.params else None)
    result = compare_to_baseline(run, baseline)
    lines = [f"{len(result['checked'])} metrics checked, {len(result['worse'])} worse than the baseline"]
    lines += [f"WORSE {w['metric']}: {w['value']:.6g} vs baseline {w['baseline']:.6g} (allowed {w['allowed']:.6g})"
              for w in result["worse"]]
    lines += [f"missing {k}" for k in result["missing"]]
    _emit(args, result, "\n".join(lines))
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
    def add_model(p):
        p.add_argument("--model", choices=("rom", "fem"), default="rom", help="ROM (default) or exudyn FEM")
        p.add_argument("--elements", type=int, default=8, metavar="N", help="FEM beam elements (default 8)")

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
    p = add("folds", cmd_folds, "fold curves in (excitation frequency, v_ac): the bistable region")
    p.add_argument("--vac-max", type=float, default=2.0, metavar="V", help="largest v_ac, V (default 2)")
    add_range(p)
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
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return int(exc.code or 0)
    try:
        args.func(args)
    except (CliError, ParameterError, ValueError) as exc:
        print(f"gyroval {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except SystemExit as exc:  # a command's own exit status (regress: 1 when worse)
        return int(exc.code or 0)
    except BrokenPipeError:  # e.g. `gyroval params | head`
        sys.stderr.close()
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
