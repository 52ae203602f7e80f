"""`gyroval simulate`: a transient to steady state at one excitation frequency (the protocol's transient)."""

from __future__ import annotations

import argparse

from gyroval.validation.cli import inputs as checks
from gyroval.validation.cli.common import (
    add_model_command_options, bias_keys, emit, mesh_note, model_from_args, progress_note, raise_if_failed)

NAME = 'simulate'
HELP = 'transient to steady state at one excitation frequency'


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_model_command_options(p, freq_hz=True)
    p.add_argument("--max-periods", type=int, default=5000, metavar="N", help="give up after N periods")
    p.add_argument("--start", choices=("linear", "rest"), default="linear",
                   help="initial state: linear steady response (default) or rest")


def run(args: argparse.Namespace) -> None:
    params, model = model_from_args(args)
    checks.check_count(args.max_periods, "--max-periods", model.fewest_periods, checks.MAX_PERIODS_LIMIT)
    mesh = "elements" in model.settings or model.name == "solid"   # an exudyn run (always long), its step counts
    where = ("ROM transient (scipy solve_ivp)" if not mesh else "exudyn transient"
             + (f" ({model.settings['elements']} elements)" if "elements" in model.settings else " (solid)"))
    long = mesh or args.max_periods * max(1.0, checks.mechanical_frequency_hz(params) / args.freq_hz) > 2000
    progress_note(args, f"{where if mesh else 'ROM transient'} at {args.freq_hz:g} Hz, up to {args.max_periods} "
                         "periods", long)
    res = model.transient(params.operating, args.freq_hz, start=args.start, max_periods=args.max_periods)
    data = res.details | model.settings | bias_keys(params)
    run = (mesh_note(data, f"{data['steps']} steps in {data['wall_s']:.1f} s") if mesh
           else f" (v_ac = {params.v_ac_v:g} V)")
    head = f"{data['outcome']} after {res.periods} periods at {res.freq_hz:.6f} Hz{run}"
    emit(args, data, f"{head}\np in [{res.p_min:.9g}, {res.p_max:.9g}], q in [{res.q_min:.9g}, {res.q_max:.9g}]"
                      + (f"\n{res.message}" if res.message else ""))
    raise_if_failed(data, where)
