"""`gyroval params`, `modes`, `static`, `simulate`, `orbit`: one analysis of one model,
called through the model protocol (gyroval.rom.interface)."""

from __future__ import annotations

import argparse

from gyroval.validation import cli_checks as checks
from gyroval.validation.cli_common import (
    bias_keys as _bias_keys, device_params as _device, emit as _emit, model_of as _model, progress_note as _progress_note,
    raise_if_failed as _raise_if_failed)


def cmd_params(args: argparse.Namespace) -> None:
    args.outputs.append(_device(args).to_toml())


def _mesh_note(d: dict, *more: str) -> str:
    """' (exudyn, N elements, ...)' for a result computed on a beam mesh (its details name the
    mesh), '' otherwise: the text says what the result holds, whichever model gave it."""
    return f" (exudyn, {', '.join((str(d['elements']) + ' elements', *more))})" if "elements" in d else ""


def _frequency_line(d: dict, axis: str) -> str:
    note = (f"   (uncoupled {d[f'{axis}_uncoupled_hz']:.6f} Hz, mechanical {d[f'{axis}_mechanical_hz']:.6f} Hz)"
            if f"{axis}_uncoupled_hz" in d else "")
    return f"{axis}  {d[f'{axis}_hz']:.6f} Hz{note}"


def cmd_modes(args: argparse.Namespace) -> None:
    params = _device(args)
    checks.need_equilibrium(params, "modes")
    model = _model(args, params)
    d = model.frequencies(params.operating).details | model.settings
    text = "\n".join(_frequency_line(d, ax) for ax in ("sense", "drive"))
    text += "  " + _mesh_note(d, d["method"]) if "elements" in d else ""
    if d.get("fit_message"):
        text += f"\n{d['fit_quality']}: {d['fit_message']}"
    _emit(args, d, text)


def cmd_static(args: argparse.Namespace) -> None:
    params = _device(args)
    model = _model(args, params)
    st = model.statics(params.operating)
    data = st.details | model.settings
    state = (f"sense CoM deflection {st.sense_deflection_m:.6e} m, drive CoM deflection "
             f"{st.drive_deflection_m:.6e} m at V_DC = {params.v_dc_v:g} V"
             + ("" if params.equal_biases else f" (drive electrode {params.v_dc_drive_v:g} V)")
             if st.has_equilibrium else st.message)
    head = (st.pullin_message or f"static pull-in voltage {st.pullin_voltage_v:.6f} V") + _mesh_note(data)
    _emit(args, data, f"{head}\n{state}")


def cmd_simulate(args: argparse.Namespace) -> None:
    params = _device(args)
    checks.check_frequency(args.freq_hz, "--freq-hz", params)
    model = _model(args, params)
    checks.check_count(args.max_periods, "--max-periods", model.fewest_periods, checks.MAX_PERIODS_LIMIT)
    mesh = "elements" in model.settings   # a beam mesh: an exudyn run (always long), its step counts
    where = f"exudyn transient ({model.settings['elements']} elements)" if mesh else "ROM transient (scipy solve_ivp)"
    long = mesh or args.max_periods * max(1.0, checks.mechanical_frequency_hz(params) / args.freq_hz) > 2000
    _progress_note(args, f"{where if mesh else 'ROM transient'} at {args.freq_hz:g} Hz, up to {args.max_periods} "
                         "periods", long)
    res = model.transient(params.operating, args.freq_hz, start=args.start, max_periods=args.max_periods)
    data = res.details | model.settings | _bias_keys(params)
    run = (_mesh_note(data, f"{data['steps']} steps in {data['wall_s']:.1f} s") if mesh
           else f" (v_ac = {params.v_ac_v:g} V)")
    head = f"{data['outcome']} after {res.periods} periods at {res.freq_hz:.6f} Hz{run}"
    _emit(args, data, f"{head}\np in [{res.p_min:.9g}, {res.p_max:.9g}], q in [{res.q_min:.9g}, {res.q_max:.9g}]"
                      + (f"\n{res.message}" if res.message else ""))
    _raise_if_failed(data, where)


def cmd_orbit(args: argparse.Namespace) -> None:
    """Periodic orbit at one frequency by Newton-Krylov shooting (the model's periodic_orbit)."""
    params = _device(args)
    checks.check_frequency(args.freq_hz, "--freq-hz", params)
    model = _model(args, params)
    res = model.periodic_orbit(params.operating, args.freq_hz, start=args.start)
    d = res.details | {"modes": args.modes} | _bias_keys(params)
    mu = ", ".join(f"{abs(m):.6f}" for m in res.multipliers[:4])
    _emit(args, d, f"{d['outcome']}: {d['model']} orbit at {res.freq_hz:.6f} Hz (v_ac = {d['v_ac_v']:g} V, start "
                   f"{d['start']}), residual {res.residual:.3g} after {res.periods_integrated} periods\n"
                   f"p in [{res.p_min:.9g}, {res.p_max:.9g}], q in [{res.q_min:.9g}, {res.q_max:.9g}]\n"
                   f"|multipliers| {mu}: {'stable' if res.stable else 'unstable' if res.stable is False else '?'}"
                   + (f"\n{res.message}" if res.message else ""))
