"""`gyroval frc`: frequency-response curves by continuation of orbits (the protocol's
frequency_response), with stability and special points; frc.json, CSV tables and frc.png."""

from __future__ import annotations

import argparse
import io
import json

from gyroval.validation.cli import inputs as checks
from gyroval.validation.cli.common import (
    add_device_options, add_json_option, add_model_options, add_range_options, device_params, emit, frc_options,
    model_of)
from gyroval.validation.jsonutil import jsonable
from gyroval.validation.files import atomic_write_text

NAME = "frc"
HELP = "frequency-response curves with stability and special points (continuation)"

#: time steps per drive period of `gyroval frc --model fem` and `--model solid` (the FEM FRC's
#: documented setting: 4 elements, 300 steps: +-3 % in 107 s on 2 cores, docs/fem-model.md)
FEM_FRC_STEPS_PER_PERIOD = 300


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_device_options(p, vac=False)
    add_json_option(p)
    p.add_argument("--vac", dest="vac_list", type=float, action="append", metavar="V",
                   help="AC amplitude, V (repeat for several curves; default: the device's)")
    add_range_options(p)
    add_model_options(p)


def run(args: argparse.Namespace) -> None:
    from gyroval.validation.models import model_for

    from gyroval.validation.plots import plot_frc, plot_frc_models  # matplotlib loads only when a figure is drawn

    params = device_params(args)
    out = checks.check_out_dir(args.out)
    vacs = checks.check_vac_list(args.vac_list, params) or [params.v_ac_v]
    opts = frc_options(args, params)
    model = model_of(args, params, fem_steps_per_period=FEM_FRC_STEPS_PER_PERIOD)
    checks.make_out_dir(out)
    # a model other than the ROM is drawn over the ROM with the same modes (the reference curve)
    reference = None if model.name == "rom" else model_for("rom", params.device, n_modes=args.modes)
    curves, rom_curves = [], []
    for vac in vacs:
        op = params.operating.replace(v_ac_v=vac)
        curve = model.frequency_response(op, opts)
        if reference is not None:
            rom_curves.append(reference.frequency_response(op, opts).to_dict())
        elif curve.branch is not None:  # None: no orbit reachable (stop_reason)
            buf = io.StringIO()
            curve.branch.to_csv(buf)
            atomic_write_text(out / f"frc_vac{vac:g}_branch.csv", buf.getvalue())
        curves.append(curve.to_dict())
        rows = ["freq_hz,p_max,p_min,q_max,q_min,stable"] + [
            f"{p.freq_hz!r},{p.p_max!r},{p.p_min!r},{p.q_max!r},{p.q_min!r},{int(p.stable)}" for p in curve.points]
        atomic_write_text(out / f"frc_vac{vac:g}.csv", "\n".join(rows) + "\n")
    data = {"device": params.to_dict(), "curves": curves, "modes": args.modes, "model": args.model}
    if reference is not None:
        data.update(rom_curves=rom_curves, **({"settings": model.settings} if model.name == "solid"
                                               else {"elements": args.elements}))
    atomic_write_text(out / "frc.json", json.dumps(jsonable(data), indent=1))
    if reference is not None:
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
    emit(args, data, "\n".join(lines))
