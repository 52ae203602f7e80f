"""`gyroval orbit`: the periodic orbit at one excitation frequency and its multipliers (the protocol's periodic_orbit)."""

from __future__ import annotations

import argparse

from gyroval.rom.errors import NumericalFailure
from gyroval.validation.cli.common import add_model_command_options, bias_keys, emit, model_from_args

NAME = 'orbit'
HELP = 'periodic orbit at one excitation frequency (Newton-Krylov) and its multipliers'


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_model_command_options(p, freq_hz=True)
    p.add_argument("--start", choices=("rom-upper", "rom-lower", "rom-unstable", "rest"), default="rom-upper",
                   help="start: a ROM orbit at F (default: the upper, resonant branch) or rest")


def run(args: argparse.Namespace) -> None:
    """Periodic orbit at one frequency by Newton-Krylov shooting (the model's periodic_orbit)."""
    params, model = model_from_args(args)
    res = model.periodic_orbit(params.operating, args.freq_hz, start=args.start)
    d = res.details | {"modes": args.modes} | bias_keys(params)
    mu = ", ".join(f"{abs(m):.6f}" for m in res.multipliers[:4])
    emit(args, d, f"{d['outcome']}: {d['model']} orbit at {res.freq_hz:.6f} Hz (v_ac = {d['v_ac_v']:g} V, start "
                   f"{d['start']}), residual {res.residual:.3g} after {res.periods_integrated} periods\n"
                   f"p in [{res.p_min:.9g}, {res.p_max:.9g}], q in [{res.q_min:.9g}, {res.q_max:.9g}]\n"
                   f"|multipliers| {mu}: {'stable' if res.stable else 'unstable' if res.stable is False else '?'}"
                   + (f"\n{res.message}" if res.message else ""))
    if d["outcome"] == "failed":   # a solver failure: exit 1, one line; the result stays on stdout
        raise NumericalFailure(f"{d['model']} orbit at {res.freq_hz:g} Hz (start {d['start']}) failed: "
                               f"{' '.join(str(res.message or 'no message').split())}")
