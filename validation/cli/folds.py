"""`gyroval folds`: fold curves in (excitation frequency, v_ac) and (excitation frequency, V_DC)
by continuation of the ROM's folds: the bistable region, its cusp; folds.json and two figures."""

from __future__ import annotations

import argparse
import json

import numpy as np

from gyroval.validation.cli import inputs as checks
from gyroval.validation.cli.common import (
    add_device_options, add_json_option, add_modes_option, add_range_options, device_params, emit, frc_options,
    progress_note, rom_of)
from gyroval.validation.cli.inputs import CliError
from gyroval.validation.jsonutil import jsonable
from gyroval.validation.files import atomic_write_text

NAME = "folds"
HELP = "fold curves in (excitation frequency, v_ac): the bistable region"

#: default fixed drive amplitude of the (f, V_DC) fold map, V
FOLDS_VAC_V = 1.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_device_options(p)
    add_json_option(p)
    p.add_argument("--vac-max", type=float, default=2.0, metavar="V", help="largest v_ac, V (default 2)")
    add_range_options(p)
    add_modes_option(p)


def _fold_map(fold_map, what: str, *a, **kw):
    """rom.frc.fold_map; its NoFoldError (naming its internal argument) is a usage error
    naming the CLI options."""
    from gyroval.rom.frc import NoFoldError, fold_map

    try:
        return fold_map(*a, **kw)
    except NoFoldError as exc:
        raise CliError(f"{what} has no fold to start the fold curve from ({exc.reason}): raise it (the default "
                       f"device folds above v_ac ~ 0.91 V at V_DC = 10 V)") from None


def run(args: argparse.Namespace) -> None:
    from gyroval.rom.frc import fold_map
    from gyroval.validation.models import rom_pullin_voltage_v

    from gyroval.validation.plots import plot_fold_map  # matplotlib loads only when a figure is drawn

    params = device_params(args)
    out = checks.check_out_dir(args.out)
    v_pi = rom_pullin_voltage_v(params)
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
    rom = rom_of(args, params)
    opts = frc_options(args, params)
    checks.make_out_dir(out)
    start_ac = min(1.0, args.vac_max)
    maps, texts = [], []
    progress_note(args, "fold continuation in (f, v_ac) and (f, V_DC)")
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
    emit(args, data, text)
