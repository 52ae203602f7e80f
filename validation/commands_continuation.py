"""`gyroval frc` and `gyroval folds`: continuation of orbits and of folds."""

from __future__ import annotations

import argparse
import json

import numpy as np

from gyroval.rom.params import DeviceParams
from gyroval.validation import cli_checks as checks
from gyroval.validation.cli_checks import CliError
from gyroval.validation.jsonutil import jsonable
from gyroval.validation.cli_common import (
    device_params as _device, emit as _emit, model_of as _model, rom_of as _rom,
    progress_note as _progress_note)


def _frc_options(args: argparse.Namespace, params: DeviceParams):
    from gyroval.rom.frc import FrcOptions

    checks.check_frc_range(args.freq_min_hz, args.freq_max_hz, params)
    return FrcOptions(freq_min_hz=args.freq_min_hz, freq_max_hz=args.freq_max_hz,
                      discretisation=args.discretisation)


#: time steps per drive period of `gyroval frc --model fem` (the FEM FRC's documented setting:
#: 4 elements, 300 steps: +-3 % in 107 s on 2 cores, docs/fem-model.md)
FEM_FRC_STEPS_PER_PERIOD = 300


def cmd_frc(args: argparse.Namespace) -> None:
    from gyroval.validation.models import model_for
    from gyroval.validation.plots import plot_frc
    from gyroval.validation.tasks import atomic_write_text

    params = _device(args)
    out = checks.check_out_dir(args.out)
    vacs = checks.check_vac_list(args.vac_list, params) or [params.v_ac_v]
    opts = _frc_options(args, params)
    checks.make_out_dir(out)
    if args.model == "fem" and not 1 <= args.elements <= 64:
        raise CliError(f"--elements = {args.elements}: must be an integer in [1, 64]")
    model = _model(args, params, fem_steps_per_period=FEM_FRC_STEPS_PER_PERIOD)
    # a model other than the ROM is drawn over the ROM with the same modes (the reference curve)
    reference = None if model.name == "rom" else model_for("rom", params.device, n_modes=args.modes)
    curves, rom_curves = [], []
    for vac in vacs:
        op = params.operating.replace(v_ac_v=vac)
        curve = model.frequency_response(op, opts)
        if reference is not None:
            rom_curves.append(reference.frequency_response(op, opts).to_dict())
        elif curve.branch is not None:  # None: no orbit reachable (stop_reason)
            curve.branch.to_csv(out / f"frc_vac{vac:g}_branch.csv")
        curves.append(curve.to_dict())
        rows = ["freq_hz,p_max,p_min,q_max,q_min,stable"] + [
            f"{p.freq_hz!r},{p.p_max!r},{p.p_min!r},{p.q_max!r},{p.q_min!r},{int(p.stable)}" for p in curve.points]
        atomic_write_text(out / f"frc_vac{vac:g}.csv", "\n".join(rows) + "\n")
    data = {"device": params.to_dict(), "curves": curves, "modes": args.modes, "model": args.model}
    if reference is not None:
        data.update(elements=args.elements, rom_curves=rom_curves)
    atomic_write_text(out / "frc.json", json.dumps(jsonable(data), indent=1))
    if reference is not None:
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
                      rom.at_operating_point(v_ac_v=fixed_vac), "v_dc", start_v=params.v_dc_v,
                      bounds_v=(0.0, 0.99 * v_pi), options=opts)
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
