"""What the `gyroval` commands share: the device, model, range and output options and what they
give (the device, the model behind ``--model``, the FRC range), output (JSON or text), progress
notes and the failure rule."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from gyroval.rom.errors import NumericalFailure, UsageError
from gyroval.rom.params import DeviceParams, default_params, load_params
from gyroval.validation.cli import inputs as checks
from gyroval.validation.cli.inputs import CliError
from gyroval.validation.cli.solid import add_solid_options, solid_settings
from gyroval.validation.jsonutil import jsonable


def add_device_options(p: argparse.ArgumentParser, vac: bool = True) -> None:
    g = p.add_argument_group("device")
    g.add_argument("--params", metavar="FILE", help="device TOML (default: the seed's Table 1 device)")
    g.add_argument("--vdc", type=float, metavar="V", help="DC bias on both electrodes, V")
    g.add_argument("--vdc-drive", type=float, metavar="V",
                   help="DC bias on the drive electrode, V (default: --vdc, or the device's)")
    if vac:
        g.add_argument("--vac", type=float, metavar="V", help="AC amplitude on the drive electrode, V")
    g.add_argument("--omega", type=float, metavar="RAD_S", help="base spin rate Omega, rad/s")
    g.add_argument("--q", type=float, metavar="Q", help="quality factor of each first mode")


def add_json_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="machine-readable output")


def add_modes_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--modes", type=int, default=1, metavar="N",
                   help="ROM modes per bending plane, 1..8 (default 1: the seed's single-mode model)")


def add_elements_option(p: argparse.ArgumentParser, default: int = 8, what: str = "FEM beam elements") -> None:
    p.add_argument("--elements", type=int, default=default, metavar="N", help=f"{what} (default {default})")


def add_out_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")


def add_model_options(p: argparse.ArgumentParser) -> None:
    """--model, --elements and --modes of the commands that run any model, and the solid's options."""
    p.add_argument("--model", choices=("rom", "fem", "solid"), default="rom",
                   help="ROM (default), exudyn beam FEM or the reduced 3D solid (optional extra 'solid')")
    add_elements_option(p)
    add_modes_option(p)
    add_solid_options(p)


def add_model_command_options(p: argparse.ArgumentParser, freq_hz: bool = False) -> None:
    """What the commands that run one model at one point (modes, static, simulate, orbit) start
    with: the device options, --json, the model options, and with ``freq_hz`` the required
    excitation frequency --freq-hz (model_from_args checks it)."""
    add_device_options(p)
    add_json_option(p)
    add_model_options(p)
    if freq_hz:
        p.add_argument("--freq-hz", type=float, required=True, metavar="F", help="excitation frequency, Hz")


def add_fem_check_options(p: argparse.ArgumentParser, elements: int, what: str, **fem_check: Any) -> None:
    """The tail of the ROM commands with an optional FEM check (rate, tune): --fem-check
    (``fem_check``: its add_argument keywords), the check's --elements (default ``elements``,
    help ``what``) and the output directory --out."""
    p.add_argument("--fem-check", **fem_check)
    add_elements_option(p, elements, what)
    add_out_option(p)


def add_range_options(p: argparse.ArgumentParser) -> None:
    """The FRC range, discretisation and output directory of frc and folds."""
    p.add_argument("--freq-min-hz", type=float, metavar="F", help="lower end (default: -3 %% of resonance)")
    p.add_argument("--freq-max-hz", type=float, metavar="F", help="upper end (default: +3 %% of resonance)")
    p.add_argument("--discretisation", choices=("collocation", "shooting"), default="collocation")
    add_out_option(p)


def device_params(args: argparse.Namespace, vac: float | None = None, check_vac: bool = True) -> DeviceParams:
    """The device of ``--params`` (or Table 1) with the overrides; V_DC, v_ac and Omega checked
    against their physical ranges (cli_checks.check_operating_point)."""
    overrides = {"v_dc_v": args.vdc, "v_dc_drive_v": args.vdc_drive,
                 "v_ac_v": getattr(args, "vac", None) if vac is None else vac,
                 "omega_rad_s": args.omega, "quality_factor": args.q}
    if args.params:
        params = load_params(args.params, **overrides)
    else:
        params = default_params().replace(**{k: v for k, v in overrides.items() if v is not None})
    given = {"vdc": args.vdc is not None, "vac": overrides["v_ac_v"] is not None, "omega": args.omega is not None,
             "q": args.q is not None, "vdc_drive": args.vdc_drive is not None}
    checks.check_operating_point(params, given, args.params, vac=check_vac)
    return params


def bias_keys(params: DeviceParams) -> dict[str, float]:
    """JSON keys of the two electrode biases, added only when they differ (equal: none, as before)."""
    return {} if params.equal_biases else {"v_dc_v": params.v_dc_v, "v_dc_drive_v": params.v_dc_drive_v}


def emit(args: argparse.Namespace, data: dict[str, Any], text: str) -> None:
    """Queue the command's result for stdout (written once the command is done: console.run)."""
    args.outputs.append((json.dumps(jsonable(data), indent=2) if getattr(args, "json", False) else text) + "\n")


def check_range(rng, value, option: str) -> int:
    """An integer option in its range of validation.ranges (a usage error naming the option)."""
    try:
        return rng.check(value, option)
    except UsageError as exc:
        raise CliError(str(exc)) from None


def check_elements(args: argparse.Namespace, option: str = "--elements") -> int:
    from gyroval.validation.ranges import ELEMENTS

    return check_range(ELEMENTS, args.elements, option)


def check_int_options(args: argparse.Namespace, *options: str) -> None:
    """Each integer ``option`` (e.g. "--modes") of the command in its range of validation.ranges
    (range_for), in the order given: a usage error naming the first one out of range."""
    from gyroval.validation.ranges import range_for

    for option in options:
        check_range(range_for(args.command, option), getattr(args, option.lstrip("-").replace("-", "_")), option)


def rom_of(args: argparse.Namespace, params: DeviceParams) -> GyroscopeROM:
    """The ROM with ``--modes`` modes per bending plane."""
    from gyroval.rom.model import GyroscopeROM
    from gyroval.validation.ranges import MODES

    return GyroscopeROM(params, n_modes=check_range(MODES, args.modes, "--modes"))


def model_of(args: argparse.Namespace, params: DeviceParams, fem_steps_per_period: int | None = None):
    """The ``--model`` behind the model protocol (gyroval.rom.interface): the ROM with
    ``--modes`` modes, or the FEM with ``--elements`` elements (its linear start: that ROM) and
    ``fem_steps_per_period`` time steps per period (None: the FEM's default), or the solid
    with the solid options (validation.cli.solid) and the same steps per period."""
    from gyroval.validation.models import model_for
    from gyroval.validation.ranges import MODES

    check_range(MODES, args.modes, "--modes")
    steps = {} if fem_steps_per_period is None else {"steps_per_period": fem_steps_per_period}
    settings = {"solid": lambda: {**solid_settings(args), "start_modes": args.modes, **steps},
                "rom": lambda: {"n_modes": args.modes},   # each model's settings from the CLI options
                "fem": lambda: {"elements": check_elements(args), "start_modes": args.modes,
                                **({} if fem_steps_per_period is None else {"steps_per_period": fem_steps_per_period})}}
    return model_for(args.model, params.device, **settings[args.model]())


def model_from_args(args: argparse.Namespace, equilibrium_for: str | None = None,
                    fem_steps_per_period: int | None = None) -> tuple[DeviceParams, Any]:
    """(device, model) of a command that runs one model (add_model_command_options), checked in this
    order: the device and its operating point (device_params); with ``equilibrium_for`` (the
    command's name, for the message) a static equilibrium; the command's --freq-hz where it has
    one; then the ``--model`` options (model_of)."""
    params = device_params(args)
    if equilibrium_for is not None:
        checks.need_equilibrium(params, equilibrium_for)
    if hasattr(args, "freq_hz"):
        checks.check_frequency(args.freq_hz, "--freq-hz", params)
    return params, model_of(args, params, fem_steps_per_period)


def frc_options(args: argparse.Namespace, params: DeviceParams) -> FrcOptions:
    """The FRC range of --freq-min-hz / --freq-max-hz (checked) and --discretisation."""
    from gyroval.rom.frc import FrcOptions

    checks.check_frc_range(args.freq_min_hz, args.freq_max_hz, params)
    return FrcOptions(freq_min_hz=args.freq_min_hz, freq_max_hz=args.freq_max_hz,
                      discretisation=args.discretisation)


def mesh_note(d: dict, *more: str) -> str:
    """' (exudyn, N elements, ...)' for a result computed on a beam mesh (its details name the
    mesh), ' (solid, mesh ..., order p, n modes, ...)' on the solid's, '' otherwise: the text
    says what the result holds, whichever model gave it."""
    if "mesh_size_m" in d:
        return (f" (solid, mesh {d['mesh_size_m']:g} m, order {d['order']}, {d['solid_modes']} clamped modes"
                + "".join(", " + m for m in more) + ")")
    return f" (exudyn, {', '.join((str(d['elements']) + ' elements', *more))})" if "elements" in d else ""


def progress_note(args: argparse.Namespace, text: str, long: bool = True) -> None:
    """One line on stderr before a run that may take more than a few seconds."""
    if long:
        print(f"gyroval {args.command}: {text} ...", file=sys.stderr, flush=True)


def raise_if_failed(data: dict[str, Any], where: str) -> None:
    """An integrator failure is a numerical failure (exit 1), not an outcome; the result stays
    on stdout (its ``outcome`` is "failed")."""
    if data["outcome"] == "failed":
        raise NumericalFailure(f"{where} at {data['freq_hz']:g} Hz failed after {data['periods']} periods: "
                               f"{data['message'] or 'no message'}")


def mode_counts(counts: list[int]) -> tuple[int, ...]:
    """--modes N [N ...] checked: each in its range, each once."""
    from gyroval.validation.ranges import MODES

    for n in counts:
        check_range(MODES, n, "--modes")
    if len(set(counts)) != len(counts):
        raise CliError(f"--modes = {' '.join(map(str, counts))}: each mode count at most once")
    return tuple(counts)
