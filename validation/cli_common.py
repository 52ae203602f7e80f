"""What the `gyroval` commands share: the device options and the device they give, the model
behind ``--model``, output (JSON or text), progress notes and the failure rule."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from gyroval.rom.errors import NumericalFailure
from gyroval.rom.params import DeviceParams, default_params, load_params
from gyroval.validation import cli_checks as checks
from gyroval.validation.cli_checks import CliError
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


def check_elements(args: argparse.Namespace) -> int:
    n = args.elements
    if n < 1 or n > 256:
        raise CliError(f"--elements = {n}: must be in [1, 256]")
    return n


def rom_of(args: argparse.Namespace, params: DeviceParams):
    """The ROM with ``--modes`` modes per bending plane."""
    from gyroval.rom.model import MAX_MODES, GyroscopeROM

    n = args.modes
    if not 1 <= n <= MAX_MODES:
        raise CliError(f"--modes = {n}: must be an integer in [1, {MAX_MODES}]")
    return GyroscopeROM(params, n_modes=n)


def model_of(args: argparse.Namespace, params: DeviceParams, fem_steps_per_period: int | None = None):
    """The ``--model`` behind the model protocol (gyroval.rom.interface): the ROM with
    ``--modes`` modes, or the FEM with ``--elements`` elements (its linear start: that ROM) and
    ``fem_steps_per_period`` time steps per period (None: the FEM's default)."""
    from gyroval.rom.model import MAX_MODES

    from .models import model_for

    if not 1 <= args.modes <= MAX_MODES:
        raise CliError(f"--modes = {args.modes}: must be an integer in [1, {MAX_MODES}]")
    settings = {"rom": lambda: {"n_modes": args.modes},   # each model's settings from the CLI options
                "fem": lambda: {"elements": check_elements(args), "start_modes": args.modes,
                                **({} if fem_steps_per_period is None else {"steps_per_period": fem_steps_per_period})}}
    return model_for(args.model, params.device, **settings[args.model]())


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
    """--modes N [N ...] checked: each in [1, MAX_MODES], each once."""
    from gyroval.rom.model import MAX_MODES

    for n in counts:
        if not 1 <= n <= MAX_MODES:
            raise CliError(f"--modes = {n}: must be an integer in [1, {MAX_MODES}]")
    if len(set(counts)) != len(counts):
        raise CliError(f"--modes = {' '.join(map(str, counts))}: each mode count at most once")
    return tuple(counts)
