"""`gyroval modes`: the first linear natural frequencies of one model (the protocol's frequencies)."""

from __future__ import annotations

import argparse

from gyroval.validation.cli.common import add_model_command_options, emit, mesh_note, model_from_args

NAME = 'modes'
HELP = 'first linear natural frequencies (gyroscopic, about the static state)'


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_model_command_options(p)


def _frequency_line(d: dict, axis: str) -> str:
    note = (f"   (uncoupled {d[f'{axis}_uncoupled_hz']:.6f} Hz, mechanical {d[f'{axis}_mechanical_hz']:.6f} Hz)"
            if f"{axis}_uncoupled_hz" in d else "")
    return f"{axis}  {d[f'{axis}_hz']:.6f} Hz{note}"


def run(args: argparse.Namespace) -> None:
    params, model = model_from_args(args, equilibrium_for="modes")
    d = model.frequencies(params.operating).details | model.settings
    text = "\n".join(_frequency_line(d, ax) for ax in ("sense", "drive"))
    text += "  " + mesh_note(d, d["method"]) if "elements" in d or "mesh_size_m" in d else ""
    if d.get("fit_message"):
        text += f"\n{d['fit_quality']}: {d['fit_message']}"
    emit(args, d, text)
