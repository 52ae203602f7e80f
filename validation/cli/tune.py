"""`gyroval tune`: mode matching by electrostatic tuning (rom.tune), tune.json/csv/png, optionally
the FEM's matching bias at Omega = 0 (validation.checks.tune)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from gyroval.rom.params import DeviceParams
from gyroval.validation.cli import inputs as checks
from gyroval.validation.cli.common import (
    add_device_options, add_fem_check_options, add_json_option, check_int_options, device_params, emit)
from gyroval.validation.jsonutil import jsonable
from gyroval.validation.files import atomic_write_text, save_figure

NAME = 'tune'
HELP = ("mode matching by electrostatic tuning: both first frequencies against one electrode's bias, "
        "the matching bias; tune.json/csv/png")

KEYS = ("vdc_sense_v", "vdc_drive_v", "sense_hz", "drive_hz", "split_hz")


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_device_options(p)
    add_json_option(p)
    p.add_argument("--sweep", choices=("sense", "drive"), default="drive",
                   help="electrode whose bias is swept (default drive); the other stays at V_DC")
    p.add_argument("--vdc-from", type=float, metavar="A", help="sweep start, V (default 0.9 V_DC)")
    p.add_argument("--vdc-to", type=float, metavar="B", help="sweep end, V (default 1.1 V_DC)")
    p.add_argument("--points", type=int, default=41, metavar="N", help="biases in the sweep (default 41)")
    add_fem_check_options(p, 8, "FEM beam elements", action="store_true",
                          help="the FEM's matching bias at Omega = 0 (eigen); spinning also its split (ring-down)")


def run(args: argparse.Namespace) -> None:
    emit(args, *_run(args, device_params(args)))


def _run(args: argparse.Namespace, params: DeviceParams) -> tuple[dict, str]:
    from gyroval.rom.model import GyroscopeROM
    from gyroval.rom.tune import tune
    from gyroval.validation.checks.tune import fem_matching_check, fem_split_check

    out = checks.check_out_dir(args.out)
    check_int_options(args, "--elements")
    checks.need_equilibrium(params, "tune")
    res = tune(GyroscopeROM(params), args.sweep, args.vdc_from, args.vdc_to, args.points)
    checks.make_out_dir(out)
    data = {"device": params.to_dict(), **res.to_dict()}
    if args.fem_check:
        from gyroval.fem.settings import Quiet  # exudyn loads only for the FEM check
        data["fem_check"] = fem_matching_check(params, args.sweep, args.elements)
        if params.omega_rad_s != 0.0 and res.message == "":
            with Quiet():   # exudyn prints on stdout
                data["fem_split_check"] = fem_split_check(params, args.sweep, args.elements)
    atomic_write_text(out / "tune.csv", "\n".join([",".join(KEYS)] + [
        ",".join(repr(float(getattr(p, k))) for k in KEYS) for p in res.points]) + "\n")
    atomic_write_text(out / "tune.json", json.dumps(jsonable(data), indent=1))
    plot_tune(res, out / "tune.png")
    text = [f"{args.sweep} bias swept, the other at {res.held_vdc_v:g} V (Omega = {params.omega_rad_s:g} rad/s)",
            (f"modes matched at {args.sweep} bias {res.matching_vdc_v:.9g} V, smallest split {res.min_split_hz:.6g} Hz"
             if res.message == "" else res.message)]
    if args.fem_check:
        c = data["fem_check"]
        text.append(f"FEM ({c['elements']} elements, Omega = 0): {c['fem_matching_vdc_v']:.9g} V vs ROM "
                    f"{c['rom_matching_vdc_v']:.9g} V ({c['rel_diff']:+.2e})")
    if "fem_split_check" in data:
        c = data["fem_split_check"]
        text.append(f"FEM ring-down at the matching bias: split {c['fem_split_hz']:.6g} Hz vs ROM "
                    f"{c['rom_min_split_hz']:.6g} Hz ({c['split_rel_diff']:+.2e})")
    text.append(f"wrote {out / 'tune.json'}, {out / 'tune.csv'}, {out / 'tune.png'}")
    return data, "\n".join(text)


def plot_tune(res, path: Path) -> Path:
    """Both first frequencies and the split against the swept bias (a rom.tune.TuneResult)."""
    import matplotlib  # the figure backend loads only when a figure is drawn

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = np.array([getattr(p, f"vdc_{res.sweep}_v") for p in res.points])
    fig, (ax, axs) = plt.subplots(2, 1, figsize=(6.4, 6.0), sharex=True)
    ax.plot(v, [p.sense_hz / 1e3 for p in res.points], "-", label="sense")
    ax.plot(v, [p.drive_hz / 1e3 for p in res.points], "-", label="drive")
    axs.plot(v, [p.split_hz for p in res.points], "-", color="k")
    if np.isfinite(res.matching_vdc_v):
        for a in (ax, axs):
            a.axvline(res.matching_vdc_v, color="tab:red", ls=":", label=f"match {res.matching_vdc_v:.4f} V")
    ax.set_ylabel("first frequency, kHz")
    axs.set_ylabel("split drive - sense, Hz")
    axs.set_xlabel(f"{res.sweep} bias, V (the other at {res.held_vdc_v:g} V)")
    for a in (ax, axs):
        a.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
    plt.close(fig)
    return path
