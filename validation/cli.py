"""`gyroval` command line: parses, calls, prints; no physics here.

Every command takes ``--params FILE`` and the overrides ``--vdc --vac --omega --q``.
Errors: one line on stderr, exit code 2, no traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any, Callable

import numpy as np

from rom.params import DeviceParams, ParameterError, default_params, load_params

EXIT_USAGE = 2


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 2."""


# --- shared options ---------------------------------------------------------------------
def _add_device_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("device")
    g.add_argument("--params", metavar="FILE", help="device TOML (default: the seed's Table 1 device)")
    g.add_argument("--vdc", type=float, metavar="V", help="DC bias on both electrodes, V")
    g.add_argument("--vac", type=float, metavar="V", help="AC amplitude on the drive electrode, V")
    g.add_argument("--omega", type=float, metavar="RAD_S", help="base spin rate Omega, rad/s")
    g.add_argument("--q", type=float, metavar="Q", help="quality factor of each first mode")


def _device(args: argparse.Namespace, vac: float | None = None) -> DeviceParams:
    overrides = {"v_dc_v": args.vdc, "v_ac_v": args.vac if vac is None else vac,
                 "omega_rad_s": args.omega, "quality_factor": args.q}
    if args.params:
        return load_params(args.params, **overrides)
    return default_params().replace(**{k: v for k, v in overrides.items() if v is not None})


def _emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    print(json.dumps(_jsonable(data), indent=2) if getattr(args, "json", False) else text)


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer)):
        obj = obj.item()
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    return obj


# --- commands ---------------------------------------------------------------------------
def cmd_params(args: argparse.Namespace) -> None:
    print(_device(args).to_toml(), end="")


def cmd_modes(args: argparse.Namespace) -> None:
    from rom.frequencies import linear_frequencies

    res = linear_frequencies(_device(args))
    text = (f"sense  {res['sense_hz']:.6f} Hz   (uncoupled {res['sense_uncoupled_hz']:.6f} Hz,"
            f" mechanical {res['sense_mechanical_hz']:.6f} Hz)\n"
            f"drive  {res['drive_hz']:.6f} Hz   (uncoupled {res['drive_uncoupled_hz']:.6f} Hz,"
            f" mechanical {res['drive_mechanical_hz']:.6f} Hz)")
    _emit(args, res, text)


def cmd_static(args: argparse.Namespace) -> None:
    from rom.model import GyroscopeROM
    from rom.statics import static_equilibrium

    params = _device(args)
    st = static_equilibrium(GyroscopeROM(params))
    data = {
        "pullin_voltage_v": st.pullin_voltage_v,
        "sense_pullin_voltage_v": st.sense.pullin_voltage_v,
        "drive_pullin_voltage_v": st.drive.pullin_voltage_v,
        "pullin_deflection_m": st.sense.pullin_deflection_m,
        "v_dc_v": params.v_dc_v,
        "has_equilibrium": st.has_equilibrium,
        "sense_deflection_m": st.sense.deflection_m,
        "drive_deflection_m": st.drive.deflection_m,
        "message": "; ".join(r for r in (st.sense.reason, st.drive.reason) if r),
    }
    if st.has_equilibrium:
        state = (f"sense CoM deflection {st.sense.deflection_m:.6e} m, "
                 f"drive CoM deflection {st.drive.deflection_m:.6e} m at V_DC = {params.v_dc_v:g} V")
    else:
        state = data["message"]
    _emit(args, data, f"static pull-in voltage {st.pullin_voltage_v:.6f} V\n{state}")


def cmd_simulate(args: argparse.Namespace) -> None:
    from rom.model import GyroscopeROM
    from rom.simulate import SimulationOptions, simulate_steady

    params = _device(args)
    if args.freq_hz is None or not np.isfinite(args.freq_hz) or args.freq_hz <= 0:
        raise CliError(f"--freq-hz = {args.freq_hz}: must be a positive excitation frequency in Hz")
    opts = SimulationOptions(max_periods=args.max_periods, start=args.start)
    res = simulate_steady(GyroscopeROM(params), args.freq_hz, options=opts)
    data = res.to_dict() | {"v_ac_v": params.v_ac_v}
    text = (f"{res.outcome} after {res.periods} periods at {res.freq_hz:.6f} Hz"
            f" (v_ac = {params.v_ac_v:g} V)\n"
            f"p in [{res.p_min:.9g}, {res.p_max:.9g}], q in [{res.q_min:.9g}, {res.q_max:.9g}]"
            + (f"\n{res.message}" if res.message else ""))
    _emit(args, data, text)


# --- parser -----------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit code 2, no usage dump)."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="gyroval", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def add(name: str, func: Callable, help_text: str, json_flag: bool = True) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text)
        _add_device_options(p)
        if json_flag:
            p.add_argument("--json", action="store_true", help="machine-readable output")
        p.set_defaults(func=func)
        return p

    add("params", cmd_params, "print the effective device parameters as TOML (the --params format)",
        json_flag=False)
    add("modes", cmd_modes, "first linear natural frequencies (gyroscopic, about the static state)")
    add("static", cmd_static, "static equilibrium under V_DC and the static pull-in voltage")
    p = add("simulate", cmd_simulate, "ROM transient to steady state at one excitation frequency")
    p.add_argument("--freq-hz", type=float, required=True, metavar="F", help="excitation frequency, Hz")
    p.add_argument("--max-periods", type=int, default=5000, metavar="N", help="give up after N periods")
    p.add_argument("--start", choices=("linear", "rest"), default="linear",
                   help="initial state: linear steady response (default) or rest")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse already printed its one-line usage error
        return int(exc.code or 0)
    try:
        args.func(args)
    except (CliError, ParameterError, ValueError) as exc:
        print(f"gyroval {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    return 0


if __name__ == "__main__":
    sys.exit(main())
