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


def cmd_modes(args: argparse.Namespace) -> None:
    params = _device(args)
    checks.need_equilibrium(params, "modes")
    model = _model(args, params)
    res = model.frequencies(params.operating)
    if model.name == "fem":
        d = res.details
        text = (f"sense  {d['sense_hz']:.6f} Hz\ndrive  {d['drive_hz']:.6f} Hz"
                f"   (exudyn, {d['elements']} elements, {d['method']})"
                + (f"\n{d['fit_quality']}: {d['fit_message']}" if d.get("fit_message") else ""))
        return _emit(args, d, text)
    d = res.details | {"modes": args.modes}
    text = (f"sense  {d['sense_hz']:.6f} Hz   (uncoupled {d['sense_uncoupled_hz']:.6f} Hz,"
            f" mechanical {d['sense_mechanical_hz']:.6f} Hz)\n"
            f"drive  {d['drive_hz']:.6f} Hz   (uncoupled {d['drive_uncoupled_hz']:.6f} Hz,"
            f" mechanical {d['drive_mechanical_hz']:.6f} Hz)")
    _emit(args, d, text)


def cmd_static(args: argparse.Namespace) -> None:
    params = _device(args)
    model = _model(args, params)
    st = model.statics(params.operating)
    fem = model.name == "fem"
    data = st.details if fem else st.details | {"modes": args.modes}
    state = (f"sense CoM deflection {st.sense_deflection_m:.6e} m, drive CoM deflection "
             f"{st.drive_deflection_m:.6e} m at V_DC = {params.v_dc_v:g} V"
             + ("" if params.equal_biases else f" (drive electrode {params.v_dc_drive_v:g} V)")
             if st.has_equilibrium else st.message)
    if fem:
        head = (f"static pull-in voltage {st.pullin_voltage_v:.6f} V" if data["has_pullin"]
                else data["pullin_message"]) + f" (exudyn, {data['elements']} elements)"
    else:
        head = f"static pull-in voltage {st.pullin_voltage_v:.6f} V"
    _emit(args, data, f"{head}\n{state}")


def cmd_simulate(args: argparse.Namespace) -> None:
    from gyroval.rom.simulate import SimulationOptions

    params = _device(args)
    checks.check_frequency(args.freq_hz, "--freq-hz", params)
    min_periods = 1 if args.model == "fem" else SimulationOptions.min_periods
    checks.check_count(args.max_periods, "--max-periods", min_periods, checks.MAX_PERIODS_LIMIT)
    model = _model(args, params)
    if model.name == "fem":
        where = f"exudyn transient ({model.elements} elements)"
        _progress_note(args, f"{where} at {args.freq_hz:g} Hz, up to {args.max_periods} periods")
    else:
        where = "ROM transient (scipy solve_ivp)"
        _progress_note(args, f"ROM transient at {args.freq_hz:g} Hz, up to {args.max_periods} periods",
                       args.max_periods * max(1.0, checks.mechanical_frequency_hz(params) / args.freq_hz) > 2000)
    res = model.transient(params.operating, args.freq_hz, start=args.start, max_periods=args.max_periods)
    data = (res.details if model.name == "fem" else res.details | {"modes": args.modes}) | _bias_keys(params)
    if model.name == "fem":
        head = (f"{data['outcome']} after {res.periods} periods at {args.freq_hz:.6f} Hz (exudyn, "
                f"{model.elements} elements, {data['steps']} steps in {data['wall_s']:.1f} s)")
    else:
        head = (f"{data['outcome']} after {res.periods} periods at {res.freq_hz:.6f} Hz"
                f" (v_ac = {params.v_ac_v:g} V)")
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
