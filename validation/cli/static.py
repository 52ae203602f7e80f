"""`gyroval static`: the static equilibrium under V_DC and the static pull-in voltage of one model."""

from __future__ import annotations

import argparse

from gyroval.validation.cli.common import add_model_command_options, emit, mesh_note, model_from_args

NAME = 'static'
HELP = 'static equilibrium under V_DC and the static pull-in voltage'


def add_arguments(p: argparse.ArgumentParser) -> None:
    add_model_command_options(p)


def run(args: argparse.Namespace) -> None:
    params, model = model_from_args(args)
    st = model.statics(params.operating)
    data = st.details | model.settings
    state = (f"sense CoM deflection {st.sense_deflection_m:.6e} m, drive CoM deflection "
             f"{st.drive_deflection_m:.6e} m at V_DC = {params.v_dc_v:g} V"
             + ("" if params.equal_biases else f" (drive electrode {params.v_dc_drive_v:g} V)")
             if st.has_equilibrium else st.message)
    head = (st.pullin_message or f"static pull-in voltage {st.pullin_voltage_v:.6f} V") + mesh_note(data)
    emit(args, data, f"{head}\n{state}")
